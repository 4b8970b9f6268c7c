"""Belief tracking (SPEC 5) against brute-force Bayes, and its invariants."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp.beliefs import (
    estimate_actions,
    marginals_of,
    product_belief,
    update_independent,
    update_joint,
)
from decpomdp.learning import LearnerConfig
from decpomdp.learning.arrays import prepare
from decpomdp.models import DecPOMDP, TIDecPOMDP


def _rows(rng, *shape):
    x = rng.random(shape) + 0.05
    return x / x.sum(axis=-1, keepdims=True)


def tiny_flat(seed=0, n_actions=(2, 3), n_obs=(2, 2), S=3, reward_levels=None):
    rng = np.random.default_rng(seed)
    A, Z = int(np.prod(n_actions)), int(np.prod(n_obs))
    R_next = None
    if reward_levels is not None:  # rewards by end state, from a few levels
        R_next = rng.choice(reward_levels, size=(A, S, S)).astype(float)
    T = _rows(rng, A, S, S)
    R = rng.normal(size=(A, S)) if R_next is None else np.einsum("asy,asy->as", T, R_next)
    return DecPOMDP(n_actions=n_actions, n_observations=n_obs, T=T, O=_rows(rng, A, S, Z), R=R,
                    b0=_rows(rng, S), discount=0.9, R_next=R_next, name=f"tiny-{seed}")


def brute_force_estimate(arr, agent, own, b, mode):
    """The SPEC 5 formulas, by enumerating joint actions."""
    n = arr.n_agents
    bQ = {a: float(sum(b[s] * arr.Q[s, a] for s in range(arr.n_states)))
          for a in range(arr.n_joint_actions)}
    comps = {a: tuple(arr.act_table[a]) for a in bQ}
    mine = [a for a in bQ if comps[a][agent] == own]
    if mode == "uniform":
        return {a: 1.0 / len(mine) for a in mine}
    if mode == "optimistic":
        return {max(mine, key=lambda a: (bQ[a], -a)): 1.0}
    chosen = []
    for j in range(n):
        if j == agent:
            chosen.append(own)
            continue
        score = {c: sum(bQ[a] for a in bQ if comps[a][j] == c) for c in range(arr.n_actions[j])}
        chosen.append(max(score, key=lambda c: (score[c], -c)))
    return {next(a for a in bQ if comps[a] == tuple(chosen)): 1.0}


def brute_force_update(model, arr, agent, b, weights, z_k, r, reward_beliefs):
    flat = model.flatten()
    S = flat.n_states
    post = np.zeros(S)
    prior = np.zeros(S)
    realized = flat.realized_reward()
    for a, wa in weights.items():
        for s, y in itertools.product(range(S), range(S)):
            lik = sum(flat.O[a, y, z] for z in range(flat.n_joint_observations)
                      if arr.obs_table[z, agent] == z_k)
            if reward_beliefs and abs(realized[a, s, y] - r) > 1e-9:
                lik = 0.0
            post[y] += wa * b[s] * flat.T[a, s, y] * lik
            prior[y] += wa * b[s] * flat.T[a, s, y]
    if post.sum() == 0:
        return prior / prior.sum(), True
    return post / post.sum(), False


@pytest.mark.parametrize("mode", ["optimistic", "paper-literal", "uniform"])
@pytest.mark.parametrize("reward_beliefs", [False, True])
def test_joint_update_equals_brute_force_bayes(mode, reward_beliefs):
    model = tiny_flat(seed=3, reward_levels=(-1.0, 0.0, 2.0))
    arr = prepare(model, LearnerConfig(action_estimate=mode, reward_beliefs=reward_beliefs))
    rng = np.random.default_rng(1)
    for trial in range(30):
        b = rng.dirichlet(np.ones(arr.n_states))
        agent = trial % 2
        own = int(rng.integers(arr.n_actions[agent]))
        z_k = int(rng.integers(arr.n_observations[agent]))
        r = float(rng.choice([-1.0, 0.0, 2.0]))
        actions, w = estimate_actions(arr, agent, own, b)
        expected = brute_force_estimate(arr, agent, own, b, mode)
        assert dict(zip(actions.tolist(), w.tolist())) == pytest.approx(expected)
        got, impossible = update_joint(arr, agent, b, actions, w, z_k, r)
        want, want_impossible = brute_force_update(model, arr, agent, b, expected, z_k, r,
                                                   reward_beliefs)
        assert impossible == want_impossible
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_impossible_observation_keeps_the_prediction(tiger):
    arr = prepare(tiger, LearnerConfig(reward_beliefs=True))
    b = np.array([0.5, 0.5])
    listen = int(np.flatnonzero((arr.act_table == 0).all(axis=1))[0])
    # a reward of +20 never follows (listen, listen): impossible under the estimate
    got, impossible = update_joint(arr, 0, b, np.array([listen]), np.ones(1), 0, 20.0)
    assert impossible
    np.testing.assert_allclose(got, b @ arr.env_T[listen])


def local_ti(seed):
    """Two agents, local observations, no exceptions, product start: beliefs stay products."""
    rng = np.random.default_rng(seed)
    sizes, acts, obs = (3, 2), (2, 3), (2, 3)
    b0 = np.kron(_rows(rng, 3), _rows(rng, 2))
    return TIDecPOMDP(
        local_T=tuple(_rows(rng, a, x, x) for a, x in zip(acts, sizes)),
        local_O=tuple(_rows(rng, a, x, z) for a, x, z in zip(acts, sizes, obs)),
        n_observations=obs, R=rng.normal(size=(6, 6)), b0=b0, discount=0.9, name="local",
    )


@pytest.mark.parametrize("mode", ["optimistic", "paper-literal", "uniform"])
def test_independent_equals_joint_where_beliefs_stay_products(mode):
    model = local_ti(5)
    cfg = LearnerConfig(action_estimate=mode)
    ind = prepare(model, cfg.replace(tracking="independent"))
    joint = prepare(model, cfg.replace(tracking="joint"))
    rng = np.random.default_rng(2)
    marg = ind.b0_marginals.copy()
    b = product_belief(ind, marg)
    for _ in range(40):
        agent = int(rng.integers(2))
        own = int(rng.integers(ind.n_actions[agent]))
        z_k = int(rng.integers(ind.n_observations[agent]))
        actions, w = estimate_actions(ind, agent, own, b)
        new_marg, new_b, imp = update_independent(ind, agent, marg, actions, w, z_k, 0.0)
        want, imp_j = update_joint(joint, agent, b, actions, w, z_k, 0.0)
        np.testing.assert_allclose(new_b, want, atol=1e-12)
        np.testing.assert_allclose(marginals_of(ind, want), new_marg, atol=1e-12)
        assert imp == imp_j
        marg, b = new_marg, new_b


def test_independent_applies_exceptions(grid):
    # from the both-on-goal state every joint action resets to the start state
    arr = prepare(grid, LearnerConfig())
    goal = int(grid.exception_states[0])
    b = np.eye(arr.n_states)[goal]
    marg = marginals_of(arr, b)
    actions, w = estimate_actions(arr, 0, 0, b)
    new_marg, new_b, imp = update_independent(arr, 0, marg, actions, w, 0, 0.0)
    start = int(np.argmax(grid.b0))
    assert not imp and new_b[start] == pytest.approx(1.0)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 5000), mode=st.sampled_from(["optimistic", "paper-literal", "uniform"]),
       independent=st.booleans(), reward_beliefs=st.booleans())
def test_beliefs_stay_distributions(seed, mode, independent, reward_beliefs):
    model = local_ti(seed % 7)
    cfg = LearnerConfig(action_estimate=mode, reward_beliefs=reward_beliefs,
                        tracking="independent" if independent else "joint")
    arr = prepare(model, cfg)
    rng = np.random.default_rng(seed)
    marg = arr.b0_marginals.copy()
    b = product_belief(arr, marg)
    for _ in range(5):
        agent = int(rng.integers(2))
        own = int(rng.integers(arr.n_actions[agent]))
        z_k = int(rng.integers(arr.n_observations[agent]))
        r = float(model.R[own, 0])
        actions, w = estimate_actions(arr, agent, own, b)
        if independent:
            marg, b, _ = update_independent(arr, agent, marg, actions, w, z_k, r)
            np.testing.assert_allclose(marg.sum(axis=1), 1.0, atol=1e-12)
        else:
            b, _ = update_joint(arr, agent, b, actions, w, z_k, r)
        assert np.all(b >= 0.0) and b.sum() == pytest.approx(1.0, abs=1e-12)
