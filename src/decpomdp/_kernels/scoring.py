"""Test runs of the joint learner's frozen policies (SPEC 6): the compiled twin of
:func:`decpomdp.learning.scoring.evaluate_reference` (tested equal).

Compiled as :mod:`decpomdp._kernels.learner`'s kernel is (its docstring says why), from
the same inlined helpers (:mod:`decpomdp._kernels.features`,
:mod:`decpomdp._kernels.tracking`) and the one simulator's twin
(:mod:`decpomdp._kernels.simulate`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from decpomdp._kernels.features import _softmax, _support_row
from decpomdp._kernels.inputs import Estimate
from decpomdp._kernels.simulate import env_step, sample_row
from decpomdp._kernels.threads import Pipeline, run_chunks
from decpomdp._kernels.tracking import _update_belief

__all__ = ["evaluate_block"]


def evaluate_block(U, theta, b_start, marg_start, b0, greedy, scores, model, params):
    """Test runs of frozen policies (SPEC 6) on threads; arguments as :func:`_evaluate_runs`."""
    run_chunks(_evaluate_runs, U.shape[0] * U.shape[1], U, theta, b_start, marg_start, b0,
               greedy, scores, model, params)


@njit(nogil=True, cache=True, error_model="numpy", pipeline_class=Pipeline)
def _evaluate_runs(lo, hi, U, theta, b_start, marg_start, b0, greedy, scores, model, params):
    """Test runs ``lo .. hi - 1`` of frozen policies (SPEC 6); twin of ``evaluate_reference``.

    Run ``job`` is episode ``job % E`` of policy ``job // E``
    (:func:`decpomdp.learning.scoring.evaluate_reference`).

    Parameters
    ----------
    U : (K, E, 1 + steps * (n + 2)) uniforms: the start state, then one row per step.
    theta : (K, n, S, A). b_start : (S,), marg_start : (n, Xmax): the restarted beliefs.
    b0 : (S,) start distribution. greedy : act on ``argmax pi`` instead of sampling.
    scores : (K, E) out: ``Σ_t gamma^t r_t``.
    model, params : :class:`~decpomdp._kernels.inputs.ModelArrays`, ``LearnerParams``.
    """
    act_table, members, obs_table = model.act_table, model.members, model.obs_table
    n_actions, strides, Q = model.n_actions, model.strides, model.Q
    env_T, env_O, reward = model.env_T, model.env_O, model.reward
    gamma, independent = params.gamma, params.independent
    E = U.shape[1]
    n = act_table.shape[1]
    A = act_table.shape[0]
    S = Q.shape[0]
    m_draw = n + 2
    steps = (U.shape[2] - 1) // m_draw
    nmax = 0
    for k in range(n):
        nmax = max(nmax, n_actions[k])
    pmax = members.shape[2]
    X = marg_start.shape[1]
    need_bQ = params.estimate != Estimate.UNIFORM
    for job in range(lo, hi):
        i = job // E
        e = job - i * E
        b = np.empty((1, n, S))
        marg = np.empty((1, n, n, X))
        supp = np.empty((n, S), dtype=np.uint64)
        msupp = np.empty(n, dtype=np.int64)
        acc = np.zeros((n, 4, A))  # (b @ theta, -, -, b @ Q*), as in learn_block
        p = np.empty((n, A))
        pi = np.empty((n, nmax))
        q = np.empty((n, nmax, pmax))
        sums = np.empty(nmax)
        cands = np.empty(A, dtype=np.int64)
        cw = np.empty(A)
        f = np.empty(S)
        pred = np.empty(S)
        tmp = np.empty(S)
        bj = np.empty(S)
        bnew = np.empty(S)
        local = np.empty((n, X))
        margnew = np.empty((n, X))
        acts = np.empty(n, dtype=np.int64)
        for k in range(n):
            for ss in range(S):
                b[0, k, ss] = b_start[ss]
            for j in range(n):
                for x in range(X):
                    marg[0, k, j, x] = marg_start[j, x]
            msupp[k] = _support_row(b_start, supp, k)
        s = sample_row(b0.reshape((1, S)), 0, S, U[i, e, 0])
        score = 0.0
        disc = 1.0
        for t in range(steps):
            base = 1 + t * m_draw
            for k in range(n):
                n_own = n_actions[k]
                for a in range(A):
                    acc[k, 0, a] = 0.0
                if need_bQ:
                    for a in range(A):
                        acc[k, 3, a] = 0.0
                for j in range(msupp[k]):
                    ss = supp[k, j]
                    bs = b[0, k, ss]
                    for a in range(A):
                        acc[k, 0, a] += bs * theta[i, k, ss, a]
                    if need_bQ:
                        for a in range(A):
                            acc[k, 3, a] += bs * Q[ss, a]
                _softmax(acc, k, 0, members, n_own, A // n_own, q, pi, p, False)
                if greedy:
                    best = 0
                    for c in range(1, n_own):
                        if pi[k, c] > pi[k, best]:
                            best = c
                    acts[k] = best
                else:
                    acts[k] = sample_row(pi, k, n_own, U[i, e, base + k])
            a_joint = 0
            for k in range(n):
                a_joint += acts[k] * strides[k]
            y, z, r = env_step(env_T, env_O, reward, s, a_joint, U[i, e, base + n],
                               U[i, e, base + n + 1])
            score += disc * r
            disc *= gamma
            for k in range(n):
                zk = obs_table[z, k]
                _update_belief(b, marg, 0, k, supp, msupp[k], acts[k], zk, r, acc, model, params,
                               sums, cands, cw, local, f, pred, tmp, bj, margnew, bnew)
                for ss in range(S):
                    b[0, k, ss] = bnew[ss]
                if independent:
                    for j in range(n):
                        for x in range(X):
                            marg[0, k, j, x] = margnew[j, x]
                msupp[k] = _support_row(bnew, supp, k)
            s = y
        scores[i, e] = score
