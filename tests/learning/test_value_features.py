"""The critic's features xi(b) beyond SPEC's b (issue 10): quadratic and hat features.

Checked against independent constructions (explicit loops), by properties of the hat
basis, and by what the critic learns: under a fixed policy on Dec-Tiger, whose value is
symmetric and convex in b(tiger-left), the quadratic and hat critics fit the policy's
exact value (from the enumerated Markov chain of state and both beliefs) better than any
linear critic can.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp.learning import LearnerConfig, learn
from decpomdp.learning import reference as R
from decpomdp.learning.arrays import n_extra_features, prepare
from decpomdp.learning.learner import _learn_prepared

from .conftest import random_ti


def _quadratic_by_loops(b, marg, n_local, independent):
    """xi(b) for "quadratic", written out with loops from docs/learner.md's definition."""
    out = list(b)
    parts = [marg[j, : n_local[j]] for j in range(len(n_local))] if independent else [b]
    for x in parts:
        for i in range(len(x)):
            for j in range(i, len(x)):
                out.append(x[i] * x[j])
    if independent and len(parts) >= 3:
        for j, m in itertools.combinations(range(len(parts)), 2):
            for x1 in range(len(parts[j])):
                for x2 in range(len(parts[m])):
                    out.append(parts[j][x1] * parts[m][x2])
    return np.array(out)


def _hat(y, G):
    return [max(0.0, 1.0 - (G - 1) * abs(y - g / (G - 1))) for g in range(G)]


def _hat_by_loops(b, marg, n_local, independent, G):
    out = list(b)
    parts = [marg[j, : n_local[j]] for j in range(len(n_local))] if independent else [b]
    for x in parts:
        for y in x:
            out.extend(_hat(y, G))
    return np.array(out)


def _belief(arr, rng):
    if arr.independent:
        marg = np.zeros_like(arr.b0_marginals)
        for j in range(arr.n_agents):
            marg[j, : arr.n_local[j]] = rng.dirichlet(np.ones(arr.n_local[j]) * 0.4)
        return R.product_belief(arr, marg), marg
    b = rng.dirichlet(np.ones(arr.n_states) * 0.4)
    return b, None


@pytest.mark.parametrize("kind", ["quadratic", "hat"])
@pytest.mark.parametrize("case", ["grid", "grid-joint", "tiger", "ti3"])
def test_features_equal_an_independent_construction(grid, tiger, kind, case):
    model = {"grid": grid, "grid-joint": grid, "tiger": tiger, "ti3": random_ti(2)}[case]
    cfg = LearnerConfig(value_features=kind, hat_knots=4 if case == "ti3" else 5,
                        tracking="joint" if case == "grid-joint" else "auto")
    arr = prepare(model, cfg)
    rng = np.random.default_rng(3)
    for _ in range(5):
        b, marg = _belief(arr, rng)
        xi = R.value_features(arr, b, marg)
        n_local = tuple(int(x) for x in arr.n_local)
        if kind == "quadratic":
            want = _quadratic_by_loops(b, marg, n_local, arr.independent)
        else:
            want = _hat_by_loops(b, marg, n_local, arr.independent, cfg.hat_knots)
        np.testing.assert_allclose(xi, want, rtol=0, atol=1e-15)
        assert len(xi) == arr.n_features


def test_feature_counts_of_the_papers_problems(grid, tiger):
    # documented in docs/learner.md: the sizes a reader can check by hand
    sizes = {(m.name, kind): prepare(m, LearnerConfig(value_features=kind)).n_features
             for m in (grid, tiger) for kind in ("belief", "belief+const", "quadratic", "hat")}
    S_grid = 81
    assert sizes[(grid.name, "belief")] == S_grid
    assert sizes[(grid.name, "belief+const")] == S_grid + 1
    assert sizes[(grid.name, "quadratic")] == S_grid + 2 * 45  # two robots' 9 x 9 triangles
    assert sizes[(grid.name, "hat")] == S_grid + 2 * 9 * 5
    assert sizes[(tiger.name, "quadratic")] == 2 + 3
    assert sizes[(tiger.name, "hat")] == 2 + 2 * 5
    joint = prepare(grid, LearnerConfig(value_features="quadratic", tracking="joint"))
    assert joint.n_features == S_grid + S_grid * 82 // 2
    assert n_extra_features("quadratic", 12, (2, 3, 2), 5) == (3 + 6 + 3) + (6 + 4 + 6)
    assert n_extra_features("hat", 12, (2, 3, 2), 7) == 7 * 7


@settings(max_examples=200, deadline=None)
@given(y=st.floats(0.0, 1.0), G=st.integers(2, 12))
def test_hat_basis_is_a_partition_of_unity_that_reproduces_y(y, G):
    h = R.hat_values(np.array([y]), G)[0]
    assert (h >= 0).all() and np.count_nonzero(h) <= 2
    assert abs(h.sum() - 1.0) < 1e-12
    assert abs(h @ (np.arange(G) / (G - 1)) - y) < 1e-12
    np.testing.assert_allclose(h, _hat(y, G), atol=1e-12)


def test_hat_knots_must_be_an_integer_of_at_least_two():
    from decpomdp.errors import ConfigError

    for bad in (1, 0, 2.5, True):
        with pytest.raises(ConfigError, match="hat_knots"):
            LearnerConfig(hat_knots=bad)


@pytest.mark.parametrize("kind", ["quadratic", "hat"])
def test_the_compatible_features_are_unchanged(grid, kind):
    """The actor's features stay outer(b, q - p): w moves along them, of shape (S, A)."""
    base, rich = prepare(grid, LearnerConfig()), prepare(grid, LearnerConfig(value_features=kind))
    rng = np.random.default_rng(4)
    u0 = rng.random()
    t_base, t_rich = R.new_trial(base, u0), R.new_trial(rich, u0)
    moved = 0
    for step in range(200):
        U = rng.random(base.draws_per_step)
        snap = [(a.b.copy(), a.theta.copy(), a.w.copy()) for a in t_rich.agents]
        info = R.learning_step(rich, t_rich, U)
        ref = R.learning_step(base, t_base, U)
        if step == 0:  # v = 0: the same TD error, so the same step whatever the features
            for a, c in zip(t_base.agents, t_rich.agents):
                np.testing.assert_array_equal(a.w, c.w)
                np.testing.assert_array_equal(a.theta, c.theta)
            assert ref.joint_action == info.joint_action
        for k, agent in enumerate(t_rich.agents):
            b, theta, w_old = snap[k]
            assert agent.w.shape == theta.shape == (81, 16)
            phi = R.features(b, R.policy(rich, k, b, theta), int(info.actions[k]))
            dw = agent.w - w_old
            if np.abs(phi).max() > 1e-8 and np.abs(dw).max() > 1e-12:
                coef = np.sum(dw * phi) / np.sum(phi * phi)
                np.testing.assert_allclose(dw, coef * phi, atol=1e-12 * max(1, abs(coef)))
                moved += 1
    assert moved > 100


# --- the critic under a fixed policy on Dec-Tiger ------------------------------------------

KAPPA, CUT = 1000.0, 0.93


def _threshold_theta():
    """Each agent listens until its b(tiger-left) or b(tiger-right) exceeds CUT, then opens the
    other door (scores ``KAPPA (b(other side) - CUT)``; deterministic to 1e-17)."""
    f = np.array([[0.0, -KAPPA * CUT, KAPPA * (1 - CUT)],
                  [0.0, KAPPA * (1 - CUT), -KAPPA * CUT]])
    return np.array([[f[s, c1] + f[s, c2] for c1 in range(3) for c2 in range(3)]
                     for s in range(2)])


def _fixed(model, kind):
    cfg = LearnerConfig(value_features=kind, reward_beliefs=True, beta=0.02,
                        schedule="decaying", schedule_scale=5000.0, schedule_power=0.6)
    arr = dataclasses.replace(prepare(model, cfg), alpha_win=0.0, alpha_lose=0.0,
                              theta0=_threshold_theta())
    return cfg, arr


def _exact_values(arr):
    """Agent 0's beliefs, their stationary weights and the policy's value at each.

    The chain of (state, b^1, b^2) is enumerated with the library's belief update; its
    value solves V = r + gamma P V exactly; the value at a belief of agent 0 is V averaged
    over the chain's stationary distribution given that belief.
    """
    key = lambda b: round(float(b[0]), 12)  # noqa: E731
    beliefs = {key(arr.b0): arr.b0.copy()}
    index, states, P, rbar = {}, [], {}, {}

    def add(state):
        if state not in index:
            index[state] = len(states)
            states.append(state)
        return index[state]

    start = [(add((s, key(arr.b0), key(arr.b0))), arr.b0[s]) for s in range(2)]
    i = 0
    while i < len(states):
        s, k1, k2 = states[i]
        b = [beliefs[k1], beliefs[k2]]
        pols = [R.policy(arr, k, b[k], arr.theta0) for k in range(2)]
        assert all(p.pi.max() > 1 - 1e-12 for p in pols)  # a deterministic policy
        acts = [int(np.argmax(p.pi)) for p in pols]
        a = int(np.array(acts) @ arr.strides)
        for y, z in itertools.product(range(2), range(arr.env_O.shape[2])):
            pr = arr.env_T[a, s, y] * arr.env_O[a, y, z]
            if pr == 0:
                continue
            r = float(arr.reward[a, s, y, 0])
            nxt = []
            for k in range(2):
                agent = R.AgentState(theta=arr.theta0, theta_bar=arr.theta0, v=None, w=None,
                                     b=b[k], marginals=None)
                b2, _, _ = R.track(arr, k, agent, acts[k], int(arr.obs_table[z, k]), r)
                beliefs.setdefault(key(b2), b2)
                nxt.append(key(b2))
            j = add((y, *nxt))
            P[i, j] = P.get((i, j), 0.0) + pr
            rbar[i] = rbar.get(i, 0.0) + pr * r
        i += 1
        assert i < 2000
    N = len(states)
    M = np.zeros((N, N))
    for (i, j), p in P.items():
        M[i, j] += p
    V = np.linalg.solve(np.eye(N) - arr.gamma * M, np.array([rbar.get(i, 0.0) for i in range(N)]))
    mu = np.zeros(N)
    for i, p in start:
        mu[i] += p
    for _ in range(3000):  # the stationary distribution of the one continuing stream
        mu = mu @ M
    mine = np.array([st[1] for st in states])
    ub = np.unique(mine)
    w = np.array([mu[mine == x].sum() for x in ub])
    value = np.array([mu[mine == x] @ V[mine == x] for x in ub]) / np.maximum(w, 1e-300)
    keep = w > 1e-9
    return ub[keep], w[keep] / w[keep].sum(), value[keep]


def _best_rms(X, y, w):
    """The smallest weighted RMS error of any critic X @ v (weighted least squares)."""
    sw = np.sqrt(w)
    v, *_ = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)
    return float(np.sqrt(w @ (X @ v - y) ** 2))


def test_rich_critics_fit_a_fixed_policys_value_better_than_linear(tiger_09):
    errors, best = {}, {}
    x, w, value = None, None, None
    for kind in ("belief", "quadratic", "hat"):
        cfg, arr = _fixed(tiger_09, kind)
        if x is None:
            x, w, value = _exact_values(arr)
            assert len(x) == 5  # b(tiger-left) 0.03, 0.15, 0.5, 0.85, 0.97
            np.testing.assert_allclose(value, value[::-1], rtol=1e-9)  # symmetric
            assert value[2] < value[1] < value[0]  # and convex: lowest when most uncertain
        res = _learn_prepared(tiger_09, cfg, arr, steps=100_000, trials=8, seed=3,
                              first_trial=0, engine="compiled", record_rewards=False,
                              progress=False)
        np.testing.assert_array_equal(res.theta[:, 0], np.broadcast_to(arr.theta0,
                                                                       res.theta[:, 0].shape))
        X = np.array([R.value_features(arr, np.array([p, 1 - p])) for p in x])
        fit = (X @ res.v[:, 0].T).mean(axis=1)  # agent 0's critic, averaged over trials
        errors[kind] = float(np.sqrt(w @ (fit - value) ** 2))
        best[kind] = _best_rms(X, value, w)
    # no linear critic can represent the value (its best fit is a constant here) ...
    assert best["belief"] > 3.0
    assert errors["belief"] >= best["belief"] - 1e-9
    # ... the richer ones can, and the TD critic gets much closer than any linear one
    assert best["quadratic"] < 0.5 * best["belief"] and best["hat"] < 1e-6
    assert errors["quadratic"] < 0.5 * best["belief"]
    assert errors["hat"] < 0.5 * best["belief"]


@pytest.fixture(scope="module")
def tiger_09():
    import decpomdp

    return decpomdp.load("dectiger", discount=0.9)


def test_learn_result_has_the_longer_v(tiger):
    r = learn(tiger, LearnerConfig(value_features="hat", hat_knots=3), steps=20, trials=2)
    assert r.v.shape == (2, 2, 2 + 2 * 3)
