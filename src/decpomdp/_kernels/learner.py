"""Numba kernel of the joint learner (compiled twin of its reference engine).

Twins, tested equal: :mod:`decpomdp.learning.reference` (learning step, here),
:mod:`decpomdp.beliefs` (belief tracking, :mod:`decpomdp._kernels.tracking`),
:func:`decpomdp.learning.scoring.evaluate_reference` (test runs,
:mod:`decpomdp._kernels.scoring`). :func:`_learn_trials` is one kernel of some 300 lines
and stays whole: its steps share locals (the support, the four sums ``acc``, ``par``) that
a split into functions would pass as arrays, and a helper that is not inlined costs a
reference count per array it takes (below). The kernels are pure functions of arrays and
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

from decpomdp._kernels.features import _extra_features, _softmax, _support_row
from decpomdp._kernels.inputs import Actor, Estimate, StepRule, ValueFeatures
from decpomdp._kernels.simulate import env_step, sample_row
from decpomdp._kernels.threads import Pipeline, run_chunks
from decpomdp._kernels.tracking import _update_belief

__all__ = ["learn_block", "finish_lazy", "CODES"]

#: Status codes of non-finite quantities.
CODES = {1: "theta", 2: "v", 3: "w"}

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
def finish_lazy(t, trial, natural):
    """Sync every row of every trial (:class:`~decpomdp._kernels.inputs.TrialArrays`) to step
    ``t`` (the end of learning): ``theta``, ``tbar`` become exact."""
    theta, tbar, w, last = trial.theta, trial.tbar, trial.w, trial.last
    cl, dl, cacc, dacc = trial.cl, trial.dl, trial.cacc, trial.dacc
    K, n, S, A = theta.shape
    if t == 0:
        return
    for i in range(K):
        for k in range(n):
            for s in range(S):
                _sync(s, t, theta[i, k], tbar[i, k], w[i, k], last[i, k], cl[i, k], dl[i, k],
                      cacc[i, k], dacc[i, k], natural)


def learn_block(t0, U, trial, rewards, model, params):
    """Run steps ``t0 .. t0 + B - 1`` of every trial (twin of ``reference.learning_step``).

    The trials are shared among ``numba.get_num_threads()`` threads
    (:func:`~decpomdp._kernels.threads.run_chunks`); the arguments are those of
    :func:`_learn_trials`.
    """
    run_chunks(_learn_trials, U.shape[0], t0, U, trial, rewards, model, params)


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

