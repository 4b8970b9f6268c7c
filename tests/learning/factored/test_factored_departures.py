"""The factored learner's departures from the paper (issue 23): difference rewards, selection."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp.errors import ConfigError
from decpomdp.learning import factored as F
from decpomdp.learning.factored import reference as R
from decpomdp.learning.selection import candidate_steps, selection_seed
from decpomdp.problems import robot_grid

FIELDS = ("theta_loc", "theta_pair", "theta_bar_loc", "theta_bar_pair", "w_loc", "w_pair",
          "v_loc", "v_pair")


def reward_without(fa, k, x, a, y):
    """Brute force: the team reward of the step with robot ``k`` removed (its local term and
    every pair it belongs to)."""
    others = [j for j in range(fa.n_agents) if j != k]
    r = sum(fa.Rl[j, a[j], x[j], y[j]] for j in others)
    for i in others:
        for j in others:
            if i < j and fa.cells[i, y[i]] == fa.cells[j, y[j]]:
                r += fa.collision
    return r


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_difference_reward_is_the_reward_minus_the_reward_without_the_robot(data):
    model = robot_grid(6)
    fa = F.prepare_factored(model, F.FactoredConfig(reward_signal="difference"))
    assert fa.own_reward and fa.pair_share == 1.0
    # crowd the robots into few cells so that collisions, triples included, are common
    x = np.array(data.draw(st.lists(st.sampled_from([2, 4, 5, 8]), min_size=6, max_size=6)))
    a = np.array(data.draw(st.lists(st.integers(0, 3), min_size=6, max_size=6)))
    u = np.array(data.draw(st.lists(st.floats(0, 0.999999), min_size=6, max_size=6)))
    y, z, r, diff = R.environment(fa, x, a, u)
    y2, z2, r2 = model.step(x, a, u)
    np.testing.assert_array_equal(y, y2)
    assert r == pytest.approx(r2, abs=1e-12)
    for k in range(6):
        assert diff[k] == pytest.approx(r - reward_without(fa, k, x, a, y), abs=1e-12)


def test_difference_reward_counts_a_collision_in_full_for_each_robot_in_it():
    fa = F.prepare_factored(robot_grid(2), F.FactoredConfig(reward_signal="difference"))
    own = F.prepare_factored(robot_grid(2), F.FactoredConfig(reward_signal="own"))
    # both robots in the centre (cell 4 of the tile: local state 4 for each), staying put
    x, a, u = np.array([4, 4]), np.array([0, 0]), np.array([0.9999, 0.9999])
    y, z, r, diff = R.environment(fa, x, a, u)
    _, _, _, share = R.environment(own, x, a, u)
    assert fa.cells[0, y[0]] == fa.cells[1, y[1]]  # they met
    local = np.array([fa.Rl[k, a[k], x[k], y[k]] for k in range(2)])
    np.testing.assert_allclose(diff, local + fa.collision, atol=1e-12)
    np.testing.assert_allclose(share, local + 0.5 * fa.collision, atol=1e-12)
    assert r == pytest.approx(local.sum() + fa.collision, abs=1e-12)


@pytest.mark.parametrize("n, config", [
    (4, F.FactoredConfig(reward_signal="difference")),
    (5, F.FactoredConfig(reward_signal="difference", step_rule="lose", interactions=False)),
])
def test_engines_agree_with_the_difference_reward(n, config):
    model = robot_grid(n)
    kw = dict(steps=250, trials=2, seed=13, record_rewards=True)
    ref = F.learn_factored(model, config, engine="reference", **kw)
    com = F.learn_factored(model, config, engine="compiled", **kw)
    np.testing.assert_array_equal(ref.rewards, com.rewards)
    for name in (*FIELDS, "scores"):
        np.testing.assert_allclose(getattr(com, name), getattr(ref, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    # the signal changes what is learned, not the rewards of the first step's draws
    shared = F.learn_factored(model, config.replace(reward_signal="own"), engine="compiled",
                              **kw)
    assert not np.allclose(shared.v_loc, com.v_loc)


def test_run_scores_first_run_is_the_test_run_and_engines_agree():
    model = robot_grid(3)
    result = F.learn_factored(model, steps=200, trials=3, seed=2)
    fa = F.prepare_factored(model, F.FactoredConfig())
    com = F.run_scores(fa, result.theta_loc, result.theta_pair, 2, 0, 4, 30)
    ref = F.run_scores(fa, result.theta_loc, result.theta_pair, 2, 0, 4, 30, engine="reference")
    assert com.shape == (3, 4)
    np.testing.assert_allclose(com, ref, rtol=0, atol=1e-9)
    again = F.run_scores(fa, result.theta_loc, result.theta_pair, 2, 0, 1, 50)
    np.testing.assert_array_equal(again[:, 0], result.scores)
    assert len(set(com[0].tolist())) > 1  # the runs read different draws


SELECT = F.FactoredConfig(reward_signal="own", candidates=3, selection_runs=4,
                          selection_steps=10)
BUDGET = 3 * 4 * 10 + 3 * 150  # each candidate learns 150 steps


def test_selection_keeps_the_best_candidate_at_equal_experience():
    model = robot_grid(4)
    result = F.learn_factored(model, SELECT, steps=BUDGET, trials=2, seed=5)
    assert candidate_steps(F.FactoredConfig(candidates=3, selection_runs=4, selection_steps=10),
                           BUDGET) == 150
    assert result.steps == BUDGET and result.selection["candidate_steps"] == 150
    # independently: the pool is trials 3i + c of the selection seed, learned 150 steps
    plain = SELECT.replace(candidates=1)
    pool = F.learn_factored(model, plain, steps=150, trials=6, seed=selection_seed(5))
    fa = F.prepare_factored(model, plain)
    runs = F.run_scores(fa, pool.theta_loc, pool.theta_pair, selection_seed(5), 0, 4, 10)
    means = runs.mean(axis=1).reshape(2, 3)
    np.testing.assert_allclose(result.selection["scores"], means, rtol=0, atol=1e-12)
    assert result.selection["chosen"] == means.argmax(axis=1).tolist()
    rows = 3 * np.arange(2) + means.argmax(axis=1)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(result, name), getattr(pool, name)[rows])
    # the reported test run reads the trial's own testing stream, untouched by the selection
    held_out = F.evaluate_factored(fa, result.theta_loc, result.theta_pair, 5, 0, 50)
    np.testing.assert_array_equal(result.scores, held_out)


def test_selection_trial_alone_equals_it_in_a_batch_and_engines_agree():
    model = robot_grid(3)
    batch = F.learn_factored(model, SELECT, steps=BUDGET, trials=3, seed=8)
    alone = F.learn_factored(model, SELECT, steps=BUDGET, trials=1, seed=8, first_trial=2)
    for name in (*FIELDS, "scores"):
        np.testing.assert_array_equal(getattr(alone, name)[0], getattr(batch, name)[2])
    assert alone.selection["chosen"] == batch.selection["chosen"][2:]
    ref = F.learn_factored(model, SELECT, steps=BUDGET, trials=1, seed=8, first_trial=2,
                           engine="reference")
    for name in (*FIELDS, "scores"):
        np.testing.assert_allclose(getattr(ref, name), getattr(alone, name), rtol=0, atol=1e-9)
    assert ref.selection["chosen"] == alone.selection["chosen"]


def test_selection_budget_and_options_are_checked():
    with pytest.raises(ConfigError, match="selection steps"):
        F.learn_factored(robot_grid(2), SELECT, steps=3 * 4 * 10 + 2)
    for name in ("candidates", "selection_runs", "selection_steps"):
        with pytest.raises(ConfigError, match=name):
            F.FactoredConfig(**{name: 0})
    # no steps: the initialisation, with no selection to run
    untrained = F.learn_factored(robot_grid(2), SELECT, steps=0, trials=2)
    assert untrained.selection is None


def test_cli_factored_difference_and_selection(capsys):
    import json

    from decpomdp.cli import main

    argv = ["learn", "robot-grid:agents=3", "--learner", "factored", "--steps", str(BUDGET),
            "--trials", "2", "--seed", "4", "--reward-signal", "difference", "--candidates", "3",
            "--selection-runs", "4", "--selection-steps", "10", "--json", "--quiet"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    direct = F.learn_factored(robot_grid(3), SELECT.replace(reward_signal="difference"),
                              steps=BUDGET, trials=2, seed=4)
    assert out["returns"] == direct.scores.tolist()
    assert out["config"]["reward_signal"] == "difference"
    assert out["selection"]["chosen"] == direct.selection["chosen"]
