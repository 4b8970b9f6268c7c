"""MMDP value iteration against brute force over deterministic stationary policies."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.planning import solve_mmdp
from decpomdp.problems import dec_tiger


def brute_force_values(model, gamma):
    """max over all |A|^|S| deterministic policies of the exactly solved policy value."""
    S, A = model.n_states, model.n_joint_actions
    best = np.full(S, -np.inf)
    for policy in itertools.product(range(A), repeat=S):
        P = np.array([model.T[a, s] for s, a in enumerate(policy)])
        r = np.array([model.R[a, s] for s, a in enumerate(policy)])
        V = np.linalg.solve(np.eye(S) - gamma * P, r)
        best = np.maximum(best, V)  # an optimal policy is optimal in every state
    return best


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 3), st.sampled_from([0.0, 0.5, 0.9, 0.95]))
def test_value_iteration_equals_brute_force(seed, S, gamma):
    rng = np.random.default_rng(seed)
    n_actions = (2, int(rng.integers(1, 3)))
    A = n_actions[0] * n_actions[1]
    T = rng.random((A, S, S)) + 0.01
    T /= T.sum(axis=2, keepdims=True)
    model = DecPOMDP(
        n_actions=n_actions,
        n_observations=(1, 1),
        T=T,
        O=np.ones((A, S, 1)),
        R=rng.normal(size=(A, S)),
        b0=np.full(S, 1 / S),
        discount=gamma,
    )
    sol = solve_mmdp(model)
    expected = brute_force_values(model, gamma)
    np.testing.assert_allclose(sol.V, expected, atol=1e-9)
    # Q* satisfies the Bellman equation (paper eq. 2)
    np.testing.assert_allclose(sol.Q, (model.R + gamma * model.T @ sol.V).T, atol=1e-9)
    assert sol.value == pytest.approx(model.b0 @ expected, abs=1e-9)


def test_dectiger_mmdp_value_is_400():
    # the controller that sees the tiger opens the other door: 20 every step
    assert solve_mmdp(dec_tiger(), discount=0.95).value == pytest.approx(400.0, abs=1e-9)


def test_discount_one_is_refused():
    with pytest.raises(ConfigError, match=r"discount in \[0, 1\)"):
        solve_mmdp(dec_tiger())


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 3))
def test_finite_horizon_equals_brute_force(seed, horizon):
    from decpomdp.planning import solve_mmdp_finite

    rng = np.random.default_rng(seed)
    S, A, gamma = 2, 2, 0.9
    T = rng.random((A, S, S)) + 0.01
    T /= T.sum(axis=2, keepdims=True)
    model = DecPOMDP(
        n_actions=(2, 1),
        n_observations=(1, 1),
        T=T,
        O=np.ones((A, S, 1)),
        R=rng.normal(size=(A, S)),
        b0=np.array([0.3, 0.7]),
        discount=gamma,
    )
    best = -np.inf
    rules = list(itertools.product(range(A), repeat=S))  # a decision rule per step
    for plan in itertools.product(rules, repeat=horizon):
        b, total = model.b0.copy(), 0.0
        for t, rule in enumerate(plan):  # propagate the state distribution exactly
            total += gamma**t * sum(b[s] * model.R[rule[s], s] for s in range(S))
            b = sum(b[s] * model.T[rule[s], s] for s in range(S))
        best = max(best, total)
    assert solve_mmdp_finite(model, horizon).value == pytest.approx(best, abs=1e-12)
