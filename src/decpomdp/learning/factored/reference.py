"""Reference engine of the factored learner (SPEC 9): plain NumPy, one trial, one step at a time.

Its compiled twin is :mod:`decpomdp._kernels.factored` (tested equal); the algorithm is
described in :mod:`decpomdp.learning.factored`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from decpomdp._kernels.inputs import Estimate, RobotObservation, StepRule
from decpomdp.beliefs import belief_combination, sequential_sum
from decpomdp.learning.factored.arrays import FactoredArrays
from decpomdp.learning.result import NonFiniteError

__all__ = [
    "FactoredAgent",
    "FactoredTrial",
    "start_marginals",
    "new_trial",
    "sample",
    "neighbour_mask",
    "scores",
    "softmax",
    "value",
    "other_action",
    "predict",
    "observe",
    "environment",
    "learning_step",
    "test_run",
]

@dataclass
class FactoredAgent:
    """What agent ``k`` keeps: marginals (slot 0 its own, slot ``1 + m`` candidate ``m``),
    local and pairwise parameters, critic weights and counters."""

    marg: np.ndarray  # (M + 1, X)
    theta_loc: np.ndarray  # (X, A)
    theta_pair: np.ndarray  # (M, X, X, A)
    bar_loc: np.ndarray
    bar_pair: np.ndarray
    w_loc: np.ndarray
    w_pair: np.ndarray
    v_loc: np.ndarray  # (X,)
    v_pair: np.ndarray  # (M, X, X)
    wins: int = 0
    losses: int = 0
    impossible: int = 0


@dataclass
class FactoredTrial:
    """One trial: each robot's local state and every agent's state."""

    x: np.ndarray  # (n,)
    agents: list[FactoredAgent]
    t: int = 0
    rewards: list[float] = field(default_factory=list)


def start_marginals(fa: FactoredArrays, k: int) -> np.ndarray:
    """Agent ``k``'s marginals at ``b0``: its own, then its candidates' (zeros in unused slots)."""
    marg = np.zeros((fa.slots + 1, fa.n_local))
    marg[0] = fa.b0[k]
    for m in range(fa.n_cand[k]):
        marg[1 + m] = fa.b0[fa.cand[k, m]]
    return marg


def new_trial(fa: FactoredArrays, u_start: np.ndarray) -> FactoredTrial:
    """A trial at its initialisation; ``u_start`` (n,) draws each robot's start from ``b0``."""
    agents = []
    for k in range(fa.n_agents):
        M, X, A = fa.slots, fa.n_local, fa.n_act
        agents.append(FactoredAgent(
            marg=start_marginals(fa, k),
            theta_loc=fa.theta_loc0[k].copy(), theta_pair=fa.theta_pair0[k].copy(),
            bar_loc=fa.theta_loc0[k].copy(), bar_pair=fa.theta_pair0[k].copy(),
            w_loc=np.zeros((X, A)), w_pair=np.zeros((M, X, X, A)),
            v_loc=np.zeros(X), v_pair=np.zeros((M, X, X)),
        ))
    x = np.array([sample(fa.b0[k], u_start[k]) for k in range(fa.n_agents)], dtype=np.int64)
    return FactoredTrial(x=x, agents=agents)


def sample(p: np.ndarray, u: float) -> int:
    """The ``i`` with ``Σ_{j<i} p_j <= u < Σ_{j<=i} p_j`` (past the end: the last non-zero)."""
    i = int(np.searchsorted(np.cumsum(p), u, side="right"))
    if i >= len(p):
        i = int(np.flatnonzero(p > 0.0)[-1])
    return i


def neighbour_mask(fa: FactoredArrays, k: int, marg: np.ndarray) -> np.ndarray:
    """``N_k(b)`` as a mask over the candidate slots (SPEC 9): reach sets that share a cell.

    ``reach(b^j)`` = local states one move (any action) can lead to from ``supp b^j``.
    All False without interaction terms.
    """
    mask = np.zeros(fa.slots, dtype=bool)
    if not fa.interactions:
        return mask
    mine = fa.reach[k][marg[0] > 0.0].any(axis=0)  # (X,) k's reachable local states
    for m in range(fa.n_cand[k]):
        j = fa.cand[k, m]
        theirs = fa.reach[j][marg[1 + m] > 0.0].any(axis=0)
        where = fa.match[k, m]
        both = mine & (where >= 0)
        mask[m] = bool(theirs[where[both]].any())
    return mask


def scores(
    fa: FactoredArrays, marg: np.ndarray, loc: np.ndarray, pair: np.ndarray, mask: np.ndarray
) -> np.ndarray:
    """``Σ_x b^k(x) loc[x, c] + Σ_{m ∈ N} Σ_{x, x'} b^k(x) b^m(x') pair[m, x, x', c]`` (A,).

    With ``θ`` the policy's scores ``u_k`` (SPEC 9), with ``w`` the ``ω`` of A_hat.
    """
    out = belief_combination(marg[0], loc)
    for m in np.flatnonzero(mask):
        out = out + np.einsum("x,y,xyc->c", marg[0], marg[1 + m], pair[m])
    return out


def softmax(u: np.ndarray) -> np.ndarray:
    """``exp(u - max u) / Σ``."""
    e = np.exp(u - u.max())
    return e / e.sum()


def value(fa: FactoredArrays, marg: np.ndarray, v_loc: np.ndarray, v_pair: np.ndarray,
          mask: np.ndarray) -> float:
    """``ξ(b) · v = Σ_x b^k(x) v_loc[x] + Σ_{m ∈ N} b^k · v_pair[m] · b^m`` (the critic)."""
    out = float(marg[0] @ v_loc)
    for m in np.flatnonzero(mask):
        out += float(marg[0] @ v_pair[m] @ marg[1 + m])
    return out


def other_action(fa: FactoredArrays, j: int, b: np.ndarray) -> int:
    """``a_hat^j = argmax_c Σ_x b^j(x) Q*_j[x, c]`` (first on ties), the optimistic estimate."""
    return int(np.argmax(belief_combination(b, fa.Q[j])))


def predict(fa: FactoredArrays, k: int, marg: np.ndarray, own: int) -> np.ndarray:
    """Predict every marginal one step: ``b^k P^k[a^k]``, ``b^j P^j[a_hat^j]`` (SPEC 5)."""
    pred = np.zeros_like(marg)
    pred[0] = belief_combination(marg[0], fa.P[k, own])
    for m in range(fa.n_cand[k]):
        j = fa.cand[k, m]
        if fa.estimate == Estimate.OPTIMISTIC:
            pred[1 + m] = belief_combination(marg[1 + m], fa.P[j, other_action(fa, j, marg[1 + m])])
        else:  # uniform: the mixture over the other's actions
            pred[1 + m] = belief_combination(marg[1 + m], fa.P_mix[j])
    return pred


def observe(fa: FactoredArrays, k: int, pred: np.ndarray, z: int) -> tuple[np.ndarray, bool]:
    """Condition the product of the predicted marginals on ``z^k`` and project back (SPEC 5).

    With ``q_m(y)`` = candidate ``m``'s probability of being in the cell of ``k``'s ``y`` and
    ``E_{-m}(y) = Π_{i ≠ m} (1 - q_i(y))`` (no one but ``m`` there):

    - ``Null``/``Goal``: likelihood ``g(y) Π_i 1[y^i not in y's cell]``, ``g`` = the goal test;
      ``b'^k(y) ∝ p^k(y) g(y) E(y)``, ``b'^m(y') ∝ p^m(y') (Σ_y p^k g E_{-m} - [p^k g E_{-m}](y*))``
    - ``Crash``: likelihood ``1 - Π_i (1 - 1[same cell])``; ``b'^k(y) ∝ p^k(y) (1 - E(y))``,
      ``b'^m(y') ∝ p^m(y') (Σ_y p^k (1 - E_{-m}) + [p^k E_{-m}](y*))``

    where ``y*`` is ``k``'s local state in the cell of ``m``'s ``y'``. Exactly the marginals
    of the Bayes posterior of the product (tested against brute force). If the
    observation is impossible under the prediction, the prediction is kept.
    """
    nc, X = int(fa.n_cand[k]), fa.n_local
    q = np.zeros((nc, X))
    for m in range(nc):
        hit = fa.match[k, m] >= 0
        q[m, hit] = pred[1 + m, fa.match[k, m, hit]]
    free = 1.0 - q  # (nc, X)
    E = np.prod(free, axis=0) if nc else np.ones(X)
    if z == RobotObservation.CRASH:
        like = 1.0 - E
    else:
        g = ((np.arange(X) == fa.goals[k]) if z == RobotObservation.GOAL
             else (np.arange(X) != fa.goals[k]))
        like = g * E
    own = pred[0] * like
    total = sequential_sum(own)
    if not total > 0.0:
        return pred.copy(), True
    out = pred.copy()
    out[0] = own / total
    for m in range(nc):
        E_m = np.prod(np.delete(free, m, axis=0), axis=0) if nc > 1 else np.ones(X)
        star = fa.inv[k, m]  # (X',) k's local state in the cell of m's y', -1 if none
        at = np.where(star >= 0, star, 0)
        if z == RobotObservation.CRASH:
            base = sequential_sum(pred[0] * (1.0 - E_m))
            extra = np.where(star >= 0, pred[0, at] * E_m[at], 0.0)
            f = pred[1 + m] * (base + extra)
        else:
            h = pred[0] * g * E_m
            f = pred[1 + m] * (sequential_sum(h) - np.where(star >= 0, h[at], 0.0))
        f = np.maximum(f, 0.0)
        s = sequential_sum(f)
        out[1 + m] = f / s if s > 0.0 else pred[1 + m]
    return out, False


def environment(fa: FactoredArrays, x: np.ndarray, a: np.ndarray, u: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """Local moves ``y^k ~ P^k[a^k, x^k]``; observations; ``r = Σ_k r_k + Σ_{k<j} r_kj``.

    Also returns each robot's own signal ``r_k + s Σ_j r_kj`` (``(n,)``) with ``s =
    fa.pair_share``: ``1/2``, its share (the shares sum to ``r``), or ``1``, its difference
    reward ``r - r_{-k}`` (``r_{-k}``: the reward without robot ``k``'s terms, Wolpert and
    Tumer's difference reward with robot ``k`` removed).
    """
    n = fa.n_agents
    y = np.array([sample(fa.P[k, a[k], x[k]], u[k]) for k in range(n)], dtype=np.int64)
    r = 0.0
    own = np.array([fa.Rl[k, a[k], x[k], y[k]] for k in range(n)])
    for k in range(n):
        r += own[k]
    where = fa.cells[np.arange(n), y]
    count = np.bincount(where, minlength=fa.n_cells)
    for k in range(n):  # each pair once: robot k against the earlier robots in its cell
        r += fa.collision * float(np.sum(where[:k] == where[k]))
    own += fa.pair_share * fa.collision * (count[where] - 1)
    z = np.where(count[where] > 1, RobotObservation.CRASH,
                 np.where(y == fa.goals, RobotObservation.GOAL, RobotObservation.NULL)
                 ).astype(np.int64)
    return y, z, float(r), own


def learning_step(fa: FactoredArrays, trial: FactoredTrial, U: np.ndarray) -> None:
    """One step of every agent (SPEC 9 items 1-7), consuming ``U = (u_1..u_n, u'_1..u'_n)``."""
    n, t = fa.n_agents, trial.t
    # 1. policy (SPEC 9) on each agent's own marginals and its interacting candidates
    masks = [neighbour_mask(fa, k, trial.agents[k].marg) for k in range(n)]
    pis = []
    for k, ag in enumerate(trial.agents):
        u = scores(fa, ag.marg, ag.theta_loc, ag.theta_pair, masks[k])
        if not np.isfinite(u).all():
            raise NonFiniteError("theta", t, k)
        pis.append(softmax(u))
    acts = np.array([sample(pis[k], U[k]) for k in range(n)], dtype=np.int64)

    # 2. environment: local moves, shared reward, own observations
    y, z, r, shares = environment(fa, trial.x, acts, U[n:])

    for k, ag in enumerate(trial.agents):
        pi, mask, c = pis[k], masks[k], int(acts[k])
        # 3. belief update (SPEC 5): predict, condition on z^k, project
        new, impossible = observe(fa, k, predict(fa, k, ag.marg, c), int(z[k]))
        ag.impossible += int(impossible)
        mask_next = neighbour_mask(fa, k, new)

        # 4. compatible features: phi . w = omega(a) - pi . omega
        d = -pi
        d[c] += 1.0  # e_a - pi
        omega = scores(fa, ag.marg, ag.w_loc, ag.w_pair, mask)
        phi_w = float(omega[c] - pi @ omega)

        # 5. critic (paper 3.4) on xi(b) = (b^k, b^k ⊗ b^j for j in N_k(b))
        r_k = float(shares[k]) if fa.own_reward else r
        delta = (r_k + fa.gamma * value(fa, new, ag.v_loc, ag.v_pair, mask_next)
                 - value(fa, ag.marg, ag.v_loc, ag.v_pair, mask))
        if not np.isfinite(delta):
            raise NonFiniteError("v", t, k)
        if not np.isfinite(phi_w):
            raise NonFiniteError("w", t, k)
        ag.v_loc = ag.v_loc + fa.beta * delta * ag.marg[0]
        kappa = fa.beta * (delta - phi_w)
        ag.w_loc = ag.w_loc + kappa * np.outer(ag.marg[0], d)
        for m in np.flatnonzero(mask):
            outer = np.outer(ag.marg[0], ag.marg[1 + m])
            ag.v_pair[m] = ag.v_pair[m] + fa.beta * delta * outer
            ag.w_pair[m] = ag.w_pair[m] + kappa * outer[:, :, None] * d[None, None, :]

        # 6. WoLF (paper 3.3): A_hat(b, c) = phi_c . w with the updated w
        omega = scores(fa, ag.marg, ag.w_loc, ag.w_pair, mask)
        A_hat = omega - pi @ omega
        pi_bar = softmax(scores(fa, ag.marg, ag.bar_loc, ag.bar_pair, mask))
        win = float(np.sum((pi - pi_bar) * A_hat)) > 0.0
        ag.wins += int(win)
        ag.losses += int(not win)
        if fa.step_rule == StepRule.WOLF:
            alpha = fa.alpha_win if win else fa.alpha_lose
        else:
            alpha = fa.alpha_win if fa.step_rule == StepRule.WIN else fa.alpha_lose

        # 7. actor: natural gradient theta += alpha w; running mean theta_bar
        ag.theta_loc = ag.theta_loc + alpha * ag.w_loc
        ag.theta_pair = ag.theta_pair + alpha * ag.w_pair
        ag.bar_loc = ag.bar_loc + (ag.theta_loc - ag.bar_loc) / (t + 1)
        ag.bar_pair = ag.bar_pair + (ag.theta_pair - ag.bar_pair) / (t + 1)
        ag.marg = new

    trial.x = y
    trial.t += 1
    trial.rewards.append(r)


def test_run(fa: FactoredArrays, theta_loc: np.ndarray, theta_pair: np.ndarray,
             U: np.ndarray) -> float:
    """One test run (SPEC 6) of frozen parameters ``(n, X, A)``, ``(n, M, X, X, A)``.

    ``U``: ``n`` uniforms for the start, then ``2n`` per step. Beliefs start at
    ``b0`` and are still updated; actions are sampled. Returns ``Σ_t gamma^t r_t``.
    """
    n = fa.n_agents
    steps = (len(U) - n) // (2 * n)
    x = np.array([sample(fa.b0[k], U[k]) for k in range(n)], dtype=np.int64)
    margs = [start_marginals(fa, k) for k in range(n)]
    score, disc = 0.0, 1.0
    for t in range(steps):
        row = U[n + 2 * n * t : n + 2 * n * (t + 1)]
        acts = np.empty(n, dtype=np.int64)
        for k in range(n):
            mask = neighbour_mask(fa, k, margs[k])
            acts[k] = sample(softmax(scores(fa, margs[k], theta_loc[k], theta_pair[k], mask)),
                             row[k])
        y, z, r, _ = environment(fa, x, acts, row[n:])
        score += disc * r
        disc *= fa.gamma
        for k in range(n):
            margs[k], _ = observe(fa, k, predict(fa, k, margs[k], int(acts[k])), int(z[k]))
        x = y
    return score
