"""Run a suite: every unfinished cell once, each result written atomically as it arrives.

Layout of the results folder::

    OUT/
      cells/<problem>-<criterion>-<method>-<key>.json   one per cell, skipped ones included
      records.json    every cell's measured record, in suite order, and the checks: the
                      same bytes from any run that gives the same results (no timings)
      timings.json    each record's seconds and provenance (command, version, commit,
                      dependencies, machine)
      summary.md      the tables of docs/benchmarks.md (decpomdp.suite.report)
      learned/        learned policies shared by the cells that learn the same trials
      runs.json       each run of this folder: command, wall time, cells run
      .lock           held while a run writes here

Resuming works as for sweeps (:mod:`decpomdp.engine.folder`): a cell whose file exists
with the same ``key`` is finished; a run killed at any moment leaves only complete cell
files, so a rerun finishes the rest and writes the same ``records.json`` as an
uninterrupted run.
"""

from __future__ import annotations

import json
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from decpomdp._atomic import atomic_write_text
from decpomdp._provenance import provenance
from decpomdp._version import __version__
from decpomdp.engine import (
    Backend,
    cell_failures,
    cell_key,
    dump_record,
    read_finished,
    results_folder,
    run_cell,
    write_record,
)
from decpomdp.errors import ConfigError, DecPOMDPError
from decpomdp.suite.checks import run_checks
from decpomdp.suite.spec import SuiteSpec
from decpomdp.suite.tasks import DECENTRALIZED, SuiteTask, memory_estimate, skip_reason

__all__ = ["SuiteCell", "SuiteOutcome", "cells_of", "run_suite", "default_out", "CELL_FORMAT"]

#: Format version of the suite's cell files and records.
CELL_FORMAT = 1
#: The task every cell runs.
TASK = "decpomdp.suite.tasks:run_suite_cell"
#: Record keys that vary between runs of the same cell (kept out of records.json).
RUN_KEYS = ("seconds", "provenance", "learn_seconds")


@dataclass(frozen=True)
class SuiteCell:
    """One (problem, criterion, method) of a suite, in suite order.

    ``skipped`` holds the reason when the cell cannot run (then ``task`` is ``None``);
    ``key`` hashes everything that determines its result.
    """

    index: int
    problem: str
    criterion: str
    method: str
    kind: str
    horizon: int | None
    discount: float | None
    task: SuiteTask | None
    skipped: str | None
    key: str
    size: int = 0
    options: dict = field(default_factory=dict)

    @property
    def filename(self) -> str:
        """``<problem>-<criterion>-<method>-<key[:12]>.json``."""
        slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{self.problem}-{self.criterion}-{self.method}")
        return f"{slug[:80]}-{self.key[:12]}.json"


@dataclass(frozen=True)
class SuiteOutcome:
    """What :func:`run_suite` did: the folder, the records, the checks, the counts."""

    out: Path
    records: list[dict[str, Any]]
    checks: list[dict[str, Any]]
    skipped: int
    ran: int
    seconds: float

    @property
    def failed_checks(self) -> list[dict[str, Any]]:
        """The checks that failed."""
        return [c for c in self.checks if not c["passed"]]


def default_out(spec: SuiteSpec) -> Path:
    """``results/benchmark/<name>`` unless the file sets ``[suite] out``."""
    return Path(spec.out) if spec.out else Path("results") / "benchmark" / spec.name


def cells_of(spec: SuiteSpec, threads: int = 1, store: str = "") -> list[SuiteCell]:
    """The cells of ``spec``: problems outer, criteria, then methods; skips decided here.

    ``store``: the folder where learned policies are shared between cells (SuiteTask)."""
    from decpomdp.problems import load

    cells = []
    for problem in spec.problems:
        try:
            model = load(problem.name)
        except (DecPOMDPError, OSError) as error:
            raise ConfigError(f"{spec.path}: [problems.{problem.name}]: {error}") from None
        content = model.content_hash()
        for criterion in spec.criteria:
            setting = spec.criterion_for(problem, criterion)
            for method in spec.methods:
                cells.append(_cell(spec, len(cells), problem, criterion.name, setting, method,
                                   model, content, threads, store))
    return cells


def _cell(spec, index, problem, criterion, setting, method, model, content, threads, store):
    horizon, discount = (None, None) if isinstance(setting, str) else setting
    trials = problem.trials_of(method, spec.trials) if method.sampled else None
    options = problem.options_of(method)
    if isinstance(setting, str):
        reason = f"criterion {criterion}: {setting}"
    elif method.name in problem.skip:
        reason = problem.skip[method.name]
    elif method.problems and problem.name not in method.problems:
        reason = (f"this row runs on {', '.join(method.problems)} only (the problems its "
                  "entry in the suite file names)")
    else:
        reason = skip_reason(model, method.kind, options, horizon, discount)
    identity = {"format": CELL_FORMAT, "problem": problem.name, "content_hash": content,
                "criterion": criterion, "horizon": horizon, "discount": discount,
                "method": method.name, "kind": method.kind, "options": options,
                "trials": trials, "seed": spec.seed, "time_limit": spec.time_limit,
                "memory_limit": spec.memory_limit, "skipped": reason}
    key = cell_key(identity)
    task = None
    heavy = memory_estimate(model) > spec.memory_limit // 2
    if reason is None:
        task = SuiteTask(problem.name, criterion, int(horizon), float(discount), method.name,
                         method.kind, options, int(trials or 0), spec.seed,
                         spec.time_limit, spec.memory_limit, threads,
                         f"{problem.name} {criterion} (H={horizon}, gamma={discount:g}) "
                         f"{method.name}", store, heavy)
    return SuiteCell(index, problem.name, criterion, method.name, method.kind, horizon,
                     discount, task, reason, key, int(model.n_states), options)


def _base(spec: SuiteSpec, cell: SuiteCell) -> dict[str, Any]:
    from decpomdp.problems.optima import known_optimum

    optimum = (None if cell.horizon is None
               else known_optimum(cell.problem, cell.discount, cell.horizon))
    return {
        "format": CELL_FORMAT, "suite": spec.name, "key": cell.key, "index": cell.index,
        "problem": cell.problem, "criterion": cell.criterion, "horizon": cell.horizon,
        "discount": cell.discount, "method": cell.method, "kind": cell.kind,
        "options": cell.options,
        "trials": None if cell.task is None or not cell.task.trials else cell.task.trials,
        "seed": spec.seed, "decentralized": cell.kind in DECENTRALIZED,
        "published": None if optimum is None else optimum.value,
        "published_source": None if optimum is None else optimum.source,
    }


def _record(spec: SuiteSpec, cell: SuiteCell, result: dict[str, Any] | None,
            command: str) -> dict[str, Any]:
    record = _base(spec, cell)
    if result is None:
        record.update({"status": "skipped", "reason": cell.skipped, "value": None,
                       "seconds": 0.0})
    else:
        record.update({"status": "ok", "reason": None, **result})  # "status": "error" kept
    record["provenance"] = provenance(command)
    record["version"] = __version__
    return record


def _order(cells: list[SuiteCell]) -> list[SuiteCell]:
    """Long cells first (learners and bounds on large models), so workers finish together,
    and the learners of a problem's later criteria last (they load the policies its first
    criterion's learners saved); the order never changes a result."""
    weight = {"learner": 4, "marl": 4, "factored": 3, "bound": 3, "mbdp": 2, "exact": 2,
              "fbhsvi": 2, "controllers": 2}
    first = min((c.criterion for c in cells), default=None, key=[c.criterion for c in cells].index)
    return sorted(cells, key=lambda c: (c.kind == "learner" and c.criterion != first,
                                        -weight.get(c.kind, 1), -c.size, c.index))


def run_suite(
    spec: SuiteSpec,
    out: str | os.PathLike | None = None,
    *,
    backend: str | Backend = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = False,
    command: str | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> SuiteOutcome:
    """Run the unfinished cells of ``spec``; write their files, records.json, timings.json
    and summary.md; run the checks (:mod:`decpomdp.suite.checks`).

    A failed check does not stop the run: it is in ``records.json`` and in the outcome's
    :attr:`~SuiteOutcome.failed_checks` (``decpomdp benchmark`` then exits with status 3).
    """
    start = time.perf_counter()
    out = Path(out) if out is not None else default_out(spec)
    with results_folder(out, backend, workers, address) as (cells_dir, runner):
        cells = cells_of(spec, threads=runner.threads_per_task,
                         store=str((out / "learned").resolve()))
        records = read_finished(cells_dir, cells)
        for index, record in records.items():  # a suite that gained methods moves its cells
            record["index"] = index
        done = len(records)
        todo = [c for c in cells if c.index not in records]
        ran = sum(c.skipped is None for c in todo)
        _run(spec, todo, records, cells_dir, runner, progress, command, on_record)
        ordered = [records[c.index] for c in cells]
        checks = run_checks(ordered)
        _write_outputs(spec, out, ordered, checks)
        seconds = time.perf_counter() - start
        _log_run(out, command, seconds, ran, done)
    return SuiteOutcome(out, ordered, checks, done, ran, seconds)


def _log_run(out: Path, command: str | None, seconds: float, ran: int, done: int) -> None:
    """Append this run to ``OUT/runs.json`` (the report's account of how the data were made)."""
    path = out / "runs.json"
    try:
        runs = json.loads(path.read_text(encoding="utf-8"))["runs"]
    except (OSError, ValueError, KeyError):
        runs = []
    runs.append({"seconds": seconds, "ran": ran, "already_done": done,
                 "provenance": provenance(command or "decpomdp benchmark")})
    atomic_write_text(path, dump_record({"runs": runs}))


def _run(spec, todo, records, cells_dir, runner, progress, command, on_record) -> None:
    from tqdm.auto import tqdm

    command = command or "decpomdp benchmark"

    def keep(cell: SuiteCell, result: dict[str, Any] | None) -> None:
        records[cell.index] = write_record(cells_dir, cell, _record(spec, cell, result, command))
        if on_record is not None:
            on_record(records[cell.index])

    for cell in todo:
        if cell.skipped is not None:
            keep(cell, None)
    running = _order([c for c in todo if c.skipped is None])
    # cells on large models first, one at a time (two of them could exhaust the memory)
    heavy = [[c] for c in running if c.task.heavy]
    batches = heavy + [[c for c in running if not c.task.heavy]]
    bar = tqdm(total=len(running), unit="cell", desc=spec.name, disable=not progress,
               dynamic_ncols=True)
    try:
        with cell_failures(spec.name):
            for batch in batches:
                calls = [(TASK, c.task) for c in batch]
                for i, result in runner.map_unordered(run_cell, calls):
                    keep(batch[i], result)
                    bar.set_postfix_str(batch[i].task.label[:60], refresh=False)
                    bar.update(1)
    finally:
        bar.close()


def _write_outputs(spec: SuiteSpec, out: Path, records: list[dict], checks: list[dict]) -> None:
    from decpomdp.suite.report import summary_markdown

    stable = [{k: v for k, v in r.items() if k not in RUN_KEYS} for r in records]
    timings = {r["key"]: {"problem": r["problem"], "criterion": r["criterion"],
                          "method": r["method"], "seconds": r.get("seconds"),
                          "provenance": r.get("provenance")} for r in records}
    atomic_write_text(out / "records.json", dump_record(
        {"suite": spec.name, "format": CELL_FORMAT, "records": stable, "checks": checks}))
    atomic_write_text(out / "timings.json", dump_record({"suite": spec.name, "timings": timings}))
    atomic_write_text(out / "summary.md", summary_markdown(stable, checks, title=spec.name))
