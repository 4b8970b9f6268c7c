"""The ablation table of ``decpomdp reproduce --ablations``: Table 1's learned row with one
part of the learner changed at a time, on the same seeds (SPEC 6)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from decpomdp.evaluation.report import AblationRow, ProtocolConfig
from decpomdp.evaluation.statistics import Summary
from decpomdp.learning import LearnerConfig
from decpomdp.suite.table1 import learner_options, table1_task
from decpomdp.suite.tasks import learned

__all__ = ["ABLATIONS", "run_ablations"]

#: The ablations of ``decpomdp reproduce --ablations``: (label, LearnerConfig overrides).
ABLATIONS: tuple[tuple[str, dict], ...] = (
    ("full algorithm", {}),
    ("vanilla actor (theta += alpha delta phi)", {"actor": "vanilla"}),
    ("fixed step alpha_win", {"step_rule": "win"}),
    ("fixed step alpha_lose", {"step_rule": "lose"}),
    ("theta = 0 (no optimistic init)", {"init": "zero"}),
    ("softer optimistic init (tau = 10)", {"tau": 10.0}),
    ("joint tracking", {"tracking": "joint"}),
    ("independent tracking", {"tracking": "independent"}),
    ("paper-literal action estimates", {"action_estimate": "paper-literal"}),
    ("uniform action estimates", {"action_estimate": "uniform"}),
    ("reward-conditioned beliefs", {"reward_beliefs": True}),
)


def _resolved(model, learner: LearnerConfig) -> LearnerConfig:
    """``learner`` with ``tracking="auto"`` made the model's kind: one learner, one config."""
    from decpomdp.learning.arrays import resolve_tracking

    return dataclasses.replace(learner, tracking=resolve_tracking(model, learner))


def _scores(problem: str, learner: LearnerConfig, config: ProtocolConfig,
            progress: bool) -> np.ndarray:
    """The test scores of Table 1's learned row with ``learner`` (its ``learner`` method)."""
    task = table1_task(problem, config, "learner",
                       {**learner_options(learner, config), "steps": config.steps},
                       trials=config.trials)
    return learned(task, progress=progress)[1]


def run_ablations(
    config: ProtocolConfig | None = None,
    learner: LearnerConfig | None = None,
    problems: Sequence[str] = ("paper-grid", "dectiger"),
    progress: bool = False,
    reuse: Mapping[str, np.ndarray] | None = None,
    on_row: Callable[[AblationRow], None] | None = None,
) -> list[AblationRow]:
    """Each ablation of :data:`ABLATIONS` on each problem, all on the same seeds.

    Each is run as Table 1's learned row (:func:`~decpomdp.suite.table1.run_problem`,
    the same reading; ``config``: default ``ProtocolConfig()``). Ablations that come to
    the same learner on a problem (with ``tracking="auto"`` resolved to the model's kind:
    independent tracking is the full algorithm on a transition-independent model, joint
    tracking on a flat one) are run once: the same seeds give the same scores, and the
    repeated row's note names the row it repeats. ``reuse`` maps a problem to the test
    scores of the full algorithm already run on the same settings (Table 1's learned
    row, :attr:`ProblemRow.scores`), so that row is not run again. ``on_row`` is called
    with each row as it is done.
    """
    from decpomdp.errors import ConfigError
    from decpomdp.problems import load

    config = config or ProtocolConfig()
    base = dataclasses.replace(learner or LearnerConfig(), discount=config.discount)
    rows = []
    for name in problems:
        model = load(name, discount=config.discount)
        # the learners run so far on this problem, their tracking resolved: what each row was
        done: dict[LearnerConfig, tuple[str, np.ndarray]] = {}
        if reuse is not None and name in reuse:
            done[_resolved(model, base)] = ("Table 1's learned row", np.asarray(reuse[name]))
        for label, overrides in ABLATIONS:
            try:
                cfg = _resolved(model, dataclasses.replace(base, **overrides))
            except ConfigError as error:  # e.g. independent tracking on a flat model
                row = AblationRow(label, name, overrides, None, f"n/a: {error}")
            else:
                if cfg in done:
                    source, scores = done[cfg]
                    row = AblationRow(label, name, overrides, Summary.of(scores),
                                      f"the same learner as {source}: not run again")
                else:
                    start = time.perf_counter()
                    scores = _scores(name, cfg, config, progress)
                    done[cfg] = (f"{label!r}", scores)
                    row = AblationRow(label, name, overrides, Summary.of(scores),
                                      seconds=time.perf_counter() - start)
            rows.append(row)
            if on_row is not None:
                on_row(row)
    return rows
