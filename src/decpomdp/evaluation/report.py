"""Writing the reproduction: Table 1 as Markdown, CSV and JSON; the ablation table."""

from __future__ import annotations

import csv
import io
import json
import math
import platform
from collections.abc import Sequence

import numpy as np

from decpomdp._json import to_jsonable
from decpomdp.evaluation.protocol import AblationRow, Reproduction
from decpomdp.learning.selection import candidate_steps

__all__ = ["table1_markdown", "table1_csv", "table1_json", "ablations_markdown", "ablations_csv"]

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
        "point-based lower and upper bounds (decpomdp.planning.relaxations.pomdp). Decentralized upper "
        "bound: FB-HSVI's upper bound at b0 on the best decentralized policy "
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
