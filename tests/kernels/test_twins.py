"""Each Numba kernel helper equals its NumPy reference twin (bitwise where it matters)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp._kernels import learner as K
from decpomdp.beliefs import estimate_actions, update_independent, update_joint
from decpomdp.learning import LearnerConfig
from decpomdp.learning.arrays import prepare
from decpomdp.learning.reference import policy, sample_index


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(1, 12), u=st.floats(0, 1, exclude_max=True))
def test_sample_twin(seed, n, u):
    rng = np.random.default_rng(seed)
    p = rng.random(n) * (rng.random(n) > 0.3)
    if p.sum() == 0:
        p[0] = 1.0
    p /= p.sum()
    assert K._sample(p, n, u) == sample_index(p, u)


@pytest.fixture(scope="module")
def grid_arrays(grid):
    return {mode: prepare(grid, LearnerConfig(action_estimate=mode))
            for mode in ("optimistic", "paper-literal", "uniform")}


def _scratch(arr):
    S, A, n = arr.n_states, arr.n_joint_actions, arr.n_agents
    X = arr.b0_marginals.shape[1]
    return dict(bQ=np.empty(A), sums=np.empty(int(arr.n_actions.max())),
                cands=np.empty(A, dtype=np.int64), cw=np.empty(A), local=np.empty((n, X)),
                f=np.empty(S), pred=np.empty(S), acc=np.empty(S), bj=np.empty(S),
                out_marg=np.empty((n, X)), out_b=np.empty(S))


def test_policy_twin(grid_arrays):
    arr = grid_arrays["optimistic"]
    rng = np.random.default_rng(0)
    for _ in range(20):
        b = rng.dirichlet(np.ones(arr.n_states) * 0.2)
        theta = arr.Q + rng.normal(size=arr.Q.shape)
        supp = np.empty(arr.n_states, dtype=np.int64)
        m = K._support(b, supp)
        for k in range(2):
            u, p, pi, q = np.empty(16), np.empty(16), np.empty(4), np.empty((4, 4))
            assert K._policy(b, supp, m, theta, arr.members[k], 4, u, p, pi, q)
            ref = policy(arr, k, b, theta)
            np.testing.assert_array_equal(u, ref.u)  # same summation order
            np.testing.assert_allclose(p, ref.p, rtol=1e-13, atol=1e-300)
            np.testing.assert_allclose(pi, ref.pi, rtol=1e-13)
            for c in range(4):
                np.testing.assert_allclose(q[c], ref.q[c, arr.members[k, c]], rtol=1e-13)


@pytest.mark.parametrize("mode", ["optimistic", "paper-literal", "uniform"])
def test_independent_update_twin_is_bitwise(grid_arrays, mode):
    arr = grid_arrays[mode]
    rng = np.random.default_rng(1)
    sc = _scratch(arr)
    for _ in range(30):
        marg = np.zeros_like(arr.b0_marginals)
        for j in range(2):
            marg[j] = rng.dirichlet(np.ones(9) * 0.3)
        b = np.ones(81)
        for j in range(2):
            b *= marg[j, arr.state_table[:, j]]
        k, own, zk = int(rng.integers(2)), int(rng.integers(4)), int(rng.integers(3))
        supp = np.empty(81, dtype=np.int64)
        m = K._support(b, supp)
        imp = K._track(k, b, marg, supp, m, own, zk, -1.0, True, False, arr.estimate,
                       arr.act_table, arr.n_actions, arr.strides, arr.Q, arr.env_T, arr.env_O,
                       arr.O_k, arr.reward, arr.obs_table, arr.n_local, arr.local_T,
                       arr.state_table, arr.exc_states, arr.exc_T, **sc)
        actions, w = estimate_actions(arr, k, own, b)
        want_marg, want_b, want_imp = update_independent(arr, k, marg, actions, w, zk, -1.0)
        assert imp == want_imp
        np.testing.assert_array_equal(sc["out_b"], want_b)
        np.testing.assert_array_equal(sc["out_marg"], want_marg)


@pytest.mark.parametrize("reward_beliefs", [False, True])
def test_joint_update_twin_is_bitwise(tiger, reward_beliefs):
    arr = prepare(tiger, LearnerConfig(action_estimate="uniform", reward_beliefs=reward_beliefs))
    rng = np.random.default_rng(2)
    sc = _scratch(arr)
    for _ in range(30):
        b = rng.dirichlet(np.ones(2))
        k, own, zk = int(rng.integers(2)), int(rng.integers(3)), int(rng.integers(2))
        r = float(rng.choice([-2.0, 9.0, -101.0, 20.0]))
        supp = np.empty(2, dtype=np.int64)
        m = K._support(b, supp)
        imp = K._track(k, b, arr.b0_marginals, supp, m, own, zk, r, False, reward_beliefs,
                       arr.estimate, arr.act_table, arr.n_actions, arr.strides, arr.Q,
                       arr.env_T, arr.env_O, arr.O_k, arr.reward, arr.obs_table, arr.n_local,
                       arr.local_T, arr.state_table, arr.exc_states, arr.exc_T, **sc)
        actions, w = estimate_actions(arr, k, own, b)
        want, want_imp = update_joint(arr, k, b, actions, w, zk, r)
        assert imp == want_imp
        np.testing.assert_array_equal(sc["out_b"], want)
