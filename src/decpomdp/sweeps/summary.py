"""A sweep's statistics, summary table (CSV and Markdown) and sensitivity figure.

Each cell's score is the mean over its trials of each trial's test score
(the mean over its test episodes), summarised by :class:`decpomdp.statistics.Summary`:
``stderr = std(ddof=1) / sqrt(trials)``; the 95% confidence interval is
``mean ± t_{0.975, trials-1} * stderr`` (``Summary.ci95_t``: Student's t, since
sweeps use few trials per cell; with many trials it is the normal ``1.96`` of
Table 1). One trial has no standard error: ``NaN`` (``null`` in the cell's JSON).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from decpomdp._atomic import atomic_open, atomic_write_text
from decpomdp.statistics import Summary, t_quantile_975

__all__ = ["cell_statistics", "t_quantile_975", "table_rows", "write_tables", "write_figure"]


def cell_statistics(scores: Any) -> dict[str, Any]:
    """Trial scores, mean, stderr and ci95 of ``(trials,)`` or ``(trials, episodes)`` scores.

    The statistics are :class:`decpomdp.statistics.Summary`'s over the per-trial
    means, with its Student-t interval ``ci95_t`` (``NaN`` stderr and interval for
    one trial; all ``NaN`` for none).
    """
    arr = np.asarray(scores, dtype=np.float64)
    per_trial = arr.reshape(arr.shape[0], -1).mean(axis=1) if arr.ndim > 1 else arr.ravel()
    if per_trial.size == 0:  # the runner reports the missing trials by name
        return {"trial_scores": [], "mean": math.nan, "stderr": math.nan,
                "ci95": [math.nan, math.nan]}
    stats = Summary.of(per_trial)
    return {
        "trial_scores": per_trial.tolist(),
        "mean": stats.mean,
        "stderr": stats.stderr,
        "ci95": list(stats.ci95_t),
    }


def _fmt(value: Any) -> str:
    """CSV text: full precision for floats (repr round-trips), so tables compare exactly."""
    if isinstance(value, float):
        return repr(value)
    if value is None:
        return ""
    return str(value)


def table_rows(records: Sequence[dict], axes: Sequence[str]) -> tuple[list[str], list[list[Any]]]:
    """Header and rows of the summary table, one row per cell in file order."""
    header = ["problem", *axes, "trials", "mean", "stderr", "ci95_low", "ci95_high"]
    rows = []
    for r in records:
        point = r["point"]
        rows.append([
            r["problem"], *(point.get(a, r["config"].get(a)) for a in axes), r["trials"],
            r["mean"], r["stderr"], r["ci95"][0], r["ci95"][1],
        ])
    return header, rows


def write_tables(records: Sequence[dict], axes: Sequence[str], csv_path: os.PathLike | str,
                 md_path: os.PathLike | str, title: str = "") -> None:
    """Write the summary as CSV (exact numbers) and Markdown (rounded), atomically."""
    header, rows = table_rows(records, axes)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([_fmt(v) for v in row])
    atomic_write_text(csv_path, buf.getvalue())

    def md(value: Any) -> str:
        if value is None:
            return "n/a"
        if isinstance(value, float):
            return "nan" if math.isnan(value) else f"{value:.4g}" if abs(value) < 1e-3 else \
                f"{value:.3f}"
        return str(value)

    lines = [f"# {title}", ""] if title else []
    lines.append("| " + " | ".join(header) + " |")
    align = ["---"] * (1 + len(axes)) + ["---:"] * (len(header) - 1 - len(axes))
    lines.append("|" + "|".join(align) + "|")
    for row in rows:
        lines.append("| " + " | ".join(md(v) for v in row) + " |")
    atomic_write_text(md_path, "\n".join(lines) + "\n")


def _positions(values: list[Any]) -> tuple[list[float], bool, list[str] | None]:
    """x positions, whether a log axis fits, and tick labels for non-numeric values."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        xs = [float(v) for v in values]
        log = min(xs) > 0 and max(xs) / min(xs) >= 10
        return xs, log, None
    return list(range(len(values))), False, [str(v) for v in values]


def write_figure(
    records: Sequence[dict],
    problems: Sequence[str],
    x: str,
    lines: str | None,
    path: os.PathLike | str,
    title: str = "",
) -> None:
    """The sensitivity figure: mean score against ``x``, one line per value of ``lines``, with CIs.

    One panel per problem. Where other axes vary too, each plotted point is
    the best mean over them (the profile: how well the sweep can do at that
    ``x`` and line), and its CI is that cell's CI.
    """
    import matplotlib

    matplotlib.use("Agg")  # no display: draw to a file
    import matplotlib.pyplot as plt

    def key(v: Any) -> str:
        return repr(v)

    fig, axs = plt.subplots(1, len(problems), figsize=(5.2 * len(problems), 4.0), squeeze=False)
    for ax, problem in zip(axs[0], problems):
        mine = [r for r in records if r["problem"] == problem]
        x_values = list(dict.fromkeys(key(r["config"][x]) for r in mine))
        x_raw = {key(r["config"][x]): r["config"][x] for r in mine}
        xs, log, labels = _positions([x_raw[k] for k in x_values])
        line_values = [None] if lines is None else list(
            dict.fromkeys(key(r["config"][lines]) for r in mine)
        )
        # the other axes that take several values at one (x, line): those the profile maximises
        groups: dict[tuple[str, str], list[dict]] = {}
        for r in mine:
            lv_key = "" if lines is None else key(r["config"][lines])
            groups.setdefault((key(r["config"][x]), lv_key), []).append(r)
        others = sorted(
            a for a in {a for r in mine for a in r["point"]} - {x, lines}
            if any(len({key(r["config"][a]) for r in g}) > 1 for g in groups.values())
        )
        span = (max(xs) - min(xs)) or 1.0
        for j, lv in enumerate(line_values):
            # dodge the lines sideways a little so that their error bars do not hide each other
            shift = (j - (len(line_values) - 1) / 2) * 0.015
            means, lows, highs, pos = [], [], [], []
            for xv, xp in zip(x_values, xs):
                group = [r for r in mine if key(r["config"][x]) == xv
                         and (lines is None or key(r["config"][lines]) == lv)]
                group = [r for r in group if r["mean"] is not None]
                if not group:
                    continue
                best = max(group, key=lambda r: r["mean"])
                means.append(best["mean"])
                lo, hi = best["ci95"]
                # one trial has no CI: draw the point without a bar
                lows.append(0.0 if lo is None else best["mean"] - lo)
                highs.append(0.0 if hi is None else hi - best["mean"])
                pos.append(xp * 10 ** (2 * shift) if log else xp + shift * span)
            if not pos:
                continue
            label = None if lines is None else f"{lines} = {lv}"
            ax.errorbar(pos, means, yerr=[lows, highs], marker="o", capsize=3, label=label)
        if log:
            ax.set_xscale("log")
        if labels is not None:
            ax.set_xticks(xs, labels)
        ax.set_title(problem + (f" (best over {', '.join(others)})" if others else ""),
                     fontsize="medium")
        ax.set_xlabel(x)
        ax.set_ylabel("mean test score (95% CI)")
        ax.grid(True, alpha=0.3)
        if lines is not None:
            ax.legend(fontsize="small", title=lines if len(line_values) > 6 else None)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format=str(path).rsplit(".", 1)[-1], dpi=120)
    plt.close(fig)
