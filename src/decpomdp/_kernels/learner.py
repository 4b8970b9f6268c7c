"""Numba kernels of the learner and of policy evaluation (compiled twins).

Twins, tested equal: :mod:`decpomdp.learning.reference` (learning step),
:mod:`decpomdp.beliefs` (belief tracking), :mod:`decpomdp.evaluation.policies`
(``evaluate_reference``). The kernels are pure functions of arrays and
scalars: no objects, no Generators. Randomness comes in as pre-drawn uniforms
``U[trial, step, :] = (u_1 .. u_n, u_y, u_z)``.

Work is skipped where the belief is zero: every ``b @ M`` runs over the
support of ``b`` (``supp[:m]``), in state order, exactly as the reference
engine's :func:`~decpomdp.beliefs.belief_combination` does.

Status array ``status[trial] = (step, agent, code)``; ``step = -1`` while
healthy; code 1 ``theta`` (scores), 2 ``v`` (TD error), 3 ``w`` (phi . w).
A trial that fails stops; the caller raises.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["learn_block", "finish_lazy", "evaluate_block", "CODES"]

#: Status codes of non-finite quantities.
CODES = {1: "theta", 2: "v", 3: "w"}

_TOL = 1e-9  # == decpomdp.beliefs.REWARD_TOL


@njit(cache=True)
def _sample(p, n, u):
    """Inverse CDF: first ``i`` with ``u < p[0] + .. + p[i]``, else the last positive entry."""
    c = 0.0
    for i in range(n):
        c += p[i]
        if u < c:
            return i
    for i in range(n - 1, -1, -1):
        if p[i] > 0.0:
            return i
    return n - 1


@njit(cache=True)
def _support(b, supp):
    m = 0
    for s in range(b.shape[0]):
        if b[s] != 0.0:
            supp[m] = s
            m += 1
    return m


@njit(cache=True)
def _combine(b, supp, m, M, out):
    """``out = b @ M`` over ``b``'s support, in state order."""
    A = M.shape[1]
    for a in range(A):
        out[a] = 0.0
    for j in range(m):
        s = supp[j]
        bs = b[s]
        for a in range(A):
            out[a] += bs * M[s, a]


@njit(cache=True)
def _policy(b, supp, m, theta, members, n_own, u, p, pi, q):
    """Scores ``u``, ``p = softmax(u)``, ``pi_k`` and the subset softmaxes ``q``.

    ``members[c, :]`` lists the joint actions whose own component is ``c``;
    ``q[c, j]`` is the softmax of ``u`` over them, taken with the subset's own
    max (SPEC 4.4). With ``q`` in hand ``p[a] = pi_c q[c, j]`` costs no more
    exponentials (and ``pi`` is computed the same way for ``theta`` and
    ``theta_bar``, so equal parameters give bitwise equal policies).
    Returns False if the scores are not finite.
    """
    A = theta.shape[1]
    per = A // n_own
    _combine(b, supp, m, theta, u)
    top = u[0]
    for a in range(1, A):
        if u[a] > top:
            top = u[a]
    if not math.isfinite(top):
        return False
    Z = 0.0
    for c in range(n_own):
        mc = -np.inf
        for j in range(per):
            if u[members[c, j]] > mc:
                mc = u[members[c, j]]
        sc = 0.0
        for j in range(per):
            q[c, j] = math.exp(u[members[c, j]] - mc)
            sc += q[c, j]
        for j in range(per):
            q[c, j] /= sc
        pi[c] = sc * math.exp(mc - top)
        Z += pi[c]
    for c in range(n_own):
        pi[c] /= Z
        for j in range(per):
            p[members[c, j]] = pi[c] * q[c, j]
    return True


@njit(cache=True)
def _estimate(b, supp, m, agent, own, Q, act_table, n_actions, strides, estimate,
              bQ, sums, cands, cw):
    """Candidate joint actions and weights of SPEC 5; returns how many."""
    A = act_table.shape[0]
    n = act_table.shape[1]
    if estimate == 2:
        count = 0
        for a in range(A):
            if act_table[a, agent] == own:
                cands[count] = a
                count += 1
        for i in range(count):
            cw[i] = 1.0 / count
        return count
    if estimate == 0:  # only the completions of a^k are compared
        best = -1
        bestv = 0.0
        for a in range(A):
            if act_table[a, agent] == own:
                v = 0.0
                for j in range(m):
                    v += b[supp[j]] * Q[supp[j], a]
                if best < 0 or v > bestv:
                    best = a
                    bestv = v
        cands[0] = best
    else:
        _combine(b, supp, m, Q, bQ)
        joint = 0
        for j in range(n):
            if j == agent:
                joint += own * strides[j]
                continue
            for c in range(n_actions[j]):
                sums[c] = 0.0
            for a in range(A):
                sums[act_table[a, j]] += bQ[a]
            bestc = 0
            for c in range(1, n_actions[j]):
                if sums[c] > sums[bestc]:
                    bestc = c
            joint += bestc * strides[j]
        cands[0] = joint
    cw[0] = 1.0
    return 1


@njit(cache=True)
def _likelihood_reward(a, s, y, zk, r, agent, O_k, env_O, reward, obs_table):
    """``L_a(s, y)`` with reward conditioning (see :mod:`decpomdp.beliefs`)."""
    if reward.shape[3] == 1:
        if abs(reward[a, s, y, 0] - r) <= _TOL:
            return O_k[agent, a, y, zk]
        return 0.0
    total = 0.0
    for z in range(env_O.shape[2]):
        if obs_table[z, agent] == zk and abs(reward[a, s, y, z] - r) <= _TOL:
            total += env_O[a, y, z]
    return total


@njit(cache=True)
def _finish(f, pred, out):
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


@njit(cache=True)
def _update_joint(b, supp, m, cands, cw, nc, agent, zk, r, reward_beliefs,
                  env_T, env_O, O_k, reward, obs_table, f, pred, acc, out):
    """Joint tracking (twin of :func:`decpomdp.beliefs.update_joint`). Returns impossible."""
    S = b.shape[0]
    for y in range(S):
        f[y] = 0.0
        pred[y] = 0.0
    for i in range(nc):
        a = cands[i]
        wa = cw[i]
        if reward_beliefs:
            for j in range(m):
                s = supp[j]
                for y in range(S):
                    t = env_T[a, s, y]
                    if t != 0.0:
                        pj = b[s] * t
                        pred[y] += wa * pj
                        f[y] += wa * pj * _likelihood_reward(
                            a, s, y, zk, r, agent, O_k, env_O, reward, obs_table)
        else:
            for y in range(S):
                acc[y] = 0.0
            for j in range(m):  # predict: Σ_s b[s] T[a, s, y]
                s = supp[j]
                bs = b[s]
                for y in range(S):
                    acc[y] += bs * env_T[a, s, y]
            for y in range(S):  # correct with O_k[a, y, z^k]
                pred[y] += wa * acc[y]
                f[y] += wa * acc[y] * O_k[agent, a, y, zk]
    return _finish(f, pred, out)


@njit(cache=True)
def _product(marg, state_table, n, out):
    S = state_table.shape[0]
    for y in range(S):
        v = 1.0
        for j in range(n):
            v *= marg[j, state_table[y, j]]
        out[y] = v


@njit(cache=True)
def _update_independent(marg, cands, cw, nc, agent, zk, n_local, local_T, state_table,
                        act_table, exc_states, exc_T, O_k, local, f, pred, p1, out_marg, out_b):
    """Independent tracking without reward conditioning (twin of ``update_independent``)."""
    S = state_table.shape[0]
    n = state_table.shape[1]
    for y in range(S):
        f[y] = 0.0
        pred[y] = 0.0
    for i in range(nc):
        a = cands[i]
        wa = cw[i]
        # local predicts b^j @ P^j[a^j], over the marginal's support
        for j in range(n):
            P = local_T[j, act_table[a, j]]
            X = n_local[j]
            mj = marg[j]
            lj = local[j]
            for y in range(X):
                lj[y] = 0.0
            for x in range(X):
                bx = mj[x]
                if bx != 0.0:
                    for y in range(X):
                        lj[y] += bx * P[x, y]
        _product(local, state_table, n, p1)
        for e in range(exc_states.shape[0]):
            xe = exc_states[e]
            mass = 1.0
            for j in range(n):
                mass *= marg[j, state_table[xe, j]]
            if mass > 0.0:
                # the product's row for x_e, replaced by the exception row
                for j in range(n):
                    P = local_T[j, act_table[a, j]]
                    xj = state_table[xe, j]
                    for y in range(n_local[j]):
                        local[j, y] = P[xj, y]
                row = out_b  # scratch
                _product(local, state_table, n, row)
                ex = exc_T[e, a]
                for y in range(S):
                    p1[y] -= mass * row[y]
                for y in range(S):
                    p1[y] += mass * ex[y]
        Ok = O_k[agent, a]
        for y in range(S):
            v = p1[y]
            if v < 0.0:
                v = 0.0
            pred[y] += wa * v
            f[y] += wa * v * Ok[y, zk]
    impossible = _finish(f, pred, p1)
    for j in range(n):
        for x in range(out_marg.shape[1]):
            out_marg[j, x] = 0.0
    for y in range(S):
        v = p1[y]
        for j in range(n):
            out_marg[j, state_table[y, j]] += v
    _product(out_marg, state_table, n, out_b)
    return impossible


@njit(cache=True)
def _track(k, bk, margk, supp_k, m_k, own, zk, r, independent, reward_beliefs, estimate,
           act_table, n_actions, strides, Q, env_T, env_O, O_k, reward, obs_table,
           n_local, local_T, state_table, exc_states, exc_T,
           bQ, sums, cands, cw, local, f, pred, acc, bj, out_marg, out_b):
    """Estimate the others' actions, then update (SPEC 5). Returns True if impossible."""
    nc = _estimate(bk, supp_k, m_k, k, own, Q, act_table, n_actions, strides, estimate,
                   bQ, sums, cands, cw)
    if not independent:
        return _update_joint(bk, supp_k, m_k, cands, cw, nc, k, zk, r, reward_beliefs,
                             env_T, env_O, O_k, reward, obs_table, f, pred, acc, out_b)
    if not reward_beliefs:
        return _update_independent(margk, cands, cw, nc, k, zk, n_local, local_T, state_table,
                                   act_table, exc_states, exc_T, O_k, local, f, pred, acc,
                                   out_marg, out_b)
    imp = _update_joint(bk, supp_k, m_k, cands, cw, nc, k, zk, r, True,
                        env_T, env_O, O_k, reward, obs_table, f, pred, acc, bj)
    n = state_table.shape[1]
    for j in range(n):
        for x in range(out_marg.shape[1]):
            out_marg[j, x] = 0.0
    for y in range(bj.shape[0]):
        for j in range(n):
            out_marg[j, state_table[y, j]] += bj[y]
    _product(out_marg, state_table, n, out_b)
    return imp


@njit(cache=True)
def _environment(a, s, u_y, u_z, env_T, env_O, reward):
    S = env_T.shape[2]
    y = _sample(env_T[a, s], S, u_y)
    z = _sample(env_O[a, y], env_O.shape[2], u_z)
    r = reward[a, s, y, z if reward.shape[3] > 1 else 0]
    return y, z, r


@njit(cache=True)
def _sync(s, t, theta, tbar, w, last, cl, dl, c_t, d_t, natural):
    """Bring row ``s`` of the lazily updated ``theta`` and ``theta_bar`` up to step ``t >= 1``.

    The natural actor adds ``alpha_tau w`` to every row at every step, but ``w[s]``
    only changes while ``s`` is in the belief's support, when the row is synced
    first. With ``C_t = Σ_{tau < t} alpha_tau`` and ``D_t = Σ_{tau=1..t} C_tau``, a
    row last synced at ``L`` has ``theta_t = theta_L + (C_t - C_L) w``, and the
    running mean ``theta_bar_t = (theta_1 + .. + theta_t) / t`` is
    ``theta_bar_L + ((t - L) (theta_L - theta_bar_L) + (D_t - D_L - (t - L) C_L) w) / t``
    (so a row that never moves keeps ``theta_bar = theta`` exactly, as the
    reference's running update does). Vanilla steps change only the support's
    rows, so between syncs a row is constant.
    """
    L = last[s]
    if L == t:
        return
    dt = t - L
    A = theta.shape[1]
    inv_t = 1.0 / t
    if natural:
        cw = c_t - cl[s]
        dw = (d_t - dl[s]) - dt * cl[s]
        for a in range(A):
            tbar[s, a] += (dt * (theta[s, a] - tbar[s, a]) + dw * w[s, a]) * inv_t
            theta[s, a] += cw * w[s, a]
    else:
        for a in range(A):
            tbar[s, a] += dt * (theta[s, a] - tbar[s, a]) * inv_t
    last[s] = t
    cl[s] = c_t
    dl[s] = d_t


@njit(parallel=True, cache=True)
def finish_lazy(t, theta, tbar, w, last, cl, dl, cacc, dacc, natural):
    """Sync every row to step ``t`` (the end of learning): ``theta``, ``tbar`` become exact."""
    K, n, S, A = theta.shape
    if t == 0:
        return
    for i in prange(K):
        for k in range(n):
            for s in range(S):
                _sync(s, t, theta[i, k], tbar[i, k], w[i, k], last[i, k], cl[i, k], dl[i, k],
                      cacc[i, k], dacc[i, k], natural)


@njit(parallel=True, cache=True)
def learn_block(t0, U, state, theta, tbar, last, cl, dl, cacc, dacc, v, w, b, marg, wins,
                losses, impossible, rewards, status,
                act_table, members, obs_table, n_actions, strides, Q, env_T, env_O, reward,
                O_k,
                n_local, local_T, state_table, exc_states, exc_T,
                gamma, independent, estimate, reward_beliefs, actor, step_rule, decaying,
                const_feature, beta0, alpha_win, alpha_lose, schedule_scale, schedule_power):
    """Run steps ``t0 .. t0 + B - 1`` of every trial (twin of ``reference.learning_step``).

    Parameters
    ----------
    U : (K, B, n + 2) uniforms. state : (K,) int64 environment states.
    theta, tbar, w : (K, n, S, A) (``tbar``: theta_bar); v : (K, n, F); b : (K, n, S);
    last, cl, dl : (K, n, S) and cacc, dacc : (K, n): the lazy actor (see :func:`_sync`);
    marg : (K, n, n, Xmax); wins, losses, impossible : (K, n) int64;
    rewards : (K, B) float64 out; status : (K, 3) int64 in/out.
    The rest: :class:`~decpomdp.learning.arrays.LearnerArrays` fields and config scalars.
    """
    K, B = U.shape[0], U.shape[1]
    n = act_table.shape[1]
    per = members.shape[2]
    A = act_table.shape[0]
    S = Q.shape[0]
    nmax = 0
    for k in range(n):
        nmax = max(nmax, n_actions[k])
    X = marg.shape[3]
    for i in prange(K):
        if status[i, 0] >= 0:
            continue
        supp = np.empty((n, S), dtype=np.int64)
        msupp = np.empty(n, dtype=np.int64)
        supp2 = np.empty(S, dtype=np.int64)
        u = np.empty(A)
        p = np.empty((n, A))
        pi = np.empty((n, nmax))
        q = np.empty((n, nmax, per))
        pbar = np.empty(A)
        pibar = np.empty(nmax)
        qbar = np.empty((nmax, per))
        bQ = np.empty(A)
        sums = np.empty(nmax)
        cands = np.empty(A, dtype=np.int64)
        cw = np.empty(A)
        f = np.empty(S)
        pred = np.empty(S)
        acc = np.empty(S)
        bj = np.empty(S)
        bnew = np.empty(S)
        local = np.empty((n, X))
        margnew = np.empty((n, X))
        d = np.empty(A)
        bw = np.empty(A)
        A_hat = np.empty(nmax)
        acts = np.empty(n, dtype=np.int64)
        for k in range(n):
            msupp[k] = _support(b[i, k], supp[k])
        failed = False
        for t in range(B):
            tg = t0 + t
            g = 1.0
            if decaying:
                g = (1.0 + tg / schedule_scale) ** (-schedule_power)
            beta = beta0 * g
            # 1. policy (eq. 6) and each agent's action; rows of theta brought up to date
            for k in range(n):
                for j in range(msupp[k]):
                    _sync(supp[k, j], tg, theta[i, k], tbar[i, k], w[i, k], last[i, k],
                          cl[i, k], dl[i, k], cacc[i, k], dacc[i, k], actor == 0)
                if not _policy(b[i, k], supp[k], msupp[k], theta[i, k], members[k],
                               n_actions[k], u, p[k], pi[k], q[k]):
                    status[i, 0], status[i, 1], status[i, 2] = tg, k, 1
                    failed = True
                    break
                acts[k] = _sample(pi[k], n_actions[k], U[i, t, k])
            if failed:
                break
            a = 0
            for k in range(n):
                a += acts[k] * strides[k]
            # 2. environment
            s = state[i]
            y, z, r = _environment(a, s, U[i, t, n], U[i, t, n + 1], env_T, env_O, reward)
            rewards[i, t] = r
            for k in range(n):
                bk = b[i, k]
                vk = v[i, k]
                wk = w[i, k]
                thk = theta[i, k]
                c = acts[k]
                # 3. belief update (SPEC 5)
                if independent and not reward_beliefs:  # the common case, without _track's call
                    nc = _estimate(bk, supp[k], msupp[k], k, c, Q, act_table, n_actions,
                                   strides, estimate, bQ, sums, cands, cw)
                    imp = _update_independent(marg[i, k], cands, cw, nc, k, obs_table[z, k],
                                              n_local, local_T, state_table, act_table,
                                              exc_states, exc_T, O_k, local, f, pred, acc,
                                              margnew, bnew)
                else:
                    imp = _track(k, bk, marg[i, k], supp[k], msupp[k], c, obs_table[z, k], r,
                                 independent, reward_beliefs, estimate, act_table, n_actions,
                                 strides, Q, env_T, env_O, O_k, reward, obs_table, n_local,
                                 local_T, state_table, exc_states, exc_T, bQ, sums, cands, cw,
                                 local, f, pred, acc, bj, margnew, bnew)
                if imp:
                    impossible[i, k] += 1
                m2 = _support(bnew, supp2)
                # 5. critic: delta = r + gamma xi(b').v - xi(b).v
                xv = 0.0
                for j in range(msupp[k]):
                    xv += bk[supp[k, j]] * vk[supp[k, j]]
                xv2 = 0.0
                for j in range(m2):
                    xv2 += bnew[supp2[j]] * vk[supp2[j]]
                if const_feature:
                    xv += vk[S]
                    xv2 += vk[S]
                delta = r + gamma * xv2 - xv
                if not math.isfinite(delta):
                    status[i, 0], status[i, 1], status[i, 2] = tg, k, 2
                    failed = True
                    break
                # 4. compatible features phi = outer(b, q - p): only d = q - p is stored
                for aa in range(A):
                    d[aa] = -p[k, aa]
                for j in range(A // n_actions[k]):
                    d[members[k, c, j]] += q[k, c, j]
                # phi . w = d . (b @ w), and b @ w is needed again after the w update
                _combine(bk, supp[k], msupp[k], wk, bw)
                phiw = 0.0
                for aa in range(A):
                    phiw += d[aa] * bw[aa]
                if not math.isfinite(phiw):
                    status[i, 0], status[i, 1], status[i, 2] = tg, k, 3
                    failed = True
                    break
                bd = beta * delta
                for j in range(msupp[k]):
                    vk[supp[k, j]] += bd * bk[supp[k, j]]
                if const_feature:
                    vk[S] += bd
                coef = beta * (delta - phiw)
                bb = 0.0
                for j in range(msupp[k]):
                    sj = supp[k, j]
                    bs = bk[sj]
                    bb += bs * bs
                    for aa in range(A):
                        wk[sj, aa] += coef * (bs * d[aa])
                # 6. WoLF: A_hat(b, c) = phi_c . w with the new w:
                # b @ w_new = b @ w + coef |b|^2 d
                for aa in range(A):
                    bw[aa] += coef * bb * d[aa]
                pbw = 0.0
                for aa in range(A):
                    pbw += p[k, aa] * bw[aa]
                for cc in range(n_actions[k]):
                    tot = 0.0
                    for j in range(A // n_actions[k]):
                        tot += q[k, cc, j] * bw[members[k, cc, j]]
                    A_hat[cc] = tot - pbw
                _policy(bk, supp[k], msupp[k], tbar[i, k], members[k], n_actions[k], u, pbar,
                        pibar, qbar)
                D = 0.0
                for cc in range(n_actions[k]):
                    D += (pi[k, cc] - pibar[cc]) * A_hat[cc]
                win = D > 0.0
                if win:
                    wins[i, k] += 1
                else:
                    losses[i, k] += 1
                if step_rule == 0:
                    alpha = alpha_win if win else alpha_lose
                elif step_rule == 1:
                    alpha = alpha_win
                else:
                    alpha = alpha_lose
                alpha *= g
                # 7. actor, lazily: natural steps only advance the cumulative step size
                # (rows catch up in _sync); vanilla steps touch the support's rows
                cacc[i, k] += alpha
                dacc[i, k] += cacc[i, k]
                if actor != 0:
                    ad = alpha * delta
                    for j in range(msupp[k]):
                        sj = supp[k, j]
                        bs = bk[sj]
                        for aa in range(A):
                            thk[sj, aa] += ad * (bs * d[aa])
                            tbar[i, k, sj, aa] += (thk[sj, aa] - tbar[i, k, sj, aa]) / (tg + 1)
                        last[i, k, sj] = tg + 1
                # b_{t+1} becomes the agent's belief
                for ss in range(S):
                    bk[ss] = bnew[ss]
                if independent:
                    for j in range(n):
                        for x in range(X):
                            marg[i, k, j, x] = margnew[j, x]
                msupp[k] = m2
                for j in range(m2):
                    supp[k, j] = supp2[j]
            if failed:
                break
            state[i] = y


@njit(parallel=True, cache=True)
def evaluate_block(U, theta, b_start, marg_start, b0, greedy, gamma, scores,
                   act_table, members, obs_table, n_actions, strides, Q, env_T, env_O, reward, O_k,
                   n_local, local_T, state_table, exc_states, exc_T,
                   independent, estimate, reward_beliefs):
    """Test runs of frozen policies (SPEC 6); twin of ``evaluation.policies.evaluate_reference``.

    Parameters
    ----------
    U : (K, E, 1 + steps * (n + 2)) uniforms: the start state, then one row per step.
    theta : (K, n, S, A). b_start : (S,), marg_start : (n, Xmax): the restarted beliefs.
    scores : (K, E) out: ``Σ_t gamma^t r_t``.
    """
    K, E = U.shape[0], U.shape[1]
    n = act_table.shape[1]
    A = act_table.shape[0]
    S = Q.shape[0]
    m_draw = n + 2
    steps = (U.shape[2] - 1) // m_draw
    nmax = 0
    for k in range(n):
        nmax = max(nmax, n_actions[k])
    X = marg_start.shape[1]
    for job in prange(K * E):
        i = job // E
        e = job - i * E
        b = np.empty((n, S))
        marg = np.empty((n, n, X))
        supp = np.empty((n, S), dtype=np.int64)
        msupp = np.empty(n, dtype=np.int64)
        u = np.empty(A)
        p = np.empty(A)
        pi = np.empty(nmax)
        qbuf = np.empty((nmax, A))
        bQ = np.empty(A)
        sums = np.empty(nmax)
        cands = np.empty(A, dtype=np.int64)
        cw = np.empty(A)
        f = np.empty(S)
        pred = np.empty(S)
        acc = np.empty(S)
        bj = np.empty(S)
        bnew = np.empty(S)
        local = np.empty((n, X))
        margnew = np.empty((n, X))
        acts = np.empty(n, dtype=np.int64)
        for k in range(n):
            for ss in range(S):
                b[k, ss] = b_start[ss]
            for j in range(n):
                for x in range(X):
                    marg[k, j, x] = marg_start[j, x]
            msupp[k] = _support(b[k], supp[k])
        s = _sample(b0, S, U[i, e, 0])
        score = 0.0
        disc = 1.0
        for t in range(steps):
            base = 1 + t * m_draw
            for k in range(n):
                _policy(b[k], supp[k], msupp[k], theta[i, k], members[k], n_actions[k],
                        u, p, pi, qbuf)
                if greedy:
                    best = 0
                    for c in range(1, n_actions[k]):
                        if pi[c] > pi[best]:
                            best = c
                    acts[k] = best
                else:
                    acts[k] = _sample(pi, n_actions[k], U[i, e, base + k])
            a = 0
            for k in range(n):
                a += acts[k] * strides[k]
            y, z, r = _environment(a, s, U[i, e, base + n], U[i, e, base + n + 1],
                                   env_T, env_O, reward)
            score += disc * r
            disc *= gamma
            for k in range(n):
                _track(k, b[k], marg[k], supp[k], msupp[k], acts[k], obs_table[z, k], r,
                       independent, reward_beliefs, estimate, act_table, n_actions, strides, Q,
                       env_T, env_O, O_k, reward, obs_table, n_local, local_T, state_table,
                       exc_states, exc_T, bQ, sums, cands, cw, local, f, pred, acc, bj,
                       margnew, bnew)
                for ss in range(S):
                    b[k, ss] = bnew[ss]
                if independent:
                    for j in range(n):
                        for x in range(X):
                            marg[k, j, x] = margnew[j, x]
                msupp[k] = _support(b[k], supp[k])
            s = y
        scores[i, e] = score
