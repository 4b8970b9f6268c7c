"""Resumable parameter sweeps of the learner, on a local process pool or on Ray
(the cell engine, :mod:`decpomdp.engine`).

A sweep file (TOML) names problems, config points (a grid and/or a list), a
seed, and how many trials and steps each cell runs. Each cell — one problem
and one config point — is one task: a batch of trials through the compiled
engine, learned then evaluated. Its seeds derive from the sweep's seed and
the cell's content (:mod:`decpomdp.sweeps.cells`), so the results are the
same on any backend and any number of workers; its result is one JSON file,
written atomically, so an interrupted sweep resumes where it stopped.

    from decpomdp.sweeps import load_sweep, run_sweep
    outcome = run_sweep(load_sweep("sweeps/example.toml"), "results/example", workers=2)

See ``docs/sweeps.md`` and ``decpomdp sweep --help``.
"""

from decpomdp.sweeps.cells import Cell, CellTask, cell_seed, cells_of
from decpomdp.sweeps.runner import SweepCellError, SweepOutcome, default_out, run_sweep
from decpomdp.sweeps.spec import SweepSpec, load_sweep, parse_sweep
from decpomdp.sweeps.summary import cell_statistics

__all__ = [
    "SweepSpec",
    "load_sweep",
    "parse_sweep",
    "Cell",
    "CellTask",
    "cells_of",
    "cell_seed",
    "run_sweep",
    "SweepOutcome",
    "SweepCellError",
    "default_out",
    "cell_statistics",
]
