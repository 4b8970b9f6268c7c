"""The entropy bonus (beyond the paper, off by default): the TD error sees r + eta H(pi_k)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from decpomdp.errors import ConfigError
from decpomdp.learning import LearnerConfig, learn
from decpomdp.learning import reference as R
from decpomdp.learning.arrays import prepare
from decpomdp.learning.learner import _learn_prepared


def test_entropy_bonus_is_off_by_default_and_validated():
    assert LearnerConfig().entropy_bonus == 0.0 == LearnerConfig.preset("paper").entropy_bonus
    for bad in (-0.1, float("nan"), float("inf"), True, "1"):
        with pytest.raises(ConfigError, match="entropy_bonus"):
            LearnerConfig(entropy_bonus=bad)


def test_policy_entropy():
    assert R.policy_entropy(np.array([1.0, 0.0, 0.0])) == 0.0
    assert R.policy_entropy(np.full(3, 1 / 3)) == pytest.approx(np.log(3), rel=1e-15)


@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_a_uniform_fixed_policy_adds_eta_log3_over_1_minus_gamma_to_the_value(engine):
    """Same seed, same (fixed, uniform) policy, same beliefs: the critics differ by the value
    of the constant bonus eta log 3 per step, eta log 3 / (1 - gamma) at every belief."""
    import decpomdp

    tiger = decpomdp.load("dectiger", discount=0.9)
    eta = 0.5
    fits = {}
    steps = 20_000 if engine == "compiled" else 3_000
    for bonus in (0.0, eta):
        cfg = LearnerConfig(entropy_bonus=bonus, beta=0.05 if engine == "compiled" else 0.2)
        arr = dataclasses.replace(prepare(tiger, cfg), alpha_win=0.0, alpha_lose=0.0,
                                  theta0=np.zeros((2, 9)))
        res = _learn_prepared(tiger, cfg, arr, steps=steps, trials=2, seed=5, first_trial=0,
                              engine=engine, record_rewards=True, progress=False)
        beliefs = np.array([[p, 1 - p] for p in (0.03, 0.15, 0.5, 0.85, 0.97)])
        fits[bonus] = (beliefs @ res.v[:, 0].T, res.rewards)
    np.testing.assert_array_equal(fits[0.0][1], fits[eta][1])  # the same trajectories
    shift = fits[eta][0] - fits[0.0][0]
    np.testing.assert_allclose(shift, eta * np.log(3) / (1 - 0.9), rtol=0.02)


def test_the_bonus_changes_learning_and_the_engines_agree(tiger):
    kw = dict(steps=200, trials=2, seed=3, record_rewards=True)
    # a soft initial policy (tau = 30), whose entropy is far from 0
    cfg = LearnerConfig(entropy_bonus=2.0, alpha_win=0.01, alpha_lose=0.04, tau=30.0)
    ref = learn(tiger, cfg, engine="reference", **kw)
    comp = learn(tiger, cfg, engine="compiled", **kw)
    for name in ("theta", "theta_bar", "v", "w"):
        np.testing.assert_allclose(getattr(comp, name), getattr(ref, name), atol=1e-9, rtol=0)
    np.testing.assert_array_equal(comp.rewards, ref.rewards)
    plain = learn(tiger, cfg.replace(entropy_bonus=0.0), engine="compiled", **kw)
    assert np.abs(plain.v - comp.v).max() > 1.0 and np.abs(plain.w - comp.w).max() > 1e-3
