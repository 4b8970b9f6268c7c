"""Cells: one (problem, config point) of a sweep, its identity, its seeds and its result file.

Seeds are derived from the cell's *content*, not its position in the sweep:
the cell's identity is the canonical JSON of ``{"problem", "discount",
"config"}`` (the full resolved config, every field), its SHA-256 digest is
cut into eight 32-bit words, and::

    seed = SeedSequence(sweep_seed, spawn_key=(w0, ..., w7)).generate_state(1, uint64)[0] % 2**63

``seed`` is the ``seed`` passed to :func:`decpomdp.learning.learn`, so
trial ``i`` of the cell uses ``SeedSequence(seed, spawn_key=(i,))`` (SPEC 6)
and is tested on that trial's own testing stream (``evaluate(seed=None)``):
the cell's scores are exactly what ``decpomdp learn PROBLEM --seed SEED
--trials K`` prints. Adding, removing or
reordering cells, or changing ``trials`` or ``steps``, leaves every other
cell's seeds unchanged; the backend and the number of workers never enter.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from decpomdp.engine.cells import canonical_json, cell_key
from decpomdp.sweeps.spec import SweepSpec

__all__ = ["Cell", "CellTask", "cells_of", "cell_seed"]


def cell_seed(sweep_seed: int, identity: dict[str, Any]) -> int:
    """The learner seed of the cell with ``identity`` (see the module docstring)."""
    digest = hashlib.sha256(canonical_json(identity).encode()).digest()
    words = tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4))
    seq = np.random.SeedSequence(int(sweep_seed), spawn_key=words)
    # 63 bits: a seed that also fits a signed 64-bit integer (NumPy arrays, saved metadata)
    return int(seq.generate_state(1, np.uint64)[0]) & (2**63 - 1)


@dataclass(frozen=True)
class CellTask:
    """What a worker needs to run one cell (picklable; the task function's only argument).

    Attributes
    ----------
    problem : the problem as written in the sweep file.
    problem_path : where to load it from (a bundled name or an absolute path).
    discount : model discount override, or ``None``.
    config : the full resolved config, ``{field: value}``.
    steps, trials, test_steps, episodes, greedy, engine : as in the sweep file.
    seed : the learner's seed; trial ``i`` uses ``SeedSequence(seed, spawn_key=(i,))``.
    threads : CPU threads the task may use (a hint; results never depend on it).
    label : the cell in words, for messages (``"dectiger beta=0.05"``).
    """

    problem: str
    problem_path: str
    discount: float | None
    config: dict[str, Any]
    steps: int
    trials: int
    test_steps: int
    episodes: int
    greedy: bool
    engine: str
    seed: int
    threads: int = 1
    label: str = ""


@dataclass(frozen=True)
class Cell:
    """One cell of a sweep: its index in file order, its point and its task.

    ``key`` hashes everything that determines the cell's result (identity,
    sweep seed, trials, steps, test settings, engine, task): a result file
    whose ``key`` matches is this cell, finished.
    """

    index: int
    problem: str
    point: dict[str, Any]
    task: CellTask
    key: str

    @property
    def filename(self) -> str:
        """``<problem>-<key[:16]>.json``, the cell's result file under ``cells/``."""
        slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", self.problem.rsplit("/", 1)[-1])[:40]
        return f"{slug}-{self.key[:16]}.json"


def _identity_config(config: dict[str, Any]) -> dict[str, Any]:
    """The config as it enters a cell's identity: fields added to ``LearnerConfig`` after
    sweeps existed are left out while they hold the value that reproduces the old behaviour
    (``ADDED_FIELDS``), so that every earlier sweep file keeps its seeds and result files."""
    from decpomdp.learning.config import ADDED_FIELDS

    return {k: v for k, v in config.items() if not (k in ADDED_FIELDS and v == ADDED_FIELDS[k])}


def cells_of(spec: SweepSpec, threads: int = 1) -> list[Cell]:
    """The cells of ``spec`` in file order: problems outer, config points inner."""
    out = []
    for p, (problem, path) in enumerate(zip(spec.problems, spec.problem_paths)):
        for j, (point, config) in enumerate(zip(spec.points, spec.configs)):
            identity = {"problem": problem, "discount": spec.discount,
                        "config": _identity_config(config)}
            seed = cell_seed(spec.seed, identity)
            task = CellTask(
                problem=problem,
                problem_path=path,
                discount=spec.discount,
                config=dict(config),
                steps=spec.steps,
                trials=spec.trials,
                test_steps=spec.test_steps,
                episodes=spec.episodes,
                greedy=spec.greedy,
                engine=spec.engine,
                seed=seed,
                threads=threads,
                label=" ".join([problem, *(f"{k}={v!r}" for k, v in point.items())]),
            )
            run = {
                **identity,
                "seed": spec.seed,
                "trials": spec.trials,
                "steps": spec.steps,
                "test_steps": spec.test_steps,
                "episodes": spec.episodes,
                "greedy": spec.greedy,
                "engine": spec.engine,
                "task": spec.task,
            }
            key = cell_key(run)
            out.append(Cell(p * len(spec.points) + j, problem, dict(point), task, key))
    return out
