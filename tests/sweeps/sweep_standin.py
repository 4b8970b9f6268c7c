"""A stand-in task and config for testing the sweep machinery without the learner.

Importable as ``sweep_standin`` (``tests/sweeps/conftest.py`` puts this folder on
``sys.path`` and ``PYTHONPATH``, so spawned workers and Ray workers find it too).
The scores depend only on the cell's seed and config, exactly as a real task's do.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Literal

from decpomdp._rng import resolve_rng, spawn_seeds
from decpomdp.errors import ConfigError
from decpomdp.sweeps import CellTask


@dataclass(frozen=True)
class StandinConfig:
    """Four fields shaped like LearnerConfig's, with its WoLF rule."""

    beta: float = 0.05
    alpha_win: float = 0.001
    alpha_lose: float = 0.004
    actor: Literal["natural", "vanilla"] = "natural"

    def __post_init__(self) -> None:
        if not self.alpha_lose > self.alpha_win:
            raise ConfigError(
                f"alpha_lose ({self.alpha_lose}) must exceed alpha_win ({self.alpha_win})"
            )


def standin_task(cell: CellTask) -> dict:
    """Scores ``N(10 * beta - alpha_win, 1)`` per trial and episode, from the trial's own seed.

    ``STANDIN_DELAY`` (seconds) makes each cell slow, so that a test can kill a sweep mid-way.
    """
    time.sleep(float(os.environ.get("STANDIN_DELAY", "0")))
    if os.environ.get("STANDIN_FAIL") == cell.problem:
        raise ValueError("deliberate failure")
    loc = 10 * cell.config["beta"] - cell.config["alpha_win"] + len(cell.problem)
    scores = [
        resolve_rng(seq).normal(loc, 1.0, size=cell.episodes).tolist()
        for seq in spawn_seeds(cell.seed, cell.trials)
    ]
    return {"scores": scores, "pid": os.getpid()}


#: A 2 problems x 6 points sweep of the stand-in (one grid point fails the WoLF condition).
STANDIN = """
[sweep]
name = "standin"
problems = ["paper-grid", "dectiger"]
seed = 7
trials = 5
steps = 100
episodes = 2
task = "sweep_standin:standin_task"
config_class = "sweep_standin:StandinConfig"
where = ["alpha_lose > alpha_win"]

[config]
actor = "natural"

[grid]
beta = [0.01, 0.1]
alpha_win = [0.001, 0.01]
alpha_lose = [0.004, 0.02]
"""

