"""What one cell runs: by default a batch of trials of the learner, then their evaluation.

A task is any importable function ``task(cell: CellTask) -> dict``
(:data:`decpomdp.engine.cells.Task`) whose dict holds ``"scores"``: one test score per
trial, or a ``(trials, episodes)`` nested list. Extra JSON-ready keys are kept in the
cell's result file. A sweep file names its task as ``"module:function"``; it must be
importable in every worker (on a Ray cluster: on every node).
"""

from __future__ import annotations

import functools
import time
import typing
from typing import Any

import numpy as np

from decpomdp.engine.cells import set_threads
from decpomdp.sweeps.cells import CellTask

__all__ = ["learn_and_evaluate"]


@functools.lru_cache(maxsize=8)
def _model(path: str, discount: float | None):
    # One worker runs many cells of few problems: load each problem once per process.
    from decpomdp.problems import load

    return load(path, discount=discount)


def learn_and_evaluate(cell: CellTask) -> dict[str, Any]:
    """The default task: ``learn`` ``cell.trials`` trials from ``cell.seed``, then ``evaluate``.

    Each trial is tested on its own testing stream (``evaluate(seed=None)``), so
    the scores equal those of ``decpomdp learn PROBLEM --seed SEED --trials K``.

    Returns ``{"scores": (trials, episodes) list, "learn_seconds", "evaluate_seconds"}``
    plus the learner's diagnostics where its result has them.
    """
    from decpomdp.evaluation import evaluate
    from decpomdp.learning import LearnerConfig, learn

    set_threads(cell.threads)
    model = _model(cell.problem_path, cell.discount)
    config = LearnerConfig(**cell.config)
    start = time.perf_counter()
    result = learn(
        model, config=config, steps=cell.steps, trials=cell.trials, seed=cell.seed,
        engine=typing.cast(Any, cell.engine),
    )
    learned = time.perf_counter()
    scores = evaluate(
        model, result, test_steps=cell.test_steps, episodes=cell.episodes, greedy=cell.greedy,
    )
    out: dict[str, Any] = {
        "scores": np.asarray(scores, dtype=np.float64).reshape(cell.trials, -1).tolist(),
        "learn_seconds": learned - start,
        "evaluate_seconds": time.perf_counter() - learned,
    }
    diagnostics = _diagnostics(result)
    if diagnostics:
        out["diagnostics"] = diagnostics
    return out


def _diagnostics(result: Any) -> dict[str, Any]:
    """The result's win/lose and impossible-observation counts, summed over trials (if any)."""
    out = {}
    for name in ("wins", "losses", "impossible"):
        value = getattr(result, name, None)
        if value is not None:
            try:
                out[name] = int(np.sum(value))
            except (TypeError, ValueError):
                continue
    return out
