"""The policy (eq. 6), compatible features (eq. 7) and their identities."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp.learning import LearnerConfig
from decpomdp.learning.arrays import prepare
from decpomdp.learning.reference import features, policy


@pytest.fixture(scope="module")
def arr3(ti3):
    return prepare(ti3, LearnerConfig())


def _log_pi(arr, agent, b, theta, c):
    u = b @ theta
    own = arr.act_table[:, agent]
    top = u.max()
    return np.log(np.exp(u[own == c] - top).sum()) - np.log(np.exp(u - top).sum())


@pytest.mark.parametrize("agent", [0, 1, 2])
def test_phi_equals_finite_differences_of_log_pi(arr3, agent):
    rng = np.random.default_rng(agent)
    S, A = arr3.n_states, arr3.n_joint_actions
    b = rng.dirichlet(np.ones(S))
    theta = rng.normal(size=(S, A)) * 3
    pol = policy(arr3, agent, b, theta)
    h = 1e-6
    for c in range(arr3.n_actions[agent]):
        phi = features(b, pol, c)
        numeric = np.empty((S, A))
        for s in range(S):
            for a in range(A):
                e = np.zeros((S, A))
                e[s, a] = h
                numeric[s, a] = (
                    _log_pi(arr3, agent, b, theta + e, c) - _log_pi(arr3, agent, b, theta - e, c)
                ) / (2 * h)
        np.testing.assert_allclose(phi, numeric, atol=1e-7)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), scale=st.sampled_from([0.1, 1.0, 30.0, 1000.0]),
       agent=st.integers(0, 2))
def test_policy_invariants(arr3, seed, scale, agent):
    rng = np.random.default_rng(seed)
    S, A = arr3.n_states, arr3.n_joint_actions
    b = rng.dirichlet(np.ones(S) * 0.3)
    theta = rng.normal(size=(S, A)) * scale
    pol = policy(arr3, agent, b, theta)
    assert np.all(np.isfinite(pol.q)) and np.all(np.isfinite(pol.p))
    assert pol.pi.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(pol.q.sum(axis=1), 1.0, atol=1e-12)
    # sum_c pi(b, c) phi_c = 0 for compatible features (SPEC 4.6)
    total = sum(pol.pi[c] * features(b, pol, c) for c in range(len(pol.pi)))
    assert np.abs(total).max() <= 1e-12 * max(1.0, np.abs(features(b, pol, 0)).max())


def test_q_is_a_softmax_on_the_subset_even_where_p_underflows(tiger):
    arr = prepare(tiger, LearnerConfig())
    b = np.array([1.0, 0.0])
    theta = np.zeros((2, 9))
    theta[0, arr.act_table[:, 0] == 0] = 2000.0  # every joint action with a^0 = 0 dominates
    theta[0, 4] = 1000.0  # so p is exactly 0 on the subset a^0 = 1 ...
    pol = policy(arr, 0, b, theta)
    assert pol.pi[1] == 0.0
    sub = arr.act_table[:, 0] == 1
    # ... but q on that subset is still the softmax of the subset's scores
    expected = np.exp(theta[0, sub] - theta[0, sub].max())
    np.testing.assert_allclose(pol.q[1, sub], expected / expected.sum())
