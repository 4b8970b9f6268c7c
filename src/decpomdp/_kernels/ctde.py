"""Numba kernel of the ``ctde`` learner (docs/ctde.md), twin of ``learning/ctde/reference.py``.

Twin, tested equal to 1e-9: :func:`decpomdp.learning.ctde.reference.episode`. The kernel
runs a block of learning episodes for trials ``lo .. hi - 1`` (:func:`~decpomdp._kernels.
threads.run_chunks` shares the trials among threads; each trial is one thread's, so the
numbers do not depend on the number of threads). ``U[trial, e, :]`` holds episode ``e``'s
uniforms: the start state, then per step each agent's action, the next state and the
joint observation; ``lengths[e]`` its steps. :func:`learn_episodes` has the state critic
``V(s, m)``, :func:`learn_episodes_cf` the counterfactual ``Q(s, m, a)``
(:func:`decpomdp.learning.ctde.reference._episode_counterfactual`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from decpomdp._kernels.simulate import sample_at, sample_row

__all__ = ["learn_episodes", "learn_episodes_cf"]


@njit(inline="always")
def _step(T_index, T_value, T_count, O, reward, s, a, u_y, u_z):
    """``y ~ T[a, s, .]`` over the row's positive entries (the same draw as over the whole
    row: :func:`decpomdp.learning.ctde.arrays.support_of`), ``z ~ O[a, y, .]`` and the
    realized reward: :func:`decpomdp.simulate.step`'s outcome."""
    n = T_count[a, s]
    y = T_index[a, s, n - 1] if n > 0 else T_index.shape[1] - 1
    c = 0.0
    for j in range(n):
        c += T_value[a, s, j]
        if u_y < c:
            y = T_index[a, s, j]
            break
    z = sample_at(O, a, y, O.shape[2], u_z)
    r = reward[a, s, y, z if reward.shape[3] > 1 else 0]
    return y, z, r


@njit(inline="always")
def _start(b0, u):
    """``s ~ b0`` (sample_index's rule)."""
    S = b0.shape[0]
    c = 0.0
    for x in range(S):
        c += b0[x]
        if u < c:
            return x
    for x in range(S - 1, -1, -1):
        if b0[x] > 0.0:
            return x
    return S - 1


@njit(inline="always")
def _softmax_row(theta, i, k, m, A, p):
    """``p[k, :A] = softmax θ[i, k, m, :A]`` (the max subtracted)."""
    top = theta[i, k, m, 0]
    for c in range(1, A):
        if theta[i, k, m, c] > top:
            top = theta[i, k, m, c]
    z_sum = 0.0
    for c in range(A):
        p[k, c] = math.exp(theta[i, k, m, c] - top)
        z_sum += p[k, c]
    for c in range(A):
        p[k, c] = p[k, c] / z_sum


@njit(inline="always")
def _act(theta, i, e, base, U, s, mem, new, acts, p, strides, n_actions, n_obs, obs_table,
         transitions, T_index, T_value, T_count, O, reward):
    """One step of trial ``i``: each agent's action from its memory (``acts``, ``p`` its
    policy rows), the outcome, the next memories (``new``, from the memory table
    ``transitions``); returns ``(a, y, r)``
    (twin of :func:`decpomdp.learning.ctde.reference._act`)."""
    n = n_actions.shape[0]
    a = 0
    for k in range(n):
        _softmax_row(theta, i, k, mem[k], n_actions[k], p)
        acts[k] = sample_row(p, k, n_actions[k], U[i, e, base + k])
        a += acts[k] * strides[k]
    y, z, r = _step(T_index, T_value, T_count, O, reward, s, a, U[i, e, base + n],
                    U[i, e, base + n + 1])
    for k in range(n):
        new[k] = transitions[k, mem[k], acts[k] * n_obs[k] + obs_table[z, k]]
    return a, y, r


@njit(nogil=True, cache=True)
def learn_episodes(lo, hi, U, lengths, theta, w, v0, v, returns, T_index, T_value, T_count,
                   O, reward, b0,
                   n_actions, n_obs, strides, obs_table, transitions, gamma, alpha,
                   beta, scale):
    n = n_actions.shape[0]
    A_max = theta.shape[3]
    share = beta / (n + 1)
    p = np.empty((n, A_max))
    mem = np.empty(n, dtype=np.int64)
    new = np.empty(n, dtype=np.int64)
    acts = np.empty(n, dtype=np.int64)
    for i in range(lo, hi):
        for e in range(lengths.shape[0]):
            steps = lengths[e]
            s = _start(b0, U[i, e, 0])
            for k in range(n):
                mem[k] = 0
            total = 0.0
            for t in range(steps):
                a, y, r = _act(theta, i, e, 1 + t * (n + 2), U, s, mem, new, acts, p, strides,
                               n_actions, n_obs, obs_table, transitions, T_index, T_value,
                               T_count, O, reward)
                total += r
                value = v0[i, s]
                for k in range(n):
                    value += v[i, k, s, mem[k]]
                after = 0.0
                if t != steps - 1:
                    after = v0[i, y]
                    for k in range(n):
                        after += v[i, k, y, new[k]]
                delta = r / scale + gamma * after - value
                v0[i, s] += share * delta
                for k in range(n):
                    v[i, k, s, mem[k]] += share * delta
                for k in range(n):
                    A = n_actions[k]
                    m = mem[k]
                    dot = 0.0
                    for cc in range(A):
                        phi = (1.0 if cc == acts[k] else 0.0) - p[k, cc]
                        dot += phi * w[i, k, m, cc]
                    coef = beta * (delta - dot)
                    for cc in range(A):
                        phi = (1.0 if cc == acts[k] else 0.0) - p[k, cc]
                        w[i, k, m, cc] += coef * phi
                        theta[i, k, m, cc] += alpha * w[i, k, m, cc]
                s = y
                for k in range(n):
                    mem[k] = new[k]
            returns[i, e] = total


@njit(nogil=True, cache=True)
def learn_episodes_cf(lo, hi, U, lengths, theta, q0, q, returns, T_index, T_value, T_count,
                      O, reward, b0,
                      n_actions, n_obs, strides, obs_table, transitions, act_table,
                      gamma, alpha, beta, scale, entropy):
    n = n_actions.shape[0]
    A_max = theta.shape[3]
    n_joint_actions = act_table.shape[0]
    share = beta / (n + 1)
    p = np.empty((n, A_max))
    pn = np.empty((n, A_max))
    qc = np.empty(A_max)
    mem = np.empty(n, dtype=np.int64)
    new = np.empty(n, dtype=np.int64)
    acts = np.empty(n, dtype=np.int64)
    for i in range(lo, hi):
        for e in range(lengths.shape[0]):
            steps = lengths[e]
            s = _start(b0, U[i, e, 0])
            for k in range(n):
                mem[k] = 0
            total = 0.0
            for t in range(steps):
                a, y, r = _act(theta, i, e, 1 + t * (n + 2), U, s, mem, new, acts, p, strides,
                               n_actions, n_obs, obs_table, transitions, T_index, T_value,
                               T_count, O, reward)
                total += r
                for k in range(n):
                    A = n_actions[k]
                    m = mem[k]
                    others = a - acts[k] * strides[k]
                    mean = 0.0
                    for c in range(A):
                        qc[c] = q0[i, s, others + c * strides[k]] + q[i, k, s, m, c]
                        mean += p[k, c] * qc[c]
                    centre = 0.0
                    for c in range(A):
                        centre += theta[i, k, m, c]
                    centre = centre / A
                    for c in range(A):
                        theta[i, k, m, c] += alpha * ((qc[c] - mean)
                                                      - entropy * (theta[i, k, m, c] - centre))
                value = q0[i, s, a]
                for k in range(n):
                    value += q[i, k, s, mem[k], acts[k]]
                after = 0.0
                if t != steps - 1:
                    for k in range(n):
                        _softmax_row(theta, i, k, new[k], n_actions[k], pn)
                    for j in range(n_joint_actions):
                        w = 1.0
                        for k in range(n):
                            w = w * pn[k, act_table[j, k]]
                        after += w * q0[i, y, j]
                    for k in range(n):
                        part = 0.0
                        for c in range(n_actions[k]):
                            part += pn[k, c] * q[i, k, y, new[k], c]
                        after += part
                delta = r / scale + gamma * after - value
                q0[i, s, a] += share * delta
                for k in range(n):
                    q[i, k, s, mem[k], acts[k]] += share * delta
                s = y
                for k in range(n):
                    mem[k] = new[k]
            returns[i, e] = total
