"""``LearnerConfig(init="pomdp")``: theta0 fitted to the centralized POMDP's look-ahead."""

from __future__ import annotations

import numpy as np
import pytest

from decpomdp.errors import ConfigError
from decpomdp.learning import FactoredConfig, LearnerConfig, learn
from decpomdp.learning import init_pomdp as ip
from decpomdp.learning.arrays import prepare
from decpomdp.planning.relaxations.mmdp import solve_mmdp
from decpomdp.planning.relaxations.pomdp import pomdp_bound

from .conftest import random_ti


@pytest.fixture(scope="module")
def tiger_bound(tiger):
    """The bound that ``pomdp_theta`` runs on Dec-Tiger at 0.95, with its fit horizon."""
    H = ip.fit_horizon(0.95)
    bound = pomdp_bound(tiger.flatten(), H, discount=0.95, work_limit=ip.WORK_LIMIT,
                        seed=ip.BOUND_SEED)
    return bound, H


def _look_ahead(flat, bound, steps, gamma, b, a):
    """``b . R[a] + gamma sum_z P(z | b, a) V(b^{a,z})``, one observation at a time."""
    q = float(b @ flat.R[a])
    predicted = b @ flat.T[a]
    for z in range(flat.n_joint_observations):
        joint = predicted * flat.O[a, :, z]
        p = joint.sum()
        if p > 0:
            # the lower bound at b^{a,z}
            q += gamma * p * bound.extra.bounds_at(joint / p, steps)[0]
    return q


def test_fit_horizon():
    assert ip.fit_horizon(0.0) == 1
    H = ip.fit_horizon(0.95)
    assert 0.95**H <= ip.FIT_TOLERANCE < 0.95 ** (H - 1)
    assert ip.fit_horizon(0.999) == ip.MAX_FIT_HORIZON


def test_targets_match_a_plain_look_ahead(tiger, tiger_bound):
    bound, H = tiger_bound
    flat = tiger.flatten()
    beliefs = np.array([[0.5, 0.5], [0.7, 0.3], [0.85, 0.15], [0.03, 0.97], [1.0, 0.0]])
    got = ip.pomdp_targets(flat, bound.extra.lower_alpha(H - 1), 0.95, beliefs)
    want = np.array([[_look_ahead(flat, bound, H - 1, 0.95, b, a)
                      for a in range(flat.n_joint_actions)] for b in beliefs])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    # at b(tiger-left) = 0.7 the team listens again, where the MMDP's Q* opens a door
    assert got[1].argmax() == 0 != (beliefs[1] @ solve_mmdp(tiger, discount=0.95).Q).argmax()


def test_lower_alpha_is_a_checked_copy(tiger_bound):
    bound, H = tiger_bound
    alpha = bound.extra.lower_alpha(H)
    assert alpha.shape[1] == 2 and np.isclose(np.max(alpha @ np.array([0.5, 0.5])), bound.value)
    np.testing.assert_array_equal(bound.extra.lower_alpha(0), np.zeros((1, 2)))
    alpha[:] = 0.0
    assert np.isclose(np.max(bound.extra.lower_alpha(H) @ np.array([0.5, 0.5])), bound.value)
    with pytest.raises(ConfigError, match="steps"):
        bound.extra.lower_alpha(H + 1)


def test_the_fit_is_exact_where_q_is_linear():
    model = random_ti(2)  # gamma = 0: Q(b, a) = b . R[a]
    flat = model.flatten()
    np.testing.assert_allclose(ip.pomdp_theta(model, 0.0), flat.R.T, rtol=0, atol=1e-9)
    beliefs = ip.fit_beliefs(flat, walks=3, steps=7)
    assert beliefs.shape == (flat.n_states + 1 + 21, flat.n_states)
    np.testing.assert_allclose(beliefs.sum(axis=1), 1.0, atol=1e-12)
    theta = np.random.default_rng(0).normal(size=(flat.n_states, flat.n_joint_actions))
    np.testing.assert_allclose(ip.fit_theta(beliefs, beliefs @ theta), theta, atol=1e-9)


def test_the_fit_is_deterministic(tiger, monkeypatch):
    monkeypatch.setattr(ip, "_FITS", {})
    first = ip.pomdp_theta(tiger, 0.95)
    monkeypatch.setattr(ip, "_FITS", {})  # computed again, not remembered
    second = ip.pomdp_theta(tiger, 0.95)
    assert first is not second
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(ip.fit_beliefs(tiger.flatten()), ip.fit_beliefs(tiger.flatten()))


def test_prepare_takes_the_fit_over_tau(tiger):
    cfg = LearnerConfig(init="pomdp", tau=2.0)
    arr = prepare(tiger, cfg)
    np.testing.assert_array_equal(arr.theta0, ip.pomdp_theta(tiger, 0.95) / 2.0)
    np.testing.assert_array_equal(arr.Q, solve_mmdp(tiger, discount=0.95).Q)  # Q stays Q*
    start = learn(tiger, cfg, steps=0, trials=2, seed=1)
    np.testing.assert_array_equal(start.theta[1, 0], arr.theta0)


@pytest.mark.parametrize("cfg", [LearnerConfig(), LearnerConfig.preset("paper"),
                                 LearnerConfig(tau=3.0)], ids=["default", "paper", "tau3"])
def test_the_optimistic_theta0_is_unchanged(tiger, cfg):
    Q = solve_mmdp(tiger, discount=0.95).Q
    np.testing.assert_array_equal(prepare(tiger, cfg).theta0, Q / cfg.tau)


@pytest.mark.parametrize("problem", ["dectiger", "random-ti"])
def test_the_engines_agree(tiger, problem):
    model = tiger if problem == "dectiger" else random_ti(1)
    cfg = LearnerConfig(init="pomdp", tau=3.0)
    kw = dict(steps=200, trials=2, seed=5, record_rewards=True)
    ref = learn(model, cfg, engine="reference", **kw)
    comp = learn(model, cfg, engine="compiled", **kw)
    for name in ("theta", "theta_bar", "v", "w"):
        np.testing.assert_allclose(getattr(comp, name), getattr(ref, name), atol=1e-9, rtol=0,
                                   err_msg=name)
    np.testing.assert_array_equal(comp.rewards, ref.rewards)
    assert np.abs(comp.theta - prepare(model, cfg).theta0).max() > 1e-6  # it learned


def test_clear_errors(tiger):
    with pytest.raises(ConfigError, match="pomdp"):
        LearnerConfig(init="bogus")  # the message lists the choices, pomdp among them
    with pytest.raises(ConfigError, match="init"):
        FactoredConfig(init="pomdp")  # not an option of the factored learner
    with pytest.raises(ConfigError, match="DecPOMDP"):
        ip.pomdp_theta("dectiger", 0.95)
    with pytest.raises(ConfigError, match="discount"):
        ip.pomdp_theta(tiger, 1.0)
    with pytest.raises(ConfigError, match="memory budget"):
        ip.pomdp_theta(tiger, 0.95, memory_limit="1K")
    with pytest.raises(ConfigError, match="beliefs"):
        ip.pomdp_targets(tiger.flatten(), np.zeros((1, 2)), 0.95, np.ones((3, 5)))
    with pytest.raises(ConfigError, match="walks"):
        ip.fit_beliefs(tiger.flatten(), walks=-1)
