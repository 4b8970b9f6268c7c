"""The reproduction protocol (SPEC 6), small: learner beats random; same seed, same table."""

import json

import numpy as np
import pytest

from decpomdp.evaluation import report
from decpomdp.evaluation.report import ProtocolConfig
from decpomdp.evaluation.statistics import Summary
from decpomdp.learning import learn
from decpomdp.planning import solve_mmdp_finite
from decpomdp.problems import load
from decpomdp.simulate import run_state_policy
from decpomdp.suite.table1 import reproduce, run_problem, sample_run

SMALL = ProtocolConfig(
    trials=32, steps=2000, planner_sizes="", bound_work_limit=20_000, mbdp_max_trees=2,
    record_curves=False, decentralized_bound_work_limit=0,  # the grid's takes minutes
)


@pytest.fixture(scope="module")
def small_run():
    return reproduce(SMALL)


def test_learner_beats_uniform_random_beyond_the_cis(small_run):
    for row in small_run.rows:
        learned_low = row.learned.ci95[0]
        random_high = row.random.ci95[1]
        assert learned_low > random_high, (row.problem, row.learned, row.random)


def test_rows_respect_the_upper_bound(small_run):
    for row in small_run.rows:
        # the MMDP optimum bounds every decentralized score, and every reference row
        assert max(row.learned.mean, row.init_only.mean, row.random.mean) < row.mmdp_bound
        # the centralized POMDP bracket sits below the MMDP and above every decentralized value
        assert row.pomdp_lower <= row.pomdp_upper <= row.mmdp_bound + 1e-9
        assert row.planner <= row.pomdp_upper + 1e-9
        assert row.learned.ci95[0] < row.pomdp_upper


def test_same_seed_gives_identical_tables(small_run):
    again = reproduce(SMALL)
    assert report.table1_markdown(again) == report.table1_markdown(small_run)
    assert report.table1_csv(again) == report.table1_csv(small_run)
    for a, b in zip(again.rows, small_run.rows):
        np.testing.assert_array_equal(a.scores, b.scores)


def test_other_seed_gives_other_scores(small_run):
    other = run_problem(
        "dectiger",
        ProtocolConfig(trials=32, steps=2000, seed=1, planner_sizes="", bound_work_limit=20_000,
                       mbdp_max_trees=2, record_curves=False),
    )
    assert not np.array_equal(other.scores, small_run.rows[1].scores)


def test_decentralized_bound_sits_between_the_planner_row_and_the_centralized_bound():
    row = run_problem(
        "dectiger",
        ProtocolConfig(trials=8, steps=0, planner_sizes="", bound_work_limit=20_000,
                       mbdp_max_trees=2, record_curves=False),
    )
    detail = row.decentralized_detail
    assert detail["method"] == "fbhsvi" and detail["budget"] == "work" and detail["work"] == 1
    # Q_BG bounds every decentralized policy, and is far below the team that shares
    # observations (Dec-Tiger: sharing them is worth a great deal)
    assert row.planner <= row.decentralized_upper + 1e-9
    assert detail["value"] <= row.decentralized_upper + 1e-9
    assert row.decentralized_upper < row.pomdp_lower - 10.0
    assert row.to_dict()["decentralized_upper"] == row.decentralized_upper


def test_sample_run_adds_up_to_the_trials_score():
    model = load("dectiger", discount=0.95)
    cfg = ProtocolConfig(trials=3, steps=500, planner_sizes="", bound_work_limit=20_000,
                         mbdp_max_trees=2)
    from decpomdp.evaluation import evaluate
    from decpomdp.learning import LearnerConfig

    result = learn(model, config=LearnerConfig(discount=0.95), steps=500, trials=3, seed=5)
    rewards = sample_run(model, result, cfg)
    assert rewards.shape == (50,)
    score = evaluate(model, result, test_steps=50)[0, 0]
    assert np.sum(0.95 ** np.arange(50) * rewards) == pytest.approx(score, abs=1e-9)
    # Dec-Tiger rewards are one of the joint rewards of the model
    assert set(np.round(rewards, 6)) <= set(np.round(model.R.ravel(), 6))


def test_simulated_mmdp_matches_exact_bound():
    model = load("paper-grid")
    solution = solve_mmdp_finite(model, 50, 0.95)
    s = Summary.of(run_state_policy(model, solution.policy, discount=0.95, runs=4000, rng=0))
    assert abs(s.mean - solution.value) < 4 * s.stderr


def test_json_has_the_documented_keys(small_run):
    obj = json.loads(report.table1_json(small_run))
    assert {"rows", "seconds", "trials", "steps", "seed"} <= set(obj)
    for row in obj["rows"]:
        assert {
            "problem",
            "paper",
            "mean",
            "stderr",
            "ci95",
            "init_only",
            "random",
            "mmdp_bound",
        } <= set(row)
    assert obj["rows"][0]["paper"] == 34.001 and obj["rows"][1]["paper"] == 11.049


def test_one_policy_reading_tests_one_learner_many_times():
    row = run_problem(
        "dectiger",
        ProtocolConfig(
            trials=16, steps=300, planner_sizes="", bound_work_limit=20_000, mbdp_max_trees=2,
            reading="one-policy", record_curves=False,
        ),
    )
    assert (
        row.learned.n == 16
        and row.diagnostics["wolf_wins"] + row.diagnostics["wolf_losses"] == 2 * 300
    )


def test_planner_row_is_a_decentralized_value_below_the_bound():
    cfg = ProtocolConfig(
        trials=8, steps=100, planner_sizes="2,5", planner_work_limit=200, bound_work_limit=20_000,
        record_curves=False,
    )
    row = run_problem("dectiger", cfg)
    tried = {t.get("n_nodes", "mbdp"): t["score"] for t in row.planner_detail["tried"]}
    assert set(tried) == {"mbdp", 2, 5} and row.planner == max(tried.values())
    assert row.to_dict()["planner_method"] == row.planner_detail["method"]
    # at least as good as both agents listening forever, and below the centralized optimum
    assert -2 * (1 - 0.95**50) / 0.05 - 1e-6 <= row.planner < row.mmdp_bound


def test_bad_planner_sizes_are_refused():
    from decpomdp.errors import ConfigError

    with pytest.raises(ConfigError, match="planner_sizes"):
        ProtocolConfig(planner_sizes="2,x")


@pytest.mark.parametrize("steps, window", [(7, 3), (5, 10), (1, 1), (12, 1), (9, 4), (30, 30)])
def test_moving_average_is_the_mean_of_the_trailing_window(steps, window):
    x = np.random.default_rng(steps).normal(size=(3, steps))
    w = min(window, steps)
    plain = np.array([[x[i, max(0, t - w + 1) : t + 1].mean() for t in range(steps)]
                      for i in range(3)])
    assert np.allclose(report.moving_average(x, window), plain, rtol=0, atol=1e-12)
    at = np.unique([0, steps // 2, steps - 1])
    every = report.moving_average(x, window)
    assert np.array_equal(report.moving_average(x, window, at), every[:, at])
