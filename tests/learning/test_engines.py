"""The compiled engine equals the reference engine; determinism across threads and batches."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.learning import LearnerConfig, NonFiniteError, learn

from .conftest import random_ti

CONFIGS = {
    "default": LearnerConfig(),
    "uniform+reward": LearnerConfig(action_estimate="uniform", reward_beliefs=True),
    "literal+vanilla+decay+const": LearnerConfig(
        action_estimate="paper-literal", actor="vanilla", schedule="decaying",
        value_features="belief+const", alpha_win=0.01, alpha_lose=0.05,
    ),
    "joint+zero+lose": LearnerConfig(tracking="joint", init="zero", step_rule="lose", tau=2.0),
    # the critic features of issue 10 (value_features = quadratic / hat)
    "quadratic+decay": LearnerConfig(value_features="quadratic", schedule="decaying",
                                     alpha_win=0.01, alpha_lose=0.04),
    "hat+uniform+reward": LearnerConfig(value_features="hat", hat_knots=4,
                                        action_estimate="uniform", reward_beliefs=True),
    "joint+quadratic+vanilla": LearnerConfig(tracking="joint", value_features="quadratic",
                                             actor="vanilla"),
    "entropy+hat": LearnerConfig(entropy_bonus=1.0, tau=10.0, value_features="hat"),
}


def _models(grid, tiger):
    return {"paper-grid": grid, "dectiger": tiger, "random-ti": random_ti(1)}


def _assert_same(r, c, tol=1e-9):
    for name in ("theta", "theta_bar", "v", "w"):
        np.testing.assert_allclose(getattr(c, name), getattr(r, name), atol=tol, rtol=0,
                                   err_msg=name)
    for name in ("wins", "losses", "impossible"):
        np.testing.assert_array_equal(getattr(c, name), getattr(r, name), err_msg=name)


@pytest.mark.parametrize("problem", ["paper-grid", "dectiger", "random-ti"])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_compiled_equals_reference(grid, tiger, problem, name):
    model = _models(grid, tiger)[problem]
    cfg = CONFIGS[name]
    if name.startswith("joint") and problem == "dectiger":
        cfg = cfg.replace(tracking="auto")
    kw = dict(steps=150, trials=2, seed=7, first_trial=3, record_rewards=True)
    ref = learn(model, cfg, engine="reference", **kw)
    comp = learn(model, cfg, engine="compiled", **kw)
    _assert_same(ref, comp)
    np.testing.assert_array_equal(comp.rewards, ref.rewards)  # the same actions and outcomes
    for greedy in (False, True):
        a = evaluate(model, ref, engine="reference", test_steps=20, episodes=2, greedy=greedy)
        b = evaluate(model, comp, engine="compiled", test_steps=20, episodes=2, greedy=greedy)
        np.testing.assert_allclose(b, a, atol=1e-9, rtol=0)


def test_the_grid_learns_something(grid):
    # guards against an engine that agrees with the other because neither moves
    r = learn(grid, steps=300, trials=2)
    assert np.abs(r.theta - r.theta_bar).max() > 1e-6
    assert (r.wins > 0).all() and (r.losses > 0).all()
    assert r.impossible.sum() > 0  # the optimistic estimate is sometimes wrong on the grid


def test_thread_count_and_batching_do_not_change_a_trial(grid):
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = learn(grid, steps=400, trials=4, seed=11)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = learn(grid, steps=400, trials=4, seed=11)
    finally:
        numba.set_num_threads(before)
    for name in ("theta", "theta_bar", "v", "w", "wins", "losses", "impossible"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name))
    alone = learn(grid, steps=400, trials=1, seed=11, first_trial=2)
    np.testing.assert_array_equal(alone.theta[0], two.theta[2])
    np.testing.assert_array_equal(alone.theta_bar[0], two.theta_bar[2])
    np.testing.assert_array_equal(evaluate(grid, alone)[0], evaluate(grid, two)[2])
    ref = learn(grid, steps=400, trials=1, seed=11, first_trial=2, engine="reference")
    _assert_same(ref, alone)


def test_steps_zero_gives_the_initialisation(grid):
    from decpomdp.planning import solve_mmdp

    Q = solve_mmdp(grid, discount=0.95).Q
    r = learn(grid, LearnerConfig(tau=2.0), steps=0, trials=2)
    np.testing.assert_array_equal(r.theta, np.broadcast_to(Q / 2.0, r.theta.shape))
    np.testing.assert_array_equal(r.theta_bar, r.theta)
    assert not r.v.any() and not r.w.any() and r.wins.sum() == 0
    zero = learn(grid, LearnerConfig(init="zero"), steps=0, trials=1)
    assert not zero.theta.any()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the overflow being tested
def test_non_finite_parameters_stop_the_run(tiger):
    cfg = LearnerConfig(beta=1e150, alpha_win=1e200, alpha_lose=1e300)
    errors = {}
    for engine in ("reference", "compiled"):
        with pytest.raises(NonFiniteError) as info:
            learn(tiger, cfg, steps=200, trials=3, seed=1, first_trial=5, engine=engine)
        errors[engine] = info.value
        message = str(info.value)
        assert "trial" in message and "step" in message and "non-finite" in message
        assert info.value.trial in (5, 6, 7)
    ref, comp = errors["reference"], errors["compiled"]
    assert (ref.trial, ref.step, ref.agent, ref.quantity) == (
        comp.trial, comp.step, comp.agent, comp.quantity)


def test_record_rewards_shape_and_default(tiger):
    r = learn(tiger, steps=50, trials=3)
    assert r.rewards is None
    r = learn(tiger, steps=50, trials=3, record_rewards=True)
    assert r.rewards.shape == (3, 50) and r.rewards.dtype == np.float32
    assert set(np.unique(r.rewards)) <= {-2.0, -101.0, 9.0, -100.0, 20.0, -50.0, -1.0}


def test_evaluate_refuses_another_model(grid, tiger):
    r = learn(tiger, steps=10)
    with pytest.raises(ConfigError, match="learned on"):
        evaluate(grid, r)


def test_a_nearly_impossible_observation_does_not_overflow(grid):
    # trial 1223 of seed 0 meets an observation whose likelihood sum is subnormal at
    # step 3078; normalising by multiplying with 1 / sum overflowed there once
    for engine in ("compiled", "reference"):
        r = learn(grid, LearnerConfig(beta=0.05, alpha_win=0.001, alpha_lose=0.002),
                  steps=3100, trials=1, first_trial=1223, engine=engine)
        assert np.isfinite(r.v).all()
