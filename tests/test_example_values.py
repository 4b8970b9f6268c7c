"""Small runs whose digits the documentation's examples once showed, held as regression checks.

Each call is as a reader would type it; a change in the digits is a change in what the
library computes (seeds, kernels, planners) and must be deliberate. The guide pages run
the same calls at other sizes; these sizes have no page of their own.
"""

from __future__ import annotations

import tempfile

import pytest

import decpomdp
from decpomdp.evaluation import evaluate
from decpomdp.planning import plan, solve_mmdp


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger")


def test_the_paper_preset_on_the_grid():
    from decpomdp.learning import LearnerConfig, learn

    grid = decpomdp.load("paper-grid")
    result = learn(grid, LearnerConfig.preset("paper"), steps=2_000, trials=8, seed=0)
    scores = evaluate(grid, result)  # (trials, 1): sum over t < 50 of 0.95^t r_t
    assert scores.shape == (8, 1) and round(float(scores.mean()), 2) == 23.31


def test_the_factored_learner_on_four_robots():
    from decpomdp.learning.factored import learn_factored

    robots = learn_factored(decpomdp.load("robot-grid:agents=4"), steps=1_000, trials=4, seed=0)
    assert round(float(robots.scores.mean()), 2) == 71.47


def test_mbdp_and_the_bounds_on_dectiger(tiger):
    mbdp = plan(tiger, 50, "mbdp", discount=0.95, max_trees=5, work_limit=20_000)
    assert (round(mbdp.value, 4), mbdp.budget, mbdp.work, mbdp.work_unit) == (
        23.8546, None, 2351, "belief backups")
    scores = evaluate(tiger, mbdp.policy, episodes=500, seed=0, discount=0.95)
    assert round(float(scores.mean()), 2) == 22.0
    bound = plan(tiger, 50, "bound", discount=0.95, work_limit=100_000)
    assert (round(bound.value, 3), round(bound.upper, 3)) == (114.841, 115.452)
    assert round(plan(tiger, 50, "mmdp", discount=0.95).value, 3) == 369.222
    assert round(solve_mmdp(tiger, discount=0.95).value, 4) == 400.0


def test_a_tiny_sweep():
    from decpomdp.sweeps import parse_sweep, run_sweep

    spec = parse_sweep("""
[sweep]
name = "tiny"
problems = ["dectiger"]
discount = 0.95
seed = 1
trials = 4
steps = 500

[grid]
tau = [1.0, 3.0]
""")
    with tempfile.TemporaryDirectory() as out:
        outcome = run_sweep(spec, out, workers=1)
    assert outcome.ran == 2
    assert [(r["point"], round(r["mean"], 2)) for r in outcome.records] == [
        ({"tau": 1.0}, -252.43), ({"tau": 3.0}, -206.04)]
