"""Figures of the reproduction: Figure 3 (a sample test run) and learning curves."""

from __future__ import annotations

import os

import numpy as np

from decpomdp._atomic import atomic_open
from decpomdp.evaluation.report import Reproduction, moving_average

__all__ = ["figure3", "learning_curves"]

_NAMES = {"paper-grid": "Grid world", "dectiger": "Dec-Tiger"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | os.PathLike) -> None:
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=120, bbox_inches="tight")


def figure3(rep: Reproduction, path: str | os.PathLike) -> None:
    """The discounted reward collected along one test run of a learned policy, per problem.

    As the paper's Figure 3: the cumulative ``sum_{t'<=t} gamma^t' r_t'`` against
    ``t``, with the per-step rewards as bars.
    """
    plt = _pyplot()
    rows = rep.rows
    fig, axes = plt.subplots(1, len(rows), figsize=(5.5 * len(rows), 4), squeeze=False)
    gamma = rep.config.discount
    for ax, row in zip(axes[0], rows):
        r = np.asarray(row.sample_run, dtype=float)
        t = np.arange(len(r))
        cumulative = np.cumsum(gamma**t * r)
        ax.bar(t, r, color="0.8", label="reward r_t")
        ax.plot(t, cumulative, color="C0", lw=2, label="discounted total up to t")
        ax.axhline(0, color="0.4", lw=0.5)
        ax.set_title(
            f"{_NAMES.get(row.problem, row.problem)}: one test run (total {cumulative[-1]:.2f})"
        )
        ax.set_xlabel("test step t")
        ax.set_ylabel("reward")
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(
        f"Sample runs with learned policies (trial 0, seed {rep.config.seed}, gamma = {gamma})"
    )
    _save(fig, path)
    plt.close(fig)


#: The most steps a learning curve is drawn at (about one per pixel of its panel).
CURVE_POINTS = 1000


def learning_curves(rep: Reproduction, path: str | os.PathLike, window: int = 200) -> None:
    """Reward per learning step, moving average over ``window`` steps: mean and band over trials.

    The curves are drawn at every step up to :data:`CURVE_POINTS` steps, and at
    evenly spaced steps beyond (the mean and quartiles over 2,000 trials at each of
    10,000 steps would take seconds to form for no visible difference).
    """
    plt = _pyplot()
    rows = [r for r in rep.rows if r.curve is not None]
    fig, axes = plt.subplots(
        1, max(1, len(rows)), figsize=(5.5 * max(1, len(rows)), 4), squeeze=False
    )
    for ax, row in zip(axes[0], rows):
        curve = np.asarray(row.curve, dtype=np.float64)
        every = -(-curve.shape[1] // CURVE_POINTS)
        at = np.arange(curve.shape[1] - 1, -1, -every)[::-1]  # ends at the last step
        smooth = moving_average(curve, window, at)
        steps = at + 1
        mean = smooth.mean(axis=0)
        lo, hi = np.percentile(smooth, [25, 75], axis=0)
        ax.fill_between(steps, lo, hi, color="C0", alpha=0.25, label="25-75% of trials")
        ax.plot(steps, mean, color="C0", lw=1.5, label=f"mean over {smooth.shape[0]} trials")
        ax.set_title(f"{_NAMES.get(row.problem, row.problem)}: learning curve")
        ax.set_xlabel("learning step")
        ax.set_ylabel(f"reward per step ({window}-step moving average)")
        ax.legend(loc="best", fontsize=8)
    _save(fig, path)
    plt.close(fig)
