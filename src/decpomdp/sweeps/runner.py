"""Run a sweep: every unfinished cell once, each result written atomically as it arrives.

Layout of the results folder::

    OUT/
      cells/<problem>-<key>.json   one per finished cell (written by temp file + os.replace)
      summary.csv, summary.md      the table, one row per cell, in file order
      sensitivity.png              mean score over two axes, with 95% CIs
      sweep.json                   the resolved sweep and the list of its cell files
      .lock                        held while a run writes here

Resuming (:mod:`decpomdp.engine.folder`): a cell whose file exists and whose ``key``
matches is finished and is skipped. A run killed at any moment (``kill -9`` included) leaves only
complete cell files (and perhaps a stray temp file, removed on the next run),
so rerunning finishes the rest: every cell is recorded exactly once, and the
final table equals the one an uninterrupted run gives.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from decpomdp._atomic import atomic_write_text
from decpomdp._version import __version__
from decpomdp.engine import (
    Backend,
    Task,
    cell_failures,
    dump_record,
    read_finished,
    results_folder,
    run_cell,
    write_record,
)
from decpomdp.errors import ConfigError, DecPOMDPError, SweepCellError
from decpomdp.sweeps.cells import Cell, cells_of
from decpomdp.sweeps.spec import DEFAULT_TASK, SweepSpec
from decpomdp.sweeps.summary import cell_statistics, write_figure, write_tables

__all__ = ["run_sweep", "SweepOutcome", "SweepCellError", "default_out"]

#: Format version of the cell files.
CELL_FORMAT = 1


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out : the results folder.
    records : every cell's record (the content of its JSON file), in file order.
    skipped : cells found finished and not run again.
    ran : cells run now.
    seconds : wall time of this run.
    csv, markdown, figure : paths of the table and the figure (``figure`` is
        ``None`` when no axis varies).
    """

    out: Path
    records: list[dict[str, Any]]
    skipped: int
    ran: int
    seconds: float
    csv: Path
    markdown: Path
    figure: Path | None


def default_out(spec: SweepSpec) -> Path:
    """``results/sweeps/<name>`` in the current folder, unless the file sets ``[sweep] out``."""
    return Path(spec.out) if spec.out else Path("results") / "sweeps" / spec.name


def _check_problems(spec: SweepSpec, paths: set[str]) -> None:
    """Load each problem once here, so that a misspelt name fails before any worker starts."""
    from decpomdp.problems import load

    for problem, path in zip(spec.problems, spec.problem_paths):
        if path in paths:
            try:
                load(path, discount=spec.discount)
            except (DecPOMDPError, OSError) as error:
                raise ConfigError(f"{spec.path}: [sweep] problems: {problem}: {error}") from None


def _record(spec: SweepSpec, cell: Cell, result: dict[str, Any]) -> dict[str, Any]:
    """The cell's JSON: what it is, its seeds, its scores and their statistics."""
    if "scores" not in result:
        raise SweepCellError(f"cell {cell.index} ({cell.problem} {cell.point}): "
                             "the task returned no 'scores'")
    stats = cell_statistics(result["scores"])
    if len(stats["trial_scores"]) != cell.task.trials:
        raise SweepCellError(
            f"cell {cell.index} ({cell.problem} {cell.point}): the task returned "
            f"{len(stats['trial_scores'])} scores for {cell.task.trials} trials"
        )
    task = cell.task
    extra = {k: v for k, v in result.items() if k not in ("scores", "seconds")}
    return {
        "format": CELL_FORMAT,
        "sweep": spec.name,
        "key": cell.key,
        "index": cell.index,
        "problem": cell.problem,
        "discount": task.discount,
        "point": cell.point,
        "config": task.config,
        "sweep_seed": spec.seed,
        "seed": task.seed,
        "trial_seeds": f"trial i: SeedSequence({task.seed}, spawn_key=(i,))",
        "trials": task.trials,
        "steps": task.steps,
        "test_steps": task.test_steps,
        "episodes": task.episodes,
        "greedy": task.greedy,
        "engine": task.engine,
        "task": spec.task,
        "version": __version__,
        "scores": result["scores"],
        **stats,
        "seconds": result.get("seconds"),
        **extra,
    }


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike | None = None,
    *,
    backend: str | Backend = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = False,
    task: Task | str | None = None,
) -> SweepOutcome:
    """Run the unfinished cells of ``spec`` and write their files, the table and the figure.

    Parameters
    ----------
    spec : the sweep (:func:`~decpomdp.sweeps.load_sweep`).
    out : results folder (default :func:`default_out`).
    backend : ``"local"``, ``"ray"``, or a :class:`Backend` instance (left open).
    workers, address : for a backend given by name.
    progress : show a tqdm bar counting cells.
    task : override the file's task (a picklable callable or ``"module:function"``).
    """
    start = time.perf_counter()
    out = Path(out) if out is not None else default_out(spec)
    task_ref: Task | str = spec.task if task is None else task
    with results_folder(out, backend, workers, address) as (cells_dir, runner):
        cells = cells_of(spec, threads=runner.threads_per_task)
        records = read_finished(cells_dir, cells)
        todo = [c for c in cells if c.index not in records]
        skipped = len(records)
        if todo and task is None and spec.task == DEFAULT_TASK:
            _check_problems(spec, {c.task.problem_path for c in todo})
        from tqdm.auto import tqdm

        bar = tqdm(total=len(cells), initial=skipped, unit="cell", desc=spec.name,
                   disable=not progress, dynamic_ncols=True)
        try:
            calls = [(task_ref, c.task) for c in todo]
            with cell_failures(spec.name):
                for i, result in runner.map_unordered(run_cell, calls):
                    cell = todo[i]
                    records[cell.index] = write_record(cells_dir, cell,
                                                       _record(spec, cell, result))
                    bar.update(1)
        finally:
            bar.close()
        ordered = [records[c.index] for c in cells]
        _write_summary(spec, out, ordered, cells)
    csv_path, md_path = out / "summary.csv", out / "summary.md"
    figure = out / "sensitivity.png" if spec.figure_x is not None else None
    return SweepOutcome(out, ordered, skipped, len(todo), time.perf_counter() - start,
                        csv_path, md_path, figure)


def _write_summary(spec: SweepSpec, out: Path, records: list[dict], cells: list[Cell]) -> None:
    write_tables(records, spec.axes, out / "summary.csv", out / "summary.md",
                 title=f"Sweep {spec.name}")
    if spec.figure_x is not None:
        write_figure(records, spec.problems, spec.figure_x, spec.figure_lines,
                     out / "sensitivity.png", title=f"Sweep {spec.name}")
    resolved = {
        k: v for k, v in dataclasses.asdict(spec).items() if k not in ("configs",)
    }
    resolved["cells"] = [f"cells/{c.filename}" for c in cells]
    atomic_write_text(out / "sweep.json", dump_record(resolved))
