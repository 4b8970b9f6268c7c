"""One reference step at a time: WoLF branches and step sizes, the actor, the critic."""

from __future__ import annotations

import numpy as np
import pytest

from decpomdp.learning import LearnerConfig, learn
from decpomdp.learning import reference as R
from decpomdp.learning.arrays import prepare

from .conftest import observable_chain


def _run(model, cfg, steps, seed=0):
    arr = prepare(model, cfg)
    rng = np.random.default_rng(seed)
    trial = R.new_trial(arr, rng.random())
    for _ in range(steps):
        before = [(a.theta.copy(), a.theta_bar.copy()) for a in trial.agents]
        t = trial.t
        info = R.learning_step(arr, trial, rng.random(arr.draws_per_step))
        yield arr, trial, info, before, t


@pytest.mark.parametrize("rule", ["wolf", "win", "lose"])
def test_wolf_branches_and_step_sizes(grid, rule):
    cfg = LearnerConfig(step_rule=rule, alpha_win=0.002, alpha_lose=0.01)
    seen = set()
    for _arr, trial, info, before, t in _run(grid, cfg, 300):
        for k, agent in enumerate(trial.agents):
            won = bool(info.winning[k])
            seen.add(won)
            expected = {"wolf": 0.002 if won else 0.01, "win": 0.002, "lose": 0.01}[rule]
            assert info.alphas[k] == expected
            # the natural actor: theta_{t+1} = theta_t + alpha w_{t+1}
            np.testing.assert_allclose(agent.theta - before[k][0], expected * agent.w, atol=1e-12)
            # theta_bar is the running mean: theta_bar += (theta - theta_bar) / (t + 1)
            np.testing.assert_allclose(
                agent.theta_bar, before[k][1] + (agent.theta - before[k][1]) / (t + 1), atol=1e-12
            )
    assert seen == {True, False}  # both branches taken


def test_wolf_comparison_recomputed_as_printed(grid):
    """Σ_c pi A_hat > Σ_c pi_bar A_hat, recomputed from the pre-step state."""
    arr = prepare(grid, LearnerConfig())
    rng = np.random.default_rng(5)
    trial = R.new_trial(arr, rng.random())
    agreed = 0
    for _ in range(200):
        U = rng.random(arr.draws_per_step)
        snap = [(a.b.copy(), a.theta.copy(), a.theta_bar.copy()) for a in trial.agents]
        info = R.learning_step(arr, trial, U)
        for k, agent in enumerate(trial.agents):
            b, theta, theta_bar = snap[k]
            pol, bar = R.policy(arr, k, b, theta), R.policy(arr, k, b, theta_bar)
            A_hat = np.array([np.sum(R.features(b, pol, c) * agent.w) for c in range(4)])
            lhs, rhs = pol.pi @ A_hat, bar.pi @ A_hat
            if abs(lhs - rhs) > 1e-12:  # away from rounding, the printed test decides
                assert info.winning[k] == (lhs > rhs)
                agreed += 1
    assert agreed > 50


def test_critic_converges_to_true_values_under_a_fixed_policy():
    model = observable_chain(seed=2, S=3)
    gamma = model.discount
    V = np.linalg.solve(np.eye(3) - gamma * model.T[0], model.R[0])
    cfg = LearnerConfig(beta=0.05, schedule="decaying", schedule_scale=2000.0,
                        schedule_power=0.7)
    r = learn(model, cfg, steps=60_000, trials=8, seed=1)
    assert not r.w.any()  # one action: phi = 0, the policy is fixed
    v = r.v[:, 0, :].mean(axis=0)  # tabular features: the belief is the observed state
    np.testing.assert_allclose(v, V, rtol=0.03, atol=0.03)
    # and it really moved from v = 0
    assert np.abs(V).max() > 0.5
