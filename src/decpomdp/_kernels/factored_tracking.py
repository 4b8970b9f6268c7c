"""The robots' world and each agent's marginals in the factored learner's kernels (SPEC 9).

Helpers of :mod:`decpomdp._kernels.factored` (twins in
:mod:`decpomdp.learning.factored.reference`, tested equal): sampling, ``b @ M`` over a
marginal's support, the neighbour set ``N_k(b)``, the prediction and the observation update
of an agent's marginals, and the environment's step. Compiled on their own (not inlined),
as :mod:`decpomdp._kernels.factored` explains.
"""

from __future__ import annotations

from numba import njit

from decpomdp._kernels.inputs import Estimate, RobotObservation

__all__: list[str] = []


@njit(cache=True)
def _sample(p, u):
    c = 0.0
    n = p.shape[0]
    for i in range(n):
        c += p[i]
        if u < c:
            return i
    for i in range(n - 1, -1, -1):
        if p[i] > 0.0:
            return i
    return n - 1


@njit(cache=True)
def _combine(b, M, out):
    """``out = b @ M`` over ``b``'s support, in state order."""
    for c in range(M.shape[1]):
        out[c] = 0.0
    for x in range(b.shape[0]):
        bx = b[x]
        if bx != 0.0:
            for c in range(M.shape[1]):
                out[c] += bx * M[x, c]


@njit(cache=True)
def _mask(k, marg, cand, n_cand, match, bits, interactions, mask):
    """``N_k(b)`` over the candidate slots (reference: ``neighbour_mask``).

    ``bits[j, x]``: the local states one move can reach from ``x``, as a bit set, so a
    marginal's reach set is an OR over its support: ``O(|C_k| · X)`` work.
    """
    X = marg.shape[1]
    for m in range(mask.shape[0]):
        mask[m] = False
    if not interactions:
        return
    mine = 0
    for x in range(X):
        if marg[0, x] > 0.0:
            mine |= bits[k, x]
    for m in range(n_cand[k]):
        j = cand[k, m]
        theirs = 0
        for x in range(X):
            if marg[1 + m, x] > 0.0:
                theirs |= bits[j, x]
        for y in range(X):
            if (mine >> y) & 1:
                v = match[k, m, y]
                if v >= 0 and (theirs >> v) & 1:
                    mask[m] = True
                    break



@njit(cache=True)
def _predict(k, marg, own, P, P_mix, Q, cand, n_cand, estimate, pred, tmp):
    """Predict every marginal one step (reference: ``predict``)."""
    X, A = marg.shape[1], P.shape[1]
    for s in range(pred.shape[0]):
        for y in range(X):
            pred[s, y] = 0.0
    _combine(marg[0], P[k, own], pred[0])
    for m in range(n_cand[k]):
        j = cand[k, m]
        if estimate == Estimate.OPTIMISTIC:
            _combine(marg[1 + m], Q[j], tmp)
            best = 0
            for c in range(1, A):
                if tmp[c] > tmp[best]:
                    best = c
            _combine(marg[1 + m], P[j, best], pred[1 + m])
        else:  # Estimate.UNIFORM
            _combine(marg[1 + m], P_mix[j], pred[1 + m])


@njit(cache=True)
def _observe(k, pred, z, goals, n_cand, match, inv, out, free, E, like, h):
    """Condition the product on ``z^k`` and project back (reference: ``observe``).

    Returns True when the observation was impossible (``out`` = the prediction).
    """
    nc, X = n_cand[k], pred.shape[1]
    for s in range(pred.shape[0]):
        for y in range(X):
            out[s, y] = pred[s, y]
    for m in range(nc):
        for y in range(X):
            v = match[k, m, y]
            free[m, y] = 1.0 - (pred[1 + m, v] if v >= 0 else 0.0)
    for y in range(X):
        e = 1.0
        if nc > 0:
            e = free[0, y]
            for m in range(1, nc):
                e *= free[m, y]
        E[y] = e
    g_goal = goals[k]
    for y in range(X):
        if z == RobotObservation.CRASH:
            like[y] = 1.0 - E[y]
        elif z == RobotObservation.GOAL:
            like[y] = E[y] if y == g_goal else 0.0
        else:
            like[y] = E[y] if y != g_goal else 0.0
    total = 0.0
    for y in range(X):
        total += pred[0, y] * like[y]
    if not total > 0.0:
        return True
    for y in range(X):
        out[0, y] = pred[0, y] * like[y] / total
    for m in range(nc):
        # E_{-m}(y) into like (no longer needed), then the slot's update
        for y in range(X):
            e = 1.0
            first = True
            for i in range(nc):
                if i == m:
                    continue
                if first:
                    e = free[i, y]
                    first = False
                else:
                    e *= free[i, y]
            like[y] = e
        if z == RobotObservation.CRASH:
            base = 0.0
            for y in range(X):
                base += pred[0, y] * (1.0 - like[y])
            s = 0.0
            for v in range(X):
                ys = inv[k, m, v]
                extra = pred[0, ys] * like[ys] if ys >= 0 else 0.0
                f = pred[1 + m, v] * (base + extra)
                if f < 0.0:
                    f = 0.0
                h[v] = f
                s += f
        else:
            H = 0.0
            for y in range(X):
                gy = (y == g_goal) if z == RobotObservation.GOAL else (y != g_goal)
                E[y] = pred[0, y] * (1.0 if gy else 0.0) * like[y]
                H += E[y]
            s = 0.0
            for v in range(X):
                ys = inv[k, m, v]
                f = pred[1 + m, v] * (H - (E[ys] if ys >= 0 else 0.0))
                if f < 0.0:
                    f = 0.0
                h[v] = f
                s += f
        if s > 0.0:
            for v in range(X):
                out[1 + m, v] = h[v] / s
        # else: keep the prediction of this slot
    return False


@njit(cache=True)
def _environment(x, a, u, off, P, Rl, cells, goals, collision, count, y, z, own, pair_share):
    """Local moves, observations, the shared reward and each robot's own signal ``own``
    ``r_k + pair_share Σ_j r_kj`` (reference: ``environment``)."""
    n = x.shape[0]
    r = 0.0
    for k in range(n):
        y[k] = _sample(P[k, a[k], x[k]], u[off + k])
        own[k] = Rl[k, a[k], x[k], y[k]]
        r += own[k]
    for k in range(n):
        ck = cells[k, y[k]]
        same = 0
        for j in range(k):
            if cells[j, y[j]] == ck:
                same += 1
        r += collision * same
        count[ck] += 1
    for k in range(n):
        ck = cells[k, y[k]]
        own[k] += pair_share * collision * (count[ck] - 1)
        if count[ck] > 1:
            z[k] = RobotObservation.CRASH
        elif y[k] == goals[k]:
            z[k] = RobotObservation.GOAL
        else:
            z[k] = RobotObservation.NULL
    for k in range(n):
        count[cells[k, y[k]]] = 0
    return r
