"""Numba kernels of the factored learner (SPEC 9), twin of ``learning/factored/reference.py``.

Twin, tested equal to 1e-9: :mod:`decpomdp.learning.factored.reference` (``learning_step``,
``test_run``). Pure functions of arrays and scalars; randomness comes in as
pre-drawn uniforms ``U[trial, step, :] = (u_1 .. u_n, u'_1 .. u'_n)`` (actions,
then each robot's move). The kernels take typed records
(:mod:`decpomdp._kernels.inputs`), as the joint learner's do: the model
(``FactoredModel``), the config's scalars (``FactoredParams``, discrete options
as the joint learner's IntEnum codes) and the trials' state
(``FactoredTrialArrays``); they unpack them once, so the helpers, which are not
inlined, still take plain arrays. The trials are shared among threads
(:func:`decpomdp._kernels.threads.run_chunks`, kernels compiled ``nogil``); each agent of each trial
keeps its marginals (slot 0 its own, slot ``1 + m`` candidate ``m``), its local
and pairwise parameters and its critic. Every product with a marginal runs over
its support, in state order, as the reference's ``belief_combination`` does.

The world and the marginals (sampling, ``N_k(b)``, prediction, observation, the
environment's step) are :mod:`decpomdp._kernels.factored_tracking`'s; here are the policy,
the critic, the lazy actor and the two kernels.

Status ``status[trial] = (step, agent, code)``: code 1 ``theta`` (scores), 2 ``v``
(TD error), 3 ``w`` (phi . w); ``step = -1`` while healthy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from decpomdp._kernels.factored_tracking import (
    _combine,
    _environment,
    _mask,
    _observe,
    _predict,
    _sample,
)
from decpomdp._kernels.inputs import StepRule
from decpomdp._kernels.threads import run_chunks

__all__ = ["learn_block", "test_block", "finish_lazy", "CODES"]

CODES = {1: "theta", 2: "v", 3: "w"}


@njit(cache=True)
def _scores(marg, loc, pair, mask, out, acc):
    """``Σ_x b^k loc[x] + Σ_{m in N} Σ_{x,x'} b^k(x) b^m(x') pair[m, x, x']`` (ref.: scores)."""
    X, A = loc.shape[0], loc.shape[1]
    _combine(marg[0], loc, out)
    for m in range(mask.shape[0]):
        if not mask[m]:
            continue
        for c in range(A):
            acc[c] = 0.0
        for x in range(X):
            bx = marg[0, x]
            if bx == 0.0:
                continue
            for v in range(X):
                bv = marg[1 + m, v]
                if bv == 0.0:
                    continue
                p = bx * bv
                for c in range(A):
                    acc[c] += p * pair[m, x, v, c]
        for c in range(A):
            out[c] += acc[c]


@njit(cache=True)
def _softmax(u, out):
    """``exp(u - max) / Σ``; False if ``u`` is not finite."""
    A = u.shape[0]
    top = u[0]
    for c in range(A):
        if not math.isfinite(u[c]):
            return False
        if u[c] > top:
            top = u[c]
    total = 0.0
    for c in range(A):
        out[c] = math.exp(u[c] - top)
        total += out[c]
    for c in range(A):
        out[c] = out[c] / total
    return True


@njit(cache=True)
def _value(marg, v_loc, v_pair, mask):
    """``ξ(b) · v`` (reference: ``value``)."""
    X = v_loc.shape[0]
    out = 0.0
    for x in range(X):
        out += marg[0, x] * v_loc[x]
    for m in range(mask.shape[0]):
        if not mask[m]:
            continue
        s = 0.0
        for v in range(X):
            bv = marg[1 + m, v]
            if bv == 0.0:
                continue
            t = 0.0
            for x in range(X):
                t += marg[0, x] * v_pair[m, x, v]
            s += t * bv
        out += s
    return out


@njit(cache=True)
def _sync(t, theta, bar, w, last, cl, dl, c_t, d_t):
    """Bring one pairwise slot's ``theta``, ``theta_bar`` from step ``L = last`` up to ``t``.

    ``w`` has not changed since ``L`` (the slot was out of ``N_k``), so with the
    agent's cumulative step sizes ``C_t = Σ_{r<t} alpha_r`` and ``D_t = Σ_{s<=t} C_s``:
    ``theta_t = theta_L + (C_t - C_L) w`` and ``t theta_bar_t = L theta_bar_L +
    (t - L) theta_L + (D_t - D_L - (t - L) C_L) w`` (the running mean in closed form).
    """
    L = last[0]
    if t == L:
        return
    X, A = theta.shape[0], theta.shape[2]
    dc = c_t - cl[0]
    span = t - L
    dd = d_t - dl[0] - span * cl[0]
    for x in range(X):
        for v in range(X):
            for c in range(A):
                th = theta[x, v, c]
                wv = w[x, v, c]
                bar[x, v, c] = (L * bar[x, v, c] + span * th + dd * wv) / t
                theta[x, v, c] = th + dc * wv
    last[0] = t
    cl[0] = c_t
    dl[0] = d_t


@njit(cache=True)
def finish_lazy(t, trial):
    """Bring every pairwise slot of every trial (``FactoredTrialArrays``) up to step ``t``
    (after the last block)."""
    theta_pair, bar_pair, w_pair = trial.theta_pair, trial.bar_pair, trial.w_pair
    last, cl, dl, cacc, dacc = trial.last, trial.cl, trial.dl, trial.cacc, trial.dacc
    K, n, M = theta_pair.shape[0], theta_pair.shape[1], theta_pair.shape[2]
    for i in range(K):
        for k in range(n):
            for m in range(M):
                _sync(t, theta_pair[i, k, m], bar_pair[i, k, m], w_pair[i, k, m],
                      last[i, k, m:m + 1], cl[i, k, m:m + 1], dl[i, k, m:m + 1],
                      cacc[i, k], dacc[i, k])


def learn_block(t0, U, trial, rewards, model, params):
    """Run ``U.shape[1]`` learning steps from step ``t0`` of every trial, on threads.

    Parameters
    ----------
    t0 : int
        The step of ``U[:, 0]``.
    U : (K, B, 2n) float64
        Each step's uniforms.
    trial : FactoredTrialArrays
        The trials' state, updated in place.
    rewards : (K, >= B) float64
        Receives each step's shared reward.
    model : FactoredModel
    params : FactoredParams
    """
    run_chunks(_learn_trials, U.shape[0], t0, U, trial, rewards, model, params)


def test_block(U, theta_loc, theta_pair, out, model, params):
    """One test run per trial of frozen parameters, on threads.

    Parameters
    ----------
    U : (K, n + 2n T) float64
        Each run's uniforms: ``n`` for the start, then ``2n`` per step (``T`` steps).
    theta_loc : (K, n, X, A) float64
    theta_pair : (K, n, M, X, X, A) float64
    out : (K,) float64
        Receives each run's discounted score.
    model : FactoredModel
    params : FactoredParams
    """
    run_chunks(_test_trials, U.shape[0], U, theta_loc, theta_pair, out, model, params)


@njit(nogil=True, cache=True)
def _learn_trials(lo, hi, t0, U, trial, rewards, model, params):
    """Learning steps of trials ``lo .. hi - 1`` (reference: ``learning_step``).

    The actor step of a pairwise slot outside ``N_k(b)`` (its ``w`` unchanged) is
    deferred (:func:`_sync`), so an agent's work per step is its own terms and
    those of the robots it may meet now; :func:`finish_lazy` completes it.
    """
    x, marg, status = trial.x, trial.marg, trial.status
    theta_loc, theta_pair, bar_loc, bar_pair = (trial.theta_loc, trial.theta_pair,
                                                trial.bar_loc, trial.bar_pair)
    w_loc, w_pair, v_loc, v_pair = trial.w_loc, trial.w_pair, trial.v_loc, trial.v_pair
    last, cl, dl, cacc, dacc = trial.last, trial.cl, trial.dl, trial.cacc, trial.dacc
    wins, losses, impossible = trial.wins, trial.losses, trial.impossible
    P, P_mix, Rl, Q = model.P, model.P_mix, model.Rl, model.Q
    cells, goals, collision, n_cells = model.cells, model.goals, model.collision, model.n_cells
    cand, n_cand, match, inv, bits = (model.cand, model.n_cand, model.match, model.inv,
                                      model.reach_bits)
    gamma, beta, alpha_win, alpha_lose = (params.gamma, params.beta, params.alpha_win,
                                          params.alpha_lose)
    estimate, step_rule = params.estimate, params.step_rule
    interactions, own_reward = params.interactions, params.own_reward
    B = U.shape[1]
    n, Ms, X = marg.shape[1], marg.shape[2], marg.shape[3]
    M, A = Ms - 1, theta_loc.shape[3]
    for i in range(lo, hi):
        if status[i, 0] >= 0:
            continue
        acts = np.zeros(n, dtype=np.int64)
        y = np.zeros(n, dtype=np.int64)
        z = np.zeros(n, dtype=np.int64)
        count = np.zeros(n_cells, dtype=np.int64)
        shares = np.zeros(n)
        pis = np.zeros((n, A))
        masks = np.zeros((n, M), dtype=np.bool_)
        mask_next = np.zeros(M, dtype=np.bool_)
        u = np.zeros(A)
        acc = np.zeros(A)
        omega = np.zeros(A)
        pib = np.zeros(A)
        d = np.zeros(A)
        tmp = np.zeros(A)
        pred = np.zeros((Ms, X))
        new = np.zeros((Ms, X))
        free = np.zeros((max(M, 1), X))
        E = np.zeros(X)
        like = np.zeros(X)
        h = np.zeros(X)
        for s in range(B):
            t = t0 + s
            failed = False
            # 1. policy
            for k in range(n):
                if s == 0:  # afterwards the mask of the new beliefs carries over
                    _mask(k, marg[i, k], cand, n_cand, match, bits, interactions, masks[k])
                for m in range(M):
                    if masks[k, m]:
                        _sync(t, theta_pair[i, k, m], bar_pair[i, k, m], w_pair[i, k, m],
                              last[i, k, m:m + 1], cl[i, k, m:m + 1], dl[i, k, m:m + 1],
                              cacc[i, k], dacc[i, k])
                _scores(marg[i, k], theta_loc[i, k], theta_pair[i, k], masks[k], u, acc)
                if not _softmax(u, pis[k]):
                    status[i, 0], status[i, 1], status[i, 2] = t, k, 1
                    failed = True
                    break
                acts[k] = _sample(pis[k], U[i, s, k])
            if failed:
                break
            # 2. environment
            r = _environment(x[i], acts, U[i, s], n, P, Rl, cells, goals, collision, count, y, z,
                             shares, params.pair_share)
            for k in range(n):
                mk = marg[i, k]
                c = acts[k]
                # 3. belief update
                _predict(k, mk, c, P, P_mix, Q, cand, n_cand, estimate, pred, tmp)
                if _observe(k, pred, z[k], goals, n_cand, match, inv, new, free, E, like, h):
                    impossible[i, k] += 1
                _mask(k, new, cand, n_cand, match, bits, interactions, mask_next)
                # 4. features: phi . w = omega(a) - pi . omega
                pi = pis[k]
                mask = masks[k]
                for cc in range(A):
                    d[cc] = -pi[cc]
                d[c] += 1.0
                _scores(mk, w_loc[i, k], w_pair[i, k], mask, omega, acc)
                pw = 0.0
                for cc in range(A):
                    pw += pi[cc] * omega[cc]
                phi_w = omega[c] - pw
                # 5. critic
                r_k = shares[k] if own_reward else r
                delta = (r_k + gamma * _value(new, v_loc[i, k], v_pair[i, k], mask_next)
                         - _value(mk, v_loc[i, k], v_pair[i, k], mask))
                if not math.isfinite(delta):
                    status[i, 0], status[i, 1], status[i, 2] = t, k, 2
                    failed = True
                    break
                if not math.isfinite(phi_w):
                    status[i, 0], status[i, 1], status[i, 2] = t, k, 3
                    failed = True
                    break
                bd = beta * delta
                kappa = beta * (delta - phi_w)
                # sq = |xi(b)|^2 = Σ b^k(x)^2 (1 + Σ_{m in N} Σ b^m(x')^2): phi = xi ⊗ d, so the
                # updated w scores are omega + kappa d sq (no second pass over w)
                own_sq = 0.0
                for xx in range(X):
                    bx = mk[0, xx]
                    if bx == 0.0:
                        continue
                    own_sq += bx * bx
                    v_loc[i, k, xx] += bd * bx
                    kb = kappa * bx
                    for cc in range(A):
                        w_loc[i, k, xx, cc] += kb * d[cc]
                sq = own_sq
                for m in range(M):
                    if not mask[m]:
                        continue
                    other_sq = 0.0
                    for vv in range(X):
                        other_sq += mk[1 + m, vv] * mk[1 + m, vv]
                    sq += own_sq * other_sq
                    for xx in range(X):
                        bx = mk[0, xx]
                        if bx == 0.0:
                            continue
                        for vv in range(X):
                            o = bx * mk[1 + m, vv]
                            if o == 0.0:
                                continue
                            v_pair[i, k, m, xx, vv] += bd * o
                            ko = kappa * o
                            for cc in range(A):
                                w_pair[i, k, m, xx, vv, cc] += ko * d[cc]
                # 6. WoLF
                for cc in range(A):
                    omega[cc] += kappa * d[cc] * sq
                pw = 0.0
                for cc in range(A):
                    pw += pi[cc] * omega[cc]
                _scores(mk, bar_loc[i, k], bar_pair[i, k], mask, u, acc)
                _softmax(u, pib)
                cmp = 0.0
                for cc in range(A):
                    cmp += (pi[cc] - pib[cc]) * (omega[cc] - pw)
                win = cmp > 0.0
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
                # 7. actor (slots outside N_k(b): deferred, see _sync)
                cacc[i, k] += alpha
                dacc[i, k] += cacc[i, k]
                for xx in range(X):
                    for cc in range(A):
                        th = theta_loc[i, k, xx, cc] + alpha * w_loc[i, k, xx, cc]
                        theta_loc[i, k, xx, cc] = th
                        tb = bar_loc[i, k, xx, cc]
                        bar_loc[i, k, xx, cc] = tb + (th - tb) / (t + 1)
                for m in range(M):
                    if not mask[m]:
                        continue
                    last[i, k, m] = t + 1
                    cl[i, k, m] = cacc[i, k]
                    dl[i, k, m] = dacc[i, k]
                    for xx in range(X):
                        for vv in range(X):
                            for cc in range(A):
                                th = theta_pair[i, k, m, xx, vv, cc] + alpha * w_pair[
                                    i, k, m, xx, vv, cc]
                                theta_pair[i, k, m, xx, vv, cc] = th
                                tb = bar_pair[i, k, m, xx, vv, cc]
                                bar_pair[i, k, m, xx, vv, cc] = tb + (th - tb) / (t + 1)
                for ss in range(Ms):
                    for xx in range(X):
                        mk[ss, xx] = new[ss, xx]
                for m in range(M):
                    masks[k, m] = mask_next[m]
            if failed:
                break
            for k in range(n):
                x[i, k] = y[k]
            rewards[i, s] = r


@njit(nogil=True, cache=True)
def _test_trials(lo, hi, U, theta_loc, theta_pair, out, model, params):
    """One test run for each of trials ``lo .. hi - 1`` (reference: ``test_run``).

    ``U[i]``: ``n`` uniforms for the start, then ``2n`` per step.
    """
    P, P_mix, Rl, Q, b0 = model.P, model.P_mix, model.Rl, model.Q, model.b0
    cells, goals, collision, n_cells = model.cells, model.goals, model.collision, model.n_cells
    cand, n_cand, match, inv, bits = (model.cand, model.n_cand, model.match, model.inv,
                                      model.reach_bits)
    gamma, estimate, interactions = params.gamma, params.estimate, params.interactions
    n, X, A = theta_loc.shape[1], theta_loc.shape[2], theta_loc.shape[3]
    M = theta_pair.shape[2]
    steps = (U.shape[1] - n) // (2 * n)
    for i in range(lo, hi):
        x = np.zeros(n, dtype=np.int64)
        acts = np.zeros(n, dtype=np.int64)
        y = np.zeros(n, dtype=np.int64)
        z = np.zeros(n, dtype=np.int64)
        count = np.zeros(n_cells, dtype=np.int64)
        shares = np.zeros(n)
        marg = np.zeros((n, M + 1, X))
        mask = np.zeros(M, dtype=np.bool_)
        u = np.zeros(A)
        acc = np.zeros(A)
        pi = np.zeros(A)
        tmp = np.zeros(A)
        pred = np.zeros((M + 1, X))
        free = np.zeros((max(M, 1), X))
        E = np.zeros(X)
        like = np.zeros(X)
        h = np.zeros(X)
        for k in range(n):
            x[k] = _sample(b0[k], U[i, k])
            for xx in range(X):
                marg[k, 0, xx] = b0[k, xx]
            for m in range(n_cand[k]):
                for xx in range(X):
                    marg[k, 1 + m, xx] = b0[cand[k, m], xx]
        score, disc = 0.0, 1.0
        for t in range(steps):
            off = n + 2 * n * t
            for k in range(n):
                _mask(k, marg[k], cand, n_cand, match, bits, interactions, mask)
                _scores(marg[k], theta_loc[i, k], theta_pair[i, k], mask, u, acc)
                _softmax(u, pi)
                acts[k] = _sample(pi, U[i, off + k])
            r = _environment(x, acts, U[i], off + n, P, Rl, cells, goals, collision, count, y, z,
                             shares, params.pair_share)
            score += disc * r
            disc *= gamma
            for k in range(n):
                _predict(k, marg[k], acts[k], P, P_mix, Q, cand, n_cand, estimate, pred, tmp)
                _observe(k, pred, z[k], goals, n_cand, match, inv, marg[k], free, E, like, h)
            for k in range(n):
                x[k] = y[k]
        out[i] = score
