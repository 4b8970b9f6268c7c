"""Each compiled kernel helper equals its NumPy reference twin (bitwise where it matters).

The helpers of :mod:`decpomdp._kernels.features`, :mod:`decpomdp._kernels.tracking` and
:mod:`decpomdp._kernels.simulate` are the ones ``learn_block`` and ``evaluate_block``
inline; Numba also compiles them on their own when called from Python, which is how they
are checked here.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp import simulate
from decpomdp._kernels import features as KF
from decpomdp._kernels import simulate as KS
from decpomdp._kernels import tracking as KT
from decpomdp.beliefs import (
    belief_combination,
    estimate_actions,
    update_independent,
    update_joint,
)
from decpomdp.learning import LearnerConfig
from decpomdp.learning.arrays import prepare
from decpomdp.learning.reference import policy


def _distribution(rng, n, sparsity=0.3):
    p = rng.random(n) * (rng.random(n) > sparsity)
    if p.sum() == 0:
        p[int(rng.integers(n))] = 1.0
    return p / p.sum()


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(1, 12), u=st.floats(0, 1, exclude_max=True))
def test_sample_twin(seed, n, u):
    p = _distribution(np.random.default_rng(seed), n)
    want = simulate.sample_index(p, u)
    assert KS.sample_row(p.reshape(1, n), 0, n, u) == want
    assert KS.sample_at(p.reshape(1, 1, n), 0, 0, n, u) == want


def test_sample_never_draws_a_zero_probability_outcome_past_the_sum():
    p = np.array([0.3, 0.3, 0.4 - 1e-12, 0.0])  # sums to just below 1
    u = 1.0 - 1e-13
    assert simulate.sample_index(p, u) == 2
    assert KS.sample_row(p.reshape(1, 4), 0, 4, u) == 2


@settings(max_examples=100, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    S=st.integers(1, 6),
    A=st.integers(1, 4),
    Z=st.integers(1, 5),
    obs_reward=st.booleans(),
)
def test_environment_step_twin(seed, S, A, Z, obs_reward):
    rng = np.random.default_rng(seed)
    T = np.stack([[_distribution(rng, S) for _ in range(S)] for _ in range(A)])
    O = np.stack([[_distribution(rng, Z) for _ in range(S)] for _ in range(A)])
    reward = rng.normal(size=(A, S, S, Z if obs_reward else 1))
    for _ in range(20):
        s, a = int(rng.integers(S)), int(rng.integers(A))
        u_y, u_z = rng.random(), rng.random()
        assert KS.env_step(T, O, reward, s, a, u_y, u_z) == simulate.step(
            T, O, reward, s, a, u_y, u_z
        )


def _cases(grid, tiger):
    out = []
    for model, tracking in ((grid, "independent"), (grid, "joint"), (tiger, "joint")):
        for estimate in ("optimistic", "paper-literal", "uniform"):
            for reward_beliefs in (False, True):
                config = LearnerConfig(
                    tracking=tracking, action_estimate=estimate, reward_beliefs=reward_beliefs
                )
                out.append((model.name, prepare(model, config)))
    return out


@pytest.fixture(scope="module")
def prepared(grid, tiger):
    return _cases(grid, tiger)


def _random_belief(arr, rng):
    """A belief the engines could hold: a product of marginals (independent) or any (joint)."""
    if arr.independent:
        marg = np.zeros_like(arr.b0_marginals)
        for j in range(arr.n_agents):
            marg[j, : arr.n_local[j]] = rng.dirichlet(np.ones(arr.n_local[j]) * 0.3)
        b = np.ones(arr.n_states)
        for j in range(arr.n_agents):
            b = b * marg[j, arr.state_table[:, j]]
        return b, marg
    b = _distribution(rng, arr.n_states, 0.5)
    return b, np.zeros((arr.n_agents, 1))


def _kernel_state(arr, b, marg):
    n, S = arr.n_agents, arr.n_states
    bb = np.broadcast_to(b, (1, n, S)).copy()
    mm = np.broadcast_to(marg, (1, n, *marg.shape)).copy()
    supp = np.zeros((n, S), dtype=np.uint64)
    m = 0
    for k in range(n):
        m = KF._support_row(b, supp, k)
    return bb, mm, supp, m


def test_policy_twin(prepared):
    rng = np.random.default_rng(0)
    for _, arr in prepared[:1] + prepared[-1:]:
        n, A = arr.n_agents, arr.n_joint_actions
        nmax, pmax = int(arr.n_actions.max()), arr.members.shape[2]
        for _ in range(20):
            b, _marg = _random_belief(arr, rng)
            theta = arr.Q + rng.normal(size=arr.Q.shape)
            acc = np.zeros((n, 4, A))
            for k in range(n):
                acc[k, 0] = belief_combination(b, theta)  # the kernels' sums, same order
            p, pi, q = np.empty((n, A)), np.empty((n, nmax)), np.empty((n, nmax, pmax))
            for k in range(n):
                n_own = int(arr.n_actions[k])
                assert KF._softmax(acc, k, 0, arr.members, n_own, A // n_own, q, pi, p, True)
                ref = policy(arr, k, b, theta)
                np.testing.assert_array_equal(acc[k, 0], ref.u)
                np.testing.assert_allclose(p[k], ref.p, rtol=1e-13, atol=1e-300)
                np.testing.assert_allclose(pi[k, :n_own], ref.pi, rtol=1e-13)
                for c in range(n_own):
                    np.testing.assert_allclose(
                        q[k, c, : A // n_own], ref.q[c, arr.members[k, c, : A // n_own]],
                        rtol=1e-13,
                    )


def test_belief_update_twin_is_bitwise(prepared):
    """``_update_belief`` == the estimate and update of :mod:`decpomdp.beliefs`, every option."""
    rng = np.random.default_rng(1)
    for name, arr in prepared:
        model, params = arr.model_arrays(), arr.params()
        n, S, A = arr.n_agents, arr.n_states, arr.n_joint_actions
        X = arr.b0_marginals.shape[1]
        rewards = np.unique(arr.reward)
        for _ in range(15):
            b, marg = _random_belief(arr, rng)
            bb, mm, supp, m = _kernel_state(arr, b, marg)
            k = int(rng.integers(n))
            own = int(rng.integers(arr.n_actions[k]))
            zk = int(rng.integers(arr.n_observations[k]))
            r = float(rng.choice(rewards))
            acc = np.zeros((n, 4, A))
            acc[k, 3] = belief_combination(b, arr.Q)
            scratch = dict(
                sums=np.empty(int(arr.n_actions.max())),
                cands=np.empty(A, dtype=np.int64),
                cw=np.empty(A),
                local=np.empty((n, X)),
                f=np.empty(S),
                pred=np.empty(S),
                tmp=np.empty(S),
                bj=np.empty(S),
                margnew=np.zeros((n, X)),
                bnew=np.empty(S),
            )
            imp = KT._update_belief(bb, mm, 0, k, supp, m, own, zk, r, acc, model, params,
                                   **scratch)
            actions, weights = estimate_actions(arr, k, own, b)
            if arr.independent:
                want_marg, want_b, want_imp = update_independent(
                    arr, k, marg, actions, weights, zk, r
                )
                np.testing.assert_array_equal(scratch["margnew"], want_marg, err_msg=name)
            else:
                want_b, want_imp = update_joint(arr, k, b, actions, weights, zk, r)
            assert imp == want_imp
            np.testing.assert_array_equal(scratch["bnew"], want_b, err_msg=name)


@pytest.mark.parametrize("kind", ["quadratic", "hat"])
def test_extra_value_features_twin_is_bitwise(grid, tiger, kind):
    """``_extra_features`` == the entries of ``reference.value_features`` past ``b``."""
    from decpomdp._kernels.inputs import ValueFeatures
    from decpomdp.learning.reference import value_features

    rng = np.random.default_rng(2)
    code = ValueFeatures.QUADRATIC if kind == "quadratic" else ValueFeatures.HAT
    for model, tracking in ((grid, "independent"), (grid, "joint"), (tiger, "joint"),
                            (_three_agents(), "independent")):
        arr = prepare(model, LearnerConfig(value_features=kind, tracking=tracking, hat_knots=6))
        params = arr.params()
        n, S = arr.n_agents, arr.n_states
        for _ in range(10):
            b, marg = _random_belief(arr, rng)
            if rng.random() < 0.3:  # a corner: the belief certain of one state
                b = np.eye(S)[int(rng.integers(S))]
                marg = np.zeros_like(marg)
                if arr.independent:
                    for j in range(n):
                        marg[j, arr.state_table[int(np.argmax(b)), j]] = 1.0
            NE = params.n_extra
            fidx = np.zeros((n + 1, NE), dtype=np.int64)
            fval = np.zeros((n + 1, NE))
            m = KF._extra_features(code, params.hat_knots, b, marg, S, n,
                                  arr.model_arrays().n_local, arr.independent, fidx, fval, n)
            dense = np.zeros(arr.n_features)
            dense[fidx[n, :m]] = fval[n, :m]
            assert len(set(fidx[n, :m])) == m  # each feature written once
            want = value_features(arr, b, marg if arr.independent else None)
            np.testing.assert_array_equal(dense[S:], want[S:])


def _three_agents():
    """A random three-agent TI model (the pair products of the quadratic features need n >= 3)."""
    from decpomdp.models import TIDecPOMDP

    rng = np.random.default_rng(0)
    n_local, n_actions = (2, 3, 2), (2, 2, 2)
    local_T = tuple(np.stack([[_distribution(rng, x, 0.0) for _ in range(x)] for _ in range(a)])
                    for a, x in zip(n_actions, n_local))
    S, A = 12, 8
    O = np.stack([[_distribution(rng, 8, 0.0) for _ in range(S)] for _ in range(A)])
    return TIDecPOMDP(local_T=local_T, n_observations=(2, 2, 2), O=O,
                      R=rng.normal(size=(A, S)), b0=_distribution(rng, S, 0.0), discount=0.9,
                      name="three-agents")


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 10**6), A=st.integers(1, 4), S=st.integers(1, 9),
       sparsity=st.sampled_from([0.0, 0.5, 0.9, 1.0]))
def test_sparse_rows_hold_every_nonzero_entry_in_increasing_order(seed, A, S, sparsity):
    from decpomdp._kernels.inputs import sparse_rows

    rng = np.random.default_rng(seed)
    T = rng.random((A, S, S)) * (rng.random((A, S, S)) >= sparsity)
    nnz, nxt, prob = sparse_rows(T)
    for a in range(A):
        for s in range(S):
            ys = [int(y) for y in range(S) if T[a, s, y] != 0.0]  # the dense loop's visits
            assert nnz[a, s] == len(ys)
            assert nxt[a, s, : len(ys)].tolist() == ys
            assert prob[a, s, : len(ys)].tolist() == [T[a, s, y] for y in ys]
            assert not prob[a, s, len(ys):].any()
