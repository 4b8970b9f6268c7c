"""Table 1 of the paper (SPEC 6): its settings, its records, and how they are written.

:class:`ProtocolConfig` holds the reproduction's settings; a :class:`Reproduction` has one
:class:`ProblemRow` per problem (the learned row and the reference rows, computed by the
suite's methods: :mod:`decpomdp.suite.table1`), and the ablations one :class:`AblationRow`
per variant and problem. The writers render them as Markdown, CSV and JSON.
"""

from __future__ import annotations

import csv
import io
import json
import math
import platform
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from decpomdp._json import to_jsonable
from decpomdp.evaluation.statistics import Summary
from decpomdp.learning import LearnerConfig
from decpomdp.learning.selection import candidate_steps

__all__ = ["PAPER_VALUES", "PLANNER_WORK", "BOUND_WORK", "ProtocolConfig", "ProblemRow",
           "Reproduction", "AblationRow", "table1_markdown", "table1_csv", "table1_json",
           "ablations_markdown", "ablations_csv", "moving_average"]

#: Table 1 of the paper: average total discounted reward of a 50-step run.
PAPER_VALUES = {"paper-grid": 34.001, "dectiger": 11.049}

#: Default work budgets of the reference rows (SPEC 10): the planner row's controller
#: search per size (in evaluations of a 2-node controller pair on an 81-state model,
#: :func:`decpomdp.suite.tasks.controller_work`) and the centralized bound (point
#: backups). With these, every Dec-Tiger search and the grid's 2-node search run to their
#: end, the grid's 5-node search stops where 20 s of an unloaded machine stopped it (about
#: 80 evaluations), and the bound converges on both problems (the grid needs 5.3 million
#: backups).
PLANNER_WORK = 20_000
BOUND_WORK = 10_000_000


@dataclass(frozen=True)
class ProtocolConfig:
    """Settings of the reproduction (SPEC 6); defaults are the paper's protocol."""

    trials: int = field(default=2000, metadata={"doc": "independent trials per problem"})
    steps: int = field(default=10_000, metadata={"doc": "learning steps per trial"})
    test_steps: int = field(default=50, metadata={"doc": "length of the test run"})
    seed: int = field(default=0, metadata={"doc": "run seed; trial i uses child i of it"})
    discount: float = field(default=0.95, metadata={"doc": "gamma for both problems (SPEC 3)"})
    greedy: bool = field(
        default=False, metadata={"doc": "test with greedy instead of sampled actions"}
    )
    reading: Literal["trials", "one-policy"] = field(
        default="trials",
        metadata={
            "doc": "'trials': one test run per independently learned policy (SPEC 6); "
            "'one-policy': one learned policy tested over `trials` runs (the paper's other reading)"
        },
    )
    planner_sizes: str = field(
        default="2,5",
        metadata={
            "doc": "controller sizes (nodes per agent, comma-separated) tried for the planner "
            "row, the best 50-step score kept ('' or '0': skip the row)"
        },
    )
    planner_time_limit: float = field(
        default=600.0,
        metadata={"doc": "safety stop: seconds of controller search per size and problem (a "
                  "row it stops depends on the machine, says so, and is not cached)"},
    )
    planner_work_limit: int = field(
        default=PLANNER_WORK,
        metadata={"doc": "controller search per size and problem, in evaluations of 2-node "
                  "controllers on 81 states (larger systems cost more units): the row's "
                  "deterministic budget"},
    )
    bound_time_limit: float = field(
        default=1800.0,
        metadata={
            "doc": "safety stop: seconds for the centralized POMDP bound per problem (0: skip "
            "the row; a row it stops depends on the machine, says so, and is not cached)"
        },
    )
    bound_work_limit: int = field(
        default=BOUND_WORK,
        metadata={
            "doc": "point backups of the centralized POMDP bound per problem: the row's "
            "deterministic budget; it stops earlier once upper - lower <= 1% of |upper|"
        },
    )
    decentralized_bound_work_limit: int = field(
        default=1,
        metadata={
            "doc": "BG solutions of FB-HSVI (decpomdp.planning.occupancy.search) for the "
            "decentralized upper bound per problem (0: skip the row); 1 gives its initial "
            "bound at b0, the heuristic's (Q_BG, or one Bellman step on the centralized "
            "bound); bound_time_limit is its safety stop"
        },
    )
    mbdp_max_trees: int = field(
        default=5,
        metadata={
            "doc": "trees per agent and stage of the MBDP planner in the planner row "
            "(0: no MBDP)"
        },
    )
    record_curves: bool = field(
        default=True, metadata={"doc": "record the reward of every learning step (learning curves)"}
    )

    def __post_init__(self) -> None:
        from decpomdp.errors import ConfigError

        for name in ("trials", "test_steps"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.steps < 0:
            raise ConfigError(f"steps must be >= 0, got {self.steps}")
        if not 0.0 <= self.discount < 1.0:
            raise ConfigError(f"discount must be in [0, 1), got {self.discount}")
        try:
            sizes = self.sizes()
        except ValueError:
            raise ConfigError(
                f"planner_sizes must be comma-separated integers, got {self.planner_sizes!r}"
            ) from None
        if any(n < 1 for n in sizes):
            raise ConfigError(f"planner_sizes must be >= 1, got {self.planner_sizes!r}")
        if self.bound_time_limit < 0:
            raise ConfigError(f"bound_time_limit must be >= 0, got {self.bound_time_limit}")
        if not self.planner_time_limit > 0:
            raise ConfigError(f"planner_time_limit must be > 0, got {self.planner_time_limit}")
        if self.decentralized_bound_work_limit < 0:
            raise ConfigError(f"decentralized_bound_work_limit must be >= 0, got "
                              f"{self.decentralized_bound_work_limit}")
        for name in ("planner_work_limit", "bound_work_limit"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.mbdp_max_trees < 0:
            raise ConfigError(f"mbdp_max_trees must be >= 0, got {self.mbdp_max_trees}")
        if self.reading not in ("trials", "one-policy"):
            raise ConfigError(f"reading must be 'trials' or 'one-policy', got {self.reading!r}")

    def sizes(self) -> tuple[int, ...]:
        """The controller sizes of :attr:`planner_sizes` (empty: no planner row)."""
        text = self.planner_sizes.replace(" ", "")
        if text in ("", "0"):
            return ()
        return tuple(int(x) for x in text.split(","))


@dataclass
class ProblemRow:
    """One problem's line of Table 1, with what the figures need."""

    problem: str
    paper: float | None
    learned: Summary
    init_only: Summary
    random: Summary
    mmdp_bound: float
    mmdp_simulated: Summary
    planner: float | None
    planner_detail: dict | None
    scores: np.ndarray
    curve: np.ndarray | None  # (n_curve_trials, steps) float32 rewards, or None
    sample_run: np.ndarray  # (test_steps,) rewards of one test run of trial 0's policy
    diagnostics: dict
    seconds: float
    pomdp_lower: float | None = None
    pomdp_upper: float | None = None
    pomdp_detail: dict | None = None
    decentralized_upper: float | None = None
    decentralized_detail: dict | None = None

    def to_dict(self) -> dict:
        """The JSON record of this row (keys of ``decpomdp reproduce --json``)."""
        return {
            "problem": self.problem,
            "paper": self.paper,
            "mean": self.learned.mean,
            "stderr": self.learned.stderr,
            "ci95": list(self.learned.ci95),
            "n": self.learned.n,
            "init_only": self.init_only.mean,
            "init_only_stderr": self.init_only.stderr,
            "random": self.random.mean,
            "random_stderr": self.random.stderr,
            "mmdp_bound": self.mmdp_bound,
            "mmdp_simulated": self.mmdp_simulated.mean,
            "mmdp_simulated_stderr": self.mmdp_simulated.stderr,
            "planner": self.planner,
            "planner_method": (self.planner_detail or {}).get("method"),
            "planner_detail": self.planner_detail,
            "pomdp_lower": self.pomdp_lower,
            "pomdp_upper": self.pomdp_upper,
            "pomdp_detail": self.pomdp_detail,
            "decentralized_upper": self.decentralized_upper,
            "decentralized_detail": self.decentralized_detail,
            "diagnostics": self.diagnostics,
            "seconds": self.seconds,
        }


@dataclass
class Reproduction:
    """Table 1: one :class:`ProblemRow` per problem, and how it was made."""

    rows: list[ProblemRow]
    config: ProtocolConfig
    learner: LearnerConfig
    seconds: float


@dataclass
class AblationRow:
    """One ablation on one problem: its score, or why it does not apply.

    ``seconds``: the time its learning and tests took (0 for a row that repeats another).
    """

    label: str
    problem: str
    overrides: dict
    summary: Summary | None
    note: str = ""
    seconds: float = 0.0

    def to_dict(self) -> dict:
        out: dict = {"label": self.label, "problem": self.problem, "overrides": self.overrides}
        out.update(self.summary.to_dict() if self.summary else {"mean": None})
        out["note"] = self.note
        out["seconds"] = self.seconds
        return out



_NAMES = {"paper-grid": "Grid world", "dectiger": "Dec-Tiger"}


def _fmt(x: float | None, digits: int = 3) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _ci(interval: tuple[float, float], digits: int) -> str:
    """``[low, high]``; ``n/a`` for one score, whose interval is NaN (decpomdp.statistics)."""
    lo, hi = interval
    return "n/a" if math.isnan(lo) else f"[{lo:.{digits}f}, {hi:.{digits}f}]"


def table1_markdown(rep: Reproduction) -> str:
    """Table 1 beside the paper's values, one row per problem (Markdown)."""
    c = rep.config
    what = "independent trials" if c.reading == "trials" else "test runs of one learned policy"
    steps = f"{c.steps} learning steps"
    K = rep.learner.candidates
    if K > 1 and c.steps > 0:
        steps = (f"{c.steps} environment steps ({K} candidates of "
                 f"{candidate_steps(rep.learner, c.steps)} learning steps and "
                 f"{K * rep.learner.selection_runs * rep.learner.selection_steps} steps of "
                 f"selection runs)")
    lines = [
        f"Total discounted reward of a {c.test_steps}-step test run (gamma = {c.discount}), "
        f"mean over {c.trials} {what} "
        f"of {steps} (seed {c.seed}).",
        "",
        "| Problem | Paper | This library (mean ± s.e.) | 95% CI | Untrained init | "
        "Uniform random | MMDP optimum (upper bound) | Centralized POMDP bound "
        "[lower, upper] | Decentralized upper bound (FB-HSVI) | Planner row (decentralized) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rep.rows:
        pomdp = (
            "—" if r.pomdp_upper is None
            else f"[{r.pomdp_lower:.3f}, {r.pomdp_upper:.3f}]"
        )
        lines.append(
            f"| {_NAMES.get(r.problem, r.problem)} | {_fmt(r.paper)} | {r.learned} | "
            f"{_ci(r.learned.ci95, 3)} | {r.init_only} | {r.random} | {r.mmdp_bound:.3f} | "
            f"{pomdp} | {_fmt(r.decentralized_upper)} | {_fmt(r.planner)} |"
        )
    lines += [
        "",
        "Untrained init: 0 learning steps (theta = Q*/tau). Uniform random: theta = 0. "
        "MMDP optimum: exact backward induction on the fully observable, centralized model "
        f"(simulated over {c.trials} runs: "
        + ", ".join(f"{_NAMES.get(r.problem, r.problem)} {r.mmdp_simulated}" for r in rep.rows)
        + "). Centralized POMDP bound: the optimum of the team that shares every "
        "observation (an upper bound on every decentralized policy), bracketed by "
        "point-based lower and upper bounds (decpomdp.planning.relaxations.pomdp). "
        "Decentralized upper bound: FB-HSVI's upper bound at b0 on the best decentralized policy "
        "(decpomdp.planning.occupancy.search; "
        + "; ".join(
            f"{_NAMES.get(r.problem, r.problem)}: heuristic "
            f"{r.decentralized_detail.get('heuristic')}, {r.decentralized_detail.get('work')} "
            "BG solutions"
            for r in rep.rows
            if r.decentralized_detail
        )
        + f"; at most {c.decentralized_bound_work_limit}). Planner row: exact "
        f"{c.test_steps}-step score of the better of the decentralized policies it tries ("
        + "; ".join(
            f"{_NAMES.get(r.problem, r.problem)}: {r.planner_detail['method']}"
            for r in rep.rows
            if r.planner_detail
        )
        + f"; tried: MBDP with {c.mbdp_max_trees} trees per agent and stage"
        + (f", controllers of sizes {c.planner_sizes}, {c.planner_work_limit} work units "
           "each" if c.sizes() else "")
        + f"; the bound: at most {c.bound_work_limit} point backups"
        + "). The suite benchmark (decpomdp benchmark, docs/benchmarks.md) tries every "
        "planner.",
    ]
    return "\n".join(lines) + "\n"


def table1_csv(rep: Reproduction) -> str:
    """Table 1 as CSV, one line per problem."""
    out = io.StringIO()
    fields = [
        "problem",
        "paper",
        "mean",
        "stderr",
        "ci95_low",
        "ci95_high",
        "n",
        "init_only",
        "init_only_stderr",
        "random",
        "random_stderr",
        "mmdp_bound",
        "mmdp_simulated",
        "mmdp_simulated_stderr",
        "planner",
        "planner_method",
        "pomdp_lower",
        "pomdp_upper",
        "decentralized_upper",
    ]
    writer = csv.DictWriter(out, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for r in rep.rows:
        d = r.to_dict()
        d["ci95_low"], d["ci95_high"] = d.pop("ci95")
        writer.writerow({k: d[k] for k in fields})
    return out.getvalue()


def table1_json(rep: Reproduction, extra: dict | None = None) -> str:
    """Table 1 as one JSON object with the configs, seeds, library version and wall time."""
    from decpomdp._version import __version__

    obj = {
        "rows": [r.to_dict() for r in rep.rows],
        "trials": rep.config.trials,
        "steps": rep.config.steps,
        "seed": rep.config.seed,
        "seconds": rep.seconds,
        "protocol": rep.config,
        "learner": rep.learner,
        "version": __version__,
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "cpus": _cpus(),
        },
    }
    obj.update(extra or {})
    return json.dumps(to_jsonable(obj), indent=2) + "\n"


def _cpus() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def ablations_markdown(rows: Sequence[AblationRow], problems: Sequence[str]) -> str:
    """The ablation table: one line per variant, one column per problem (mean ± s.e. [CI])."""
    head = "| Variant | " + " | ".join(_NAMES.get(p, p) for p in problems) + " |"
    lines = [head, "|---|" + "---:|" * len(problems)]
    labels = list(dict.fromkeys(r.label for r in rows))
    by = {(r.label, r.problem): r for r in rows}
    for label in labels:
        cells = []
        for p in problems:
            r = by.get((label, p))
            if r is None or r.summary is None:
                cells.append("n/a")
            else:
                cells.append(f"{r.summary} {_ci(r.summary.ci95, 2)}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def ablations_csv(rows: Sequence[AblationRow]) -> str:
    """The ablation rows as CSV."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["label", "problem", "mean", "stderr", "ci95_low", "ci95_high", "n", "note"])
    for r in rows:
        if r.summary is None:
            writer.writerow([r.label, r.problem, "", "", "", "", "", r.note])
        else:
            lo, hi = r.summary.ci95
            writer.writerow(
                [r.label, r.problem, r.summary.mean, r.summary.stderr, lo, hi, r.summary.n, r.note]
            )
    return out.getvalue()


def moving_average(x: np.ndarray, window: int, at: np.ndarray | None = None) -> np.ndarray:
    """Trailing moving average over the last axis (``window`` clipped to the length).

    Entry ``t`` is the mean of ``x[..., max(0, t - window + 1) : t + 1]``. ``at``: the
    steps ``t`` to return (increasing indices), all of them by default.
    """
    steps = x.shape[-1]
    window = max(1, min(window, steps))
    t = np.arange(steps) if at is None else np.asarray(at, dtype=np.int64)
    c = np.cumsum(x, axis=-1, dtype=np.float64)
    total = c if at is None else c[..., t]  # (the prefixes below are gathered before the -=)
    early = t - window  # the prefix to take off: x[..., : t - window + 1]
    late = early >= 0
    total[..., late] -= c[..., early[late]]
    return total / np.minimum(t + 1, window)
