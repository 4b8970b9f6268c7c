"""The factored learner's compiled kernels against their NumPy reference twins (1e-9)."""

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp._kernels import factored as K
from decpomdp.learning import factored as F
from decpomdp.problems import robot_grid

FIELDS = ("theta_loc", "theta_pair", "theta_bar_loc", "theta_bar_pair", "w_loc", "w_pair",
          "v_loc", "v_pair", "scores")


@pytest.mark.parametrize(
    "n, config",
    [
        (3, F.FactoredConfig()),
        (6, F.FactoredConfig(action_estimate="uniform", alpha_win=0.01, alpha_lose=0.04)),
        (4, F.FactoredConfig(interactions=False)),
        (5, F.FactoredConfig(step_rule="lose", pair_init="zero", tau=3.0)),
        (4, F.FactoredConfig(reward_signal="own", step_rule="win")),
    ],
)
def test_engines_agree(n, config):
    model = robot_grid(n)
    kw = dict(steps=250, trials=2, seed=11, record_rewards=True)
    ref = F.learn_factored(model, config, engine="reference", **kw)
    com = F.learn_factored(model, config, engine="compiled", **kw)
    np.testing.assert_array_equal(ref.rewards, com.rewards)  # same actions, same moves
    for name in FIELDS:
        np.testing.assert_allclose(getattr(com, name), getattr(ref, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    for name in ("wins", "losses", "impossible"):
        np.testing.assert_array_equal(getattr(com, name), getattr(ref, name))
    assert ref.wins.sum() > 0 and ref.losses.sum() > 0


def test_kernels_read_typed_records_with_the_joint_learners_codes():
    import importlib

    from decpomdp._kernels.inputs import Estimate, RobotObservation, StepRule
    from decpomdp.learning import arrays

    config = F.FactoredConfig(action_estimate="uniform", step_rule="lose", reward_signal="own")
    fa = F.prepare_factored(robot_grid(4), config)
    params = fa.params()
    assert params.estimate is Estimate.UNIFORM and params.step_rule is StepRule.LOSE
    assert params.own_reward is True and params.interactions is True
    assert params.gamma == fa.gamma and params.alpha_lose == config.alpha_lose
    model = fa.model_arrays()
    assert model.reach_bits is fa.reach_bits and model.n_cells == fa.n_cells
    # the option names mean what they mean to the joint learner, with the same codes
    for name in ("optimistic", "uniform"):
        got = F.prepare_factored(robot_grid(4), F.FactoredConfig(action_estimate=name))
        assert got.params().estimate is arrays.ESTIMATES[name]
    for name in ("wolf", "win", "lose"):
        got = F.prepare_factored(robot_grid(4), F.FactoredConfig(step_rule=name))
        assert got.params().step_rule is arrays.RULES[name]
    # the kernels' observation codes are the model's
    grid = importlib.import_module("decpomdp.problems.robot_grid")
    assert (RobotObservation.NULL, RobotObservation.GOAL, RobotObservation.CRASH) == (
        grid._NULL, grid._GOAL, grid._CRASH)


def test_a_trial_alone_equals_it_in_a_batch():
    model = robot_grid(4)
    batch = F.learn_factored(model, steps=300, trials=3, seed=5)
    alone = F.learn_factored(model, steps=300, trials=1, seed=5, first_trial=2)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(alone, name)[0], getattr(batch, name)[2])


@functools.lru_cache(maxsize=1)
def arrays():
    return F.prepare_factored(robot_grid(6), F.FactoredConfig())


def marginals(seed, slots):
    rng = np.random.default_rng(seed)
    out = np.zeros((slots + 1, 9))
    for s in range(slots + 1):
        support = rng.choice(9, size=rng.integers(1, 10), replace=False)
        out[s, support] = rng.random(len(support)) + 0.01
        out[s] /= out[s].sum()
    return out


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(0, 5), z=st.integers(0, 2),
       own=st.integers(0, 3))
def test_belief_kernels_equal_reference(seed, k, z, own):
    fa = arrays()
    marg = marginals(seed, fa.slots)
    marg[1 + fa.n_cand[k]:] = 0.0
    pred = F.predict(fa, k, marg, own)
    pred_c = np.zeros_like(marg)
    K._predict(k, marg, own, fa.P, fa.P_mix, fa.Q, fa.cand, fa.n_cand, fa.estimate, pred_c,
               np.zeros(4))
    np.testing.assert_allclose(pred_c, pred, rtol=0, atol=1e-15)
    new, impossible = F.observe(fa, k, pred, z)
    out = np.zeros_like(marg)
    X = 9
    got = K._observe(k, pred, z, fa.goals, fa.n_cand, fa.match, fa.inv, out,
                     np.zeros((fa.slots, X)), np.zeros(X), np.zeros(X), np.zeros(X))
    assert got == impossible
    np.testing.assert_allclose(out, new, rtol=0, atol=1e-14)
    mask = np.zeros(fa.slots, dtype=np.bool_)
    K._mask(k, marg, fa.cand, fa.n_cand, fa.match, fa.reach_bits, True, mask)
    np.testing.assert_array_equal(mask, F.neighbour_mask(fa, k, marg))


def test_lazy_actor_sync_equals_eager_steps():
    rng = np.random.default_rng(0)
    theta, w = rng.normal(size=(9, 9, 4)), rng.normal(size=(9, 9, 4))
    bar = rng.normal(size=(9, 9, 4))
    L, t = 7, 19
    alphas = rng.random(t) * 0.01
    C = np.concatenate([[0.0], np.cumsum(alphas)])  # C_s = Σ_{r<s} alpha_r
    D = np.cumsum(C)  # D_s = Σ_{r<=s} C_r
    eager_theta, eager_bar = theta.copy(), bar.copy()
    for s in range(L, t):
        eager_theta = eager_theta + alphas[s] * w
        eager_bar = eager_bar + (eager_theta - eager_bar) / (s + 1)
    last, cl, dl = np.array([L]), np.array([C[L]]), np.array([D[L]])
    K._sync(t, theta, bar, w, last, cl, dl, C[t], D[t])
    np.testing.assert_allclose(theta, eager_theta, atol=1e-12)
    np.testing.assert_allclose(bar, eager_bar, atol=1e-12)
    assert last[0] == t
