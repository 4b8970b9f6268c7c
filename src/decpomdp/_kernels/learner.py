"""Numba kernels of the learner and of policy evaluation (compiled twins).

Twins, tested equal: :mod:`decpomdp.learning.reference` (learning step),
:mod:`decpomdp.beliefs` (belief tracking), :mod:`decpomdp.evaluation.policies`
(``evaluate_reference``). The kernels are pure functions of arrays and
scalars: no objects, no Generators. Randomness comes in as pre-drawn uniforms
``U[trial, step, :] = (u_1 .. u_n, u_y, u_z)``.

Work is skipped where the belief is zero: every ``b @ M`` runs over the
support of ``b`` (``supp[:m]``), in state order, exactly as the reference
engine's :func:`~decpomdp.beliefs.belief_combination` does.

Inputs are typed records (:mod:`decpomdp._kernels.inputs`): the model's
arrays (``ModelArrays``), the config's scalars (``LearnerParams``, discrete
options as IntEnum codes) and the trials' state (``TrialArrays``). Every
helper is inlined into the two kernels (``inline="always"``) and indexes the
full arrays with scalar indices instead of taking views: a view of a shared
array, or an array passed to a function that is not inlined, costs an atomic
reference-count increment and decrement (NRT) that two threads then fight over.
The kernels are compiled with :class:`~decpomdp._kernels.threads.Pipeline`,
whose copy propagation also removes the increments that inlining itself adds,
and run on threads over disjoint ranges of trials (:mod:`decpomdp._kernels.threads`).
The environment step is the one simulator's twin (:mod:`decpomdp._kernels.simulate`).

Status array ``status[trial] = (step, agent, code)``; ``step = -1`` while
healthy; code 1 ``theta`` (scores), 2 ``v`` (TD error), 3 ``w`` (phi . w).
A trial that fails stops; the caller raises.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from decpomdp._kernels.inputs import Actor, Estimate, StepRule, ValueFeatures
from decpomdp._kernels.simulate import env_step, sample_row
from decpomdp._kernels.threads import Pipeline, run_chunks

__all__ = ["learn_block", "finish_lazy", "evaluate_block", "CODES"]

#: Status codes of non-finite quantities.
CODES = {1: "theta", 2: "v", 3: "w"}

_TOL = 1e-9  # == decpomdp.beliefs.REWARD_TOL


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


@njit(cache=True)
def finish_lazy(t, theta, tbar, w, last, cl, dl, cacc, dacc, natural):
    """Sync every row to step ``t`` (the end of learning): ``theta``, ``tbar`` become exact."""
    K, n, S, A = theta.shape
    if t == 0:
        return
    for i in range(K):
        for k in range(n):
            for s in range(S):
                _sync(s, t, theta[i, k], tbar[i, k], w[i, k], last[i, k], cl[i, k], dl[i, k],
                      cacc[i, k], dacc[i, k], natural)

@njit(inline="always")
def _support_row(x, supp, k):
    """``supp[k, :m]`` = the non-zero entries of ``x`` in order; returns ``m`` (no branches)."""
    m = 0
    for s in range(x.shape[0]):
        supp[k, m] = s
        m += x[s] != 0.0
    return m


@njit(inline="always")
def _softmax(u, k, r, members, n_own, per, q, pi, p, full):
    """Agent ``k``'s policy from the scores ``u[k, r]`` (eq. 6): ``pi[k]``; ``full``: ``q``, ``p``.

    Twin of :func:`decpomdp.learning.reference.policy`: ``q[k, c, j]`` is the
    softmax of the scores over ``members[k, c]`` (the joint actions whose own
    component is ``c``), taken with the subset's own max (SPEC 4.4);
    ``pi[k, c] = Σ_j exp(u_j - top)`` over the subset and ``p[a] = pi_c q[c, j]``,
    so no further exponentials are needed. ``exp(0.0) = 1.0`` is not called
    (glibc's ``exp`` returns exactly 1 there). Without
    ``full`` (the policy of ``theta_bar``, of which only ``pi`` is used) ``q``
    holds the subset's unnormalised exponentials and ``p`` is not written.
    Returns False if the scores are not finite.
    """
    A = u.shape[2]
    top = u[k, r, 0]
    for a in range(1, A):
        if u[k, r, a] > top:
            top = u[k, r, a]
    if not math.isfinite(top):
        return False
    Z = 0.0
    for c in range(n_own):
        mc = -np.inf
        for j in range(per):
            x = u[k, r, members[k, c, j]]
            if x > mc:
                mc = x
        sc = 0.0
        for j in range(per):
            x = u[k, r, members[k, c, j]] - mc
            e = 1.0 if x == 0.0 else math.exp(x)
            q[k, c, j] = e
            sc += e
        if full:
            for j in range(per):
                q[k, c, j] /= sc
        x = mc - top
        pc = sc if x == 0.0 else sc * math.exp(x)
        pi[k, c] = pc
        Z += pc
    for c in range(n_own):
        pi[k, c] /= Z
    if full:
        for c in range(n_own):
            for j in range(per):
                p[k, members[k, c, j]] = pi[k, c] * q[k, c, j]
    return True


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


@njit(inline="always")
def _extra_features(code, G, bv, mv, S, n, n_local, independent, fidx, fval, row):
    """The critic features after ``b`` in ``xi(b)``, sparse: ``fidx[row, :m]``, ``fval[row, :m]``.

    Twin of :func:`decpomdp.learning.reference.value_features` (the non-zero entries of its
    vector past ``b``, indices into ``v``): ``bv (S,)`` the belief, ``mv (n, Xmax)`` its
    marginals (independent tracking). ``code`` is ``ValueFeatures.QUADRATIC`` (products of
    the entries over the support: ``b ⊗ b``'s upper triangle, or each marginal's and, with
    three agents or more, each pair's) or ``ValueFeatures.HAT`` (``G`` hat values per entry,
    at most two non-zero). Returns ``m``.
    """
    m = 0
    base = S
    parts = n if independent else 1
    if code == ValueFeatures.HAT:
        for j in range(parts):
            size = n_local[j] if independent else S
            for x in range(size):
                y = mv[j, x] if independent else bv[x]
                y = min(max(y, 0.0), 1.0)
                pos = y * (G - 1)
                g = min(int(math.floor(pos)), G - 2)
                frac = pos - g
                lo = 1.0 - frac
                if lo != 0.0:
                    fidx[row, m] = base + x * G + g
                    fval[row, m] = lo
                    m += 1
                if frac != 0.0:
                    fidx[row, m] = base + x * G + g + 1
                    fval[row, m] = frac
                    m += 1
            base += size * G
        return m
    for j in range(parts):
        size = n_local[j] if independent else S
        for x1 in range(size):
            y1 = mv[j, x1] if independent else bv[x1]
            if y1 != 0.0:
                # row x1 of the upper triangle starts at x1 size - x1 (x1 - 1) / 2
                off = base + x1 * size - (x1 * (x1 - 1)) // 2 - x1
                for x2 in range(x1, size):
                    y2 = mv[j, x2] if independent else bv[x2]
                    if y2 != 0.0:
                        fidx[row, m] = off + x2
                        fval[row, m] = y1 * y2
                        m += 1
        base += size * (size + 1) // 2
    if independent and n >= 3:
        for j in range(n):
            for l2 in range(j + 1, n):
                for x1 in range(n_local[j]):
                    y1 = mv[j, x1]
                    if y1 != 0.0:
                        for x2 in range(n_local[l2]):
                            y2 = mv[l2, x2]
                            if y2 != 0.0:
                                fidx[row, m] = base + x1 * n_local[l2] + x2
                                fval[row, m] = y1 * y2
                                m += 1
                base += n_local[j] * n_local[l2]
    return m


def learn_block(t0, U, trial, rewards, model, params):
    """Run steps ``t0 .. t0 + B - 1`` of every trial (twin of ``reference.learning_step``).

    The trials are shared among ``numba.get_num_threads()`` threads
    (:func:`~decpomdp._kernels.threads.run_chunks`); the arguments are those of
    :func:`_learn_trials`.
    """
    run_chunks(_learn_trials, U.shape[0], t0, U, trial, rewards, model, params)


def evaluate_block(U, theta, b_start, marg_start, b0, greedy, scores, model, params):
    """Test runs of frozen policies (SPEC 6) on threads; arguments as :func:`_evaluate_runs`."""
    run_chunks(_evaluate_runs, U.shape[0] * U.shape[1], U, theta, b_start, marg_start, b0,
               greedy, scores, model, params)


@njit(nogil=True, cache=True, error_model="numpy", pipeline_class=Pipeline)
def _learn_trials(lo, hi, t0, U, trial, rewards, model, params):
    """Steps ``t0 .. t0 + B - 1`` of trials ``lo .. hi - 1`` (twin of ``reference.learning_step``).

    Parameters
    ----------
    lo, hi : the trials to run. t0 : the first step's index. U : (K, B, n + 2) uniforms.
    trial : :class:`~decpomdp._kernels.inputs.TrialArrays`, updated in place.
    rewards : (K, B) float64 out: the shared reward of each step.
    model : :class:`~decpomdp._kernels.inputs.ModelArrays`.
    params : :class:`~decpomdp._kernels.inputs.LearnerParams`.

    A trial's ``theta``, ``theta_bar`` and ``w`` are copied for the block into one
    local array ``par[k, s] = (theta[s], theta_bar[s], w[s])``, and the sums over
    the support into ``acc[k] = (b @ theta, b @ theta_bar, b @ w, b @ Q*)``: two
    arrays the vectoriser checks against each other, instead of seven. Per step
    and agent, one pass over the support's rows brings ``theta`` and ``theta_bar``
    up to date (:func:`_sync`) and forms the four sums (each in state order, as
    the reference does); a second pass updates ``w``.
    """
    state, theta, tbar, last = trial.state, trial.theta, trial.tbar, trial.last
    cl, dl, cacc, dacc = trial.cl, trial.dl, trial.cacc, trial.dacc
    v, w, b, marg = trial.v, trial.w, trial.b, trial.marg
    wins, losses, impossible = trial.wins, trial.losses, trial.impossible
    status, nonfinite = trial.status, trial.nonfinite
    act_table, members, obs_table = model.act_table, model.members, model.obs_table
    n_actions, strides, Q = model.n_actions, model.strides, model.Q
    env_T, env_O, reward = model.env_T, model.env_O, model.reward
    gamma, beta0, decaying = params.gamma, params.beta, params.decaying
    const_feature, step_rule = params.const_feature, params.step_rule
    alpha_win, alpha_lose = params.alpha_win, params.alpha_lose
    schedule_scale, schedule_power = params.schedule_scale, params.schedule_power
    independent = params.independent
    B = U.shape[1]
    n = act_table.shape[1]
    A = act_table.shape[0]
    S = Q.shape[0]
    nmax = 0
    for k in range(n):
        nmax = max(nmax, n_actions[k])
    pmax = members.shape[2]
    X = marg.shape[3]
    natural = params.actor == Actor.NATURAL
    need_bQ = params.estimate != Estimate.UNIFORM
    fcode, G = params.value_features, params.hat_knots
    extra = fcode == ValueFeatures.QUADRATIC or fcode == ValueFeatures.HAT
    n_local = model.n_local
    NE = params.n_extra if extra else 0
    eta = params.entropy_bonus
    for i in range(lo, hi):
        if status[i, 0] >= 0:
            continue
        par = np.empty((n, S, 3, A))
        for k in range(n):
            for s in range(S):
                for a in range(A):
                    par[k, s, 0, a] = theta[i, k, s, a]
                    par[k, s, 1, a] = tbar[i, k, s, a]
                    par[k, s, 2, a] = w[i, k, s, a]
        acc = np.zeros((n, 4, A))
        supp = np.empty((n, S), dtype=np.uint64)  # unsigned: indexing without wraparound
        msupp = np.empty(n, dtype=np.int64)
        supp2 = np.empty((1, S), dtype=np.uint64)
        p = np.empty((n, A))
        pi = np.empty((n, nmax))
        q = np.empty((n, nmax, pmax))
        pibar = np.zeros((n, nmax))
        qbar = np.empty((n, nmax, pmax))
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
        d = np.empty(A)
        A_hat = np.empty(nmax)
        acts = np.empty(n, dtype=np.int64)
        for k in range(n):
            m = 0
            for s in range(S):
                if b[i, k, s] != 0.0:
                    supp[k, m] = s
                    m += 1
            msupp[k] = m
        # the extra critic features (quadratic, hat) of each agent's belief, row n: of b'
        fidx = np.empty((n + 1, NE), dtype=np.int64)
        fval = np.empty((n + 1, NE))
        nfx = np.zeros(n + 1, dtype=np.int64)
        if extra:
            bcur = np.empty(S)
            mcur = np.empty((n, X))
            for k in range(n):
                for s in range(S):
                    bcur[s] = b[i, k, s]
                for j in range(n):
                    for x in range(X):
                        mcur[j, x] = marg[i, k, j, x]
                nfx[k] = _extra_features(fcode, G, bcur, mcur, S, n, n_local, independent,
                                         fidx, fval, k)
        failed = False
        for t in range(B):
            tg = t0 + t
            g = 1.0
            if decaying:
                g = (1.0 + tg / schedule_scale) ** (-schedule_power)
            beta = beta0 * g
            # 1. policy (eq. 6) and each agent's action; rows of theta brought up to date
            for k in range(n):
                n_own = n_actions[k]
                per = A // n_own
                for r in range(4):
                    for a in range(A):
                        acc[k, r, a] = 0.0
                c_t = cacc[i, k]
                d_t = dacc[i, k]
                for j in range(msupp[k]):
                    s = supp[k, j]
                    bs = b[i, k, s]
                    L = last[i, k, s]
                    if L != tg:
                        dt = tg - L
                        inv_t = 1.0 / tg
                        if natural:  # _sync(s, tg, ...), fused with the sums
                            cwt = c_t - cl[i, k, s]
                            dwt = (d_t - dl[i, k, s]) - dt * cl[i, k, s]
                            for a in range(A):
                                th = par[k, s, 0, a]
                                tb = par[k, s, 1, a]
                                ww = par[k, s, 2, a]
                                tb += (dt * (th - tb) + dwt * ww) * inv_t
                                th += cwt * ww
                                par[k, s, 0, a] = th
                                par[k, s, 1, a] = tb
                                acc[k, 0, a] += bs * th
                                acc[k, 1, a] += bs * tb
                                acc[k, 2, a] += bs * ww
                        else:
                            for a in range(A):
                                par[k, s, 1, a] += dt * (par[k, s, 0, a]
                                                         - par[k, s, 1, a]) * inv_t
                        last[i, k, s] = tg
                        cl[i, k, s] = c_t
                        dl[i, k, s] = d_t
                    if L == tg or not natural:
                        for a in range(A):
                            acc[k, 0, a] += bs * par[k, s, 0, a]
                            acc[k, 1, a] += bs * par[k, s, 1, a]
                            acc[k, 2, a] += bs * par[k, s, 2, a]
                    if need_bQ:
                        for a in range(A):
                            acc[k, 3, a] += bs * Q[s, a]
                if not _softmax(acc, k, 0, members, n_own, per, q, pi, p, True):
                    status[i, 0], status[i, 1], status[i, 2] = tg, k, 1
                    failed = True
                    break
                # theta_bar's policy (step 6); not finite: pibar keeps its last value
                _softmax(acc, k, 1, members, n_own, per, qbar, pibar, p, False)
                acts[k] = sample_row(pi, k, n_own, U[i, t, k])
            if failed:
                break
            a_joint = 0
            for k in range(n):
                a_joint += acts[k] * strides[k]
            # 2. environment (the one simulator's twin)
            y, z, r = env_step(env_T, env_O, reward, state[i], a_joint, U[i, t, n],
                               U[i, t, n + 1])
            rewards[i, t] = r
            for k in range(n):
                c = acts[k]
                n_own = n_actions[k]
                per = A // n_own
                zk = obs_table[z, k]
                m = msupp[k]
                # 3. belief update (SPEC 5)
                imp = _update_belief(b, marg, i, k, supp, m, c, zk, r, acc, model, params, sums,
                                     cands, cw, local, f, pred, tmp, bj, margnew, bnew)
                if imp:
                    impossible[i, k] += 1
                m2 = _support_row(bnew, supp2, 0)
                # 5. critic: delta = r + gamma xi(b').v - xi(b).v
                xv = 0.0
                for j in range(m):
                    s = supp[k, j]
                    xv += b[i, k, s] * v[i, k, s]
                xv2 = 0.0
                for j in range(m2):
                    s = supp2[0, j]
                    xv2 += bnew[s] * v[i, k, s]
                if const_feature:
                    xv += v[i, k, S]
                    xv2 += v[i, k, S]
                if extra:
                    nfx[n] = _extra_features(fcode, G, bnew, margnew, S, n, n_local,
                                             independent, fidx, fval, n)
                    for j in range(nfx[k]):
                        xv += fval[k, j] * v[i, k, fidx[k, j]]
                    for j in range(nfx[n]):
                        xv2 += fval[n, j] * v[i, k, fidx[n, j]]
                delta = r + gamma * xv2 - xv
                if eta != 0.0:  # beyond the paper: r_t + eta H(pi_k(b_t, .))
                    h = 0.0
                    for cc in range(n_own):
                        pc = pi[k, cc]
                        if pc > 0.0:
                            h -= pc * math.log(pc)
                    delta += eta * h
                if not math.isfinite(delta):
                    status[i, 0], status[i, 1], status[i, 2] = tg, k, 2
                    failed = True
                    break
                # 4. compatible features phi = outer(b, q - p): only d = q - p is stored
                for a in range(A):
                    d[a] = -p[k, a]
                for j in range(per):
                    d[members[k, c, j]] += q[k, c, j]
                # phi . w = d . (b @ w)
                phiw = 0.0
                for a in range(A):
                    phiw += d[a] * acc[k, 2, a]
                if not math.isfinite(phiw):
                    status[i, 0], status[i, 1], status[i, 2] = tg, k, 3
                    failed = True
                    break
                bd = beta * delta
                for j in range(m):
                    s = supp[k, j]
                    v[i, k, s] += bd * b[i, k, s]
                if const_feature:
                    v[i, k, S] += bd
                if extra:
                    for j in range(nfx[k]):
                        v[i, k, fidx[k, j]] += bd * fval[k, j]
                coef = beta * (delta - phiw)
                bb = 0.0
                for j in range(m):
                    s = supp[k, j]
                    bs = b[i, k, s]
                    bb += bs * bs
                    for a in range(A):
                        par[k, s, 2, a] += coef * (bs * d[a])
                # 6. WoLF: A_hat(b, c) = phi_c . w with the new w:
                # b @ w_new = b @ w + coef |b|^2 d
                cbb = coef * bb
                for a in range(A):
                    acc[k, 2, a] += cbb * d[a]
                pbw = 0.0
                for a in range(A):
                    pbw += p[k, a] * acc[k, 2, a]
                for cc in range(n_own):
                    tot = 0.0
                    for j in range(per):
                        tot += q[k, cc, j] * acc[k, 2, members[k, cc, j]]
                    A_hat[cc] = tot - pbw
                D = 0.0
                for cc in range(n_own):
                    D += (pi[k, cc] - pibar[k, cc]) * A_hat[cc]
                win = D > 0.0
                if win:
                    wins[i, k] += 1
                else:
                    losses[i, k] += 1
                if step_rule == StepRule.WOLF:
                    alpha = alpha_win if win else alpha_lose
                elif step_rule == StepRule.WIN:
                    alpha = alpha_win
                else:
                    alpha = alpha_lose
                alpha *= g
                # 7. actor, lazily: natural steps only advance the cumulative step size
                # (rows catch up in the sync above); vanilla steps touch the support's rows
                cacc[i, k] += alpha
                dacc[i, k] += cacc[i, k]
                if not natural:
                    ad = alpha * delta
                    for j in range(m):
                        s = supp[k, j]
                        bs = b[i, k, s]
                        for a in range(A):
                            par[k, s, 0, a] += ad * (bs * d[a])
                            par[k, s, 1, a] += (par[k, s, 0, a] - par[k, s, 1, a]) / (tg + 1)
                        last[i, k, s] = tg + 1
                # b_{t+1} becomes the agent's belief
                for s in range(S):
                    b[i, k, s] = bnew[s]
                if independent:
                    for j in range(n):
                        for x in range(X):
                            marg[i, k, j, x] = margnew[j, x]
                msupp[k] = m2
                for j in range(m2):
                    supp[k, j] = supp2[0, j]
                if extra:
                    nfx[k] = nfx[n]
                    for j in range(nfx[n]):
                        fidx[k, j] = fidx[n, j]
                        fval[k, j] = fval[n, j]
            if failed:
                break
            state[i] = y
        bad = False
        for k in range(n):
            for s in range(S):
                for a in range(A):
                    th = par[k, s, 0, a]
                    tb = par[k, s, 1, a]
                    ww = par[k, s, 2, a]
                    theta[i, k, s, a] = th
                    tbar[i, k, s, a] = tb
                    w[i, k, s, a] = ww
                    if not (math.isfinite(th) and math.isfinite(ww) and math.isfinite(tb)):
                        bad = True
        nonfinite[i] = bad


@njit(nogil=True, cache=True, error_model="numpy", pipeline_class=Pipeline)
def _evaluate_runs(lo, hi, U, theta, b_start, marg_start, b0, greedy, scores, model, params):
    """Test runs ``lo .. hi - 1`` of frozen policies (SPEC 6); twin of ``evaluate_reference``.

    Run ``job`` is episode ``job % E`` of policy ``job // E``
    (``evaluation.policies.evaluate_reference``).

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
