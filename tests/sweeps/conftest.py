"""Fixtures for the sweep tests: the stand-in task on the import path, sweep files to run."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
if str(HERE) not in sys.path:  # so that `import sweep_standin` works here and in spawned workers
    sys.path.insert(0, str(HERE))
os.environ["PYTHONPATH"] = os.pathsep.join(
    p for p in (str(HERE), os.environ.get("PYTHONPATH", "")) if p
)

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


@pytest.fixture
def standin_file(tmp_path: Path) -> Path:
    """A 2 problems x 6 points stand-in sweep (one grid point fails the WoLF condition)."""
    path = tmp_path / "standin.toml"
    path.write_text(STANDIN)
    return path


def learner_available() -> bool:
    """Whether the real learner (issue 3) has landed: ``learn`` and ``evaluate`` import."""
    try:
        from decpomdp.evaluation import evaluate  # noqa: F401
        from decpomdp.learning import LearnerConfig, learn  # noqa: F401
    except ImportError:
        return False
    return True
