"""Belief tracking of the joint learner's kernels (SPEC 5): the compiled twins of
:mod:`decpomdp.beliefs` (tested equal).

Helpers of :mod:`decpomdp._kernels.learner` and :mod:`decpomdp._kernels.scoring`, all
``inline="always"`` (the reasons are :mod:`decpomdp._kernels.learner`'s): the estimate of
the others' actions, joint and independent tracking, optionally conditioned on the shared
reward, and :func:`_update_belief`, which picks among them. They read the model's arrays
from :class:`~decpomdp._kernels.inputs.ModelArrays` and the options from
:class:`~decpomdp._kernels.inputs.LearnerParams`, fields by name; the scratch arrays are
the kernels' own.
"""

from __future__ import annotations

from numba import njit

from decpomdp._kernels.inputs import Estimate

__all__: list[str] = []

_TOL = 1e-9  # == decpomdp.beliefs.REWARD_TOL

@njit(inline="always")
def _estimate_from(sums4, k, own, members, per, act_table, n_actions, strides, estimate,
                   sums, cands, cw):
    """Candidate joint actions and weights of SPEC 5; returns how many.

    Twin of :func:`decpomdp.beliefs.estimate_actions`, given ``sums4[k, 3] = b @ Q*``
    (summed over the support in state order).
    """
    A = act_table.shape[0]
    n = act_table.shape[1]
    if estimate == Estimate.UNIFORM:
        for j in range(per):
            cands[j] = members[k, own, j]
        for j in range(per):
            cw[j] = 1.0 / per
        return per
    if estimate == Estimate.OPTIMISTIC:  # only a^k's completions compared, in increasing order
        best = -1
        bestv = 0.0
        for j in range(per):
            a = members[k, own, j]
            v = sums4[k, 3, a]
            if best < 0 or v > bestv:
                best = a
                bestv = v
        cands[0] = best
    else:
        joint = 0
        for j in range(n):
            if j == k:
                joint += own * strides[j]
                continue
            for c in range(n_actions[j]):
                sums[c] = 0.0
            for a in range(A):
                sums[act_table[a, j]] += sums4[k, 3, a]
            bestc = 0
            for c in range(1, n_actions[j]):
                if sums[c] > sums[bestc]:
                    bestc = c
            joint += bestc * strides[j]
        cands[0] = joint
    cw[0] = 1.0
    return 1


@njit(inline="always")
def _finish_into(f, pred, out):
    """``out = f / Σf``; if ``Σf = 0`` the normalised prediction. Returns True if impossible.

    (A division, not ``f * (1 / Σf)``: ``Σf`` can be subnormal, and ``1 / Σf`` then overflows.)
    """
    S = f.shape[0]
    total = 0.0
    for y in range(S):
        total += f[y]
    if total > 0.0:
        for y in range(S):
            out[y] = f[y] / total
        return False
    total = 0.0
    for y in range(S):
        total += pred[y]
    for y in range(S):
        out[y] = pred[y] / total
    return True


@njit(inline="always")
def _joint_update(b, i, k, supp, m, cands, cw, nc, zk, env_T, O_kT, f, pred, acc, out):
    """Joint tracking of ``b[i, k]`` (twin of :func:`decpomdp.beliefs.update_joint`).

    ``O_kT[k, a, z, y] = O_k[k, a, y, z]`` (contiguous in ``y``).
    """
    S = f.shape[0]
    for y in range(S):
        f[y] = 0.0
        pred[y] = 0.0
    for ci in range(nc):
        a = cands[ci]
        wa = cw[ci]
        for y in range(S):
            acc[y] = 0.0
        for j in range(m):
            s = supp[k, j]
            bs = b[i, k, s]
            for y in range(S):
                acc[y] += bs * env_T[a, s, y]
        for y in range(S):
            pred[y] += wa * acc[y]
            f[y] += wa * acc[y] * O_kT[k, a, zk, y]
    return _finish_into(f, pred, out)


@njit(inline="always")
def _expand(rows, n, n_local, out):
    """``out[y] = (((1 * rows[0, y_0]) * rows[1, y_1]) * ..)``: the product of the marginals.

    Joint states are numbered last agent fastest (``models.joint``), so the
    product is built in place, one agent at a time, with the same rounding.
    """
    if n == 2:
        X1 = n_local[1]
        for x0 in range(n_local[0]):
            v0 = 1.0 * rows[0, x0]
            base = x0 * X1
            for x1 in range(X1):
                out[base + x1] = v0 * rows[1, x1]
        return
    out[0] = 1.0
    size = 1
    for j in range(n):
        X = n_local[j]
        for idx in range(size - 1, -1, -1):
            val = out[idx]
            base = idx * X
            for x in range(X):
                out[base + x] = val * rows[j, x]
        size *= X


@njit(inline="always")
def _project(p1, n, n_local, lstr, out_marg):
    """``out_marg[j, x] = Σ_{y : y_j = x} p1[y]``, summed in increasing ``y``.

    The order is that of :func:`decpomdp.beliefs.marginals_of`, so the two agree bitwise.

    ``lstr[j]`` is agent ``j``'s stride in the joint state index.
    """
    S = p1.shape[0]
    for j in range(n):
        X = n_local[j]
        ls = lstr[j]
        for x in range(out_marg.shape[1]):
            out_marg[j, x] = 0.0
        if ls == 1:
            for o in range(S // X):
                base = o * X
                for x in range(X):
                    out_marg[j, x] += p1[base + x]
        else:
            for o in range(S // (X * ls)):
                for x in range(X):
                    base = (o * X + x) * ls
                    tot = out_marg[j, x]
                    for r in range(ls):
                        tot += p1[base + r]
                    out_marg[j, x] = tot


@njit(inline="always")
def _independent_update(marg, i, k, cands, cw, nc, zk, n_local, lstr, local_T, state_table,
                        act_table, exc_states, exc_T, O_kT, local, f, pred, p1, row,
                        out_marg, out_b):
    """Independent tracking of ``marg[i, k]`` (twin of :func:`decpomdp.beliefs.update_independent`).

    Returns True if the observation is impossible under the estimate.
    """
    S = p1.shape[0]
    n = n_local.shape[0]
    for y in range(S):
        f[y] = 0.0
        pred[y] = 0.0
    for ci in range(nc):
        a = cands[ci]
        wa = cw[ci]
        for j in range(n):  # local predicts b^j @ P^j[a^j], over the marginal's support
            aj = act_table[a, j]
            X = n_local[j]
            for y in range(X):
                local[j, y] = 0.0
            for x in range(X):
                bx = marg[i, k, j, x]
                if bx != 0.0:
                    for y in range(X):
                        local[j, y] += bx * local_T[j, aj, x, y]
        _expand(local, n, n_local, p1)  # their product
        for e in range(exc_states.shape[0]):
            xe = exc_states[e]
            mass = 1.0
            for j in range(n):
                mass *= marg[i, k, j, state_table[xe, j]]
            if mass > 0.0:  # the product's row for x_e, replaced by the exception row
                for j in range(n):
                    aj = act_table[a, j]
                    xj = state_table[xe, j]
                    for y in range(n_local[j]):
                        local[j, y] = local_T[j, aj, xj, y]
                _expand(local, n, n_local, row)
                for y in range(S):
                    p1[y] = (p1[y] - mass * row[y]) + mass * exc_T[e, a, y]
        for y in range(S):
            val = p1[y]
            if val < 0.0:
                val = 0.0
            pred[y] += wa * val
            f[y] += wa * val * O_kT[k, a, zk, y]
    impossible = _finish_into(f, pred, p1)
    _project(p1, n, n_local, lstr, out_marg)
    _expand(out_marg, n, n_local, out_b)
    return impossible


@njit(inline="always")
def _likelihood(a, s, y, zk, r, k, O_k, env_O, reward, obs_table):
    """``L_a(s, y)`` with reward conditioning: ``O_k[a, y, z^k]`` where ``r(a, s, y) = r``.

    Twin of the reward-conditioned likelihood of :mod:`decpomdp.beliefs`; with
    observation-dependent rewards, the mass of the joint observations that give
    agent ``k`` its ``z^k`` and the reward ``r``.
    """
    if reward.shape[3] == 1:
        if abs(reward[a, s, y, 0] - r) <= _TOL:
            return O_k[k, a, y, zk]
        return 0.0
    total = 0.0
    for z in range(env_O.shape[2]):
        if obs_table[z, k] == zk and abs(reward[a, s, y, z] - r) <= _TOL:
            total += env_O[a, y, z]
    return total


@njit(inline="always")
def _reward_update(b, i, k, supp, m, cands, cw, nc, zk, r, T_nnz, T_next, T_prob, env_O, O_k,
                   reward, obs_table, f, pred, out):
    """Joint tracking of ``b[i, k]`` conditioned on the shared reward too (SPEC 5, option).

    Twin of :func:`decpomdp.beliefs.update_joint` with ``reward_beliefs``.
    Returns True if the observation and reward are impossible under the estimate.
    The sum over next states ``y`` visits only those with ``T[a, s, y] != 0``, in
    increasing order (``T_nnz``, ``T_next``, ``T_prob``: ``inputs.sparse_rows``): the same
    terms in the same order as a loop over every ``y`` that skips the zeros.
    """
    S = f.shape[0]
    for y in range(S):
        f[y] = 0.0
        pred[y] = 0.0
    for ci in range(nc):
        a = cands[ci]
        wa = cw[ci]
        for j in range(m):
            s = supp[k, j]
            bs = b[i, k, s]
            for e in range(T_nnz[a, s]):
                y = T_next[a, s, e]
                pj = bs * T_prob[a, s, e]
                pred[y] += wa * pj
                f[y] += wa * pj * _likelihood(a, s, y, zk, r, k, O_k, env_O, reward, obs_table)
    return _finish_into(f, pred, out)


@njit(inline="always")
def _update_belief(b, marg, i, k, supp, m, own, zk, r, acc, model, params, sums, cands, cw,
                   local, f, pred, tmp, bj, margnew, bnew):
    """Agent ``k``'s belief update (SPEC 5) into ``bnew`` (and ``margnew``); True if impossible.

    The estimate of the others' actions comes from ``acc[k, 3] = b @ Q*``; then
    joint or independent tracking, each optionally conditioned on the reward
    (independent tracking then updates the product and projects it back).
    """
    per = model.act_table.shape[0] // model.n_actions[k]
    nc = _estimate_from(acc, k, own, model.members, per, model.act_table, model.n_actions,
                        model.strides, params.estimate, sums, cands, cw)
    if params.reward_beliefs:  # one inlined copy of _reward_update: into bj, then bnew
        imp = _reward_update(b, i, k, supp, m, cands, cw, nc, zk, r, model.T_nnz, model.T_next,
                             model.T_prob, model.env_O, model.O_k, model.reward, model.obs_table,
                             f, pred, bj)
        if params.independent:
            n = model.n_local.shape[0]
            _project(bj, n, model.n_local, model.lstr, margnew)
            _expand(margnew, n, model.n_local, bnew)
        else:
            for y in range(bj.shape[0]):
                bnew[y] = bj[y]
        return imp
    if params.independent:
        return _independent_update(marg, i, k, cands, cw, nc, zk, model.n_local, model.lstr,
                                   model.local_T, model.state_table, model.act_table,
                                   model.exc_states, model.exc_T, model.O_kT, local, f, pred,
                                   tmp, bj, margnew, bnew)
    return _joint_update(b, i, k, supp, m, cands, cw, nc, zk, model.env_T, model.O_kT, f, pred,
                         tmp, bnew)

