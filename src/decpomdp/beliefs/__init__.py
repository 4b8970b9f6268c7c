"""Belief tracking of one agent (paper 3.2, SPEC 5), in plain NumPy.

This is the readable reference; :mod:`decpomdp._kernels.learner` holds its
compiled twin, tested equal. An agent knows its own action ``a^k``, its own
observation ``z^k`` (and, optionally, the shared reward ``r``) and the model.
For the others' actions it uses an *estimate* (SPEC 5), given here as a set of
candidate joint actions with weights (one candidate with weight 1, or every
completion of ``a^k`` with weight ``1/|A^{-k}|`` for the uniform estimate).
The update is then Bayes' rule under that estimate (sums run left to right, in state order, as in
the compiled twin, so that both give bitwise equal beliefs and break ties in
the estimates the same way):

``b'[y] ∝ Σ_a w_a · Σ_s b[s] T[a, s, y] · L_a(s, y)``,

``L_a(s, y) = O_k[a, y, z^k]`` (times ``1[r(a, s, y) = r]`` with reward-conditioned beliefs).

If the normaliser is 0 the observation is impossible under the estimate; the
prediction ``Σ_a w_a Σ_s b[s] T[a, s, y]`` is kept and the event counted.
"""

from __future__ import annotations

import numpy as np

from decpomdp._kernels.inputs import Estimate, LearnerArrays

#: Two rewards are "the same observed reward" within this tolerance (reward-conditioned beliefs).
REWARD_TOL = 1e-9

__all__ = [
    "belief_combination",
    "estimate_actions",
    "update_joint",
    "update_independent",
    "product_belief",
    "marginals_of",
    "REWARD_TOL",
    "sequential_sum",
]


def belief_combination(b: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``b @ M`` for ``M`` of shape (S, A), summed over ``b``'s support in state order.

    The order is the compiled twin's, so that ties (``argmax``) and sampling
    thresholds break the same way in both engines.
    """
    out = np.zeros(M.shape[1])
    for s in np.flatnonzero(b):
        out += b[s] * M[s]
    return out


def estimate_actions(
    arr: LearnerArrays, agent: int, own_action: int, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate joint actions and weights for agent ``agent``'s update (SPEC 5).

    Parameters
    ----------
    b : (S,) the agent's (joint or product) belief *before* the update.

    Returns
    -------
    actions : (m,) int64 joint action indices, each with component ``own_action``.
    weights : (m,) float64 summing to 1.
    """
    mine = arr.act_table[:, agent] == own_action
    if arr.estimate == Estimate.UNIFORM:  # every completion of a^k, equally likely
        actions = np.flatnonzero(mine)
        return actions, np.full(len(actions), 1.0 / len(actions))
    bQ = belief_combination(b, arr.Q)  # (A,) Σ_s b[s] Q*[s, a]
    if arr.estimate == Estimate.OPTIMISTIC:  # the others complete a^k optimally under b
        best = np.flatnonzero(mine)[np.argmax(bQ[mine])]
        return np.array([best], dtype=np.int64), np.ones(1)
    # paper-literal: a_hat^j = argmax_c Σ_{a : a_j = c} Σ_s b[s] Q*[s, a]
    comps = np.empty(arr.n_agents, dtype=np.int64)
    for j in range(arr.n_agents):
        if j == agent:
            comps[j] = own_action
        else:
            sums = np.bincount(arr.act_table[:, j], weights=bQ, minlength=arr.n_actions[j])
            comps[j] = int(np.argmax(sums))
    return np.array([int(comps @ arr.strides)], dtype=np.int64), np.ones(1)


def _likelihood(
    arr: LearnerArrays, agent: int, a: int, z_k: int, r: float
) -> np.ndarray:
    """``L_a(s, y)`` as an (S, S) array (reward-conditioned beliefs)."""
    O = arr.env_O[a]  # (S, Z)
    mine = arr.obs_table[:, agent] == z_k
    match = np.abs(arr.reward[a] - r) <= REWARD_TOL  # (S, S, Zr)
    if arr.reward.shape[3] == 1:
        return arr.O_k[agent, a, :, z_k][None, :] * match[:, :, 0]
    return np.einsum("yz,syz->sy", O[:, mine], match[:, :, mine])


def sequential_sum(x: np.ndarray) -> float:
    """``x[0] + x[1] + ...`` left to right (NumPy's ``sum`` is pairwise; the kernels are not)."""
    return float(np.cumsum(x)[-1]) if len(x) else 0.0


def _normalise(f: np.ndarray, pred: np.ndarray) -> tuple[np.ndarray, bool]:
    """``f / Σf``, or the normalised prediction if ``Σf = 0`` (an impossible observation)."""
    total = sequential_sum(f)
    if total > 0.0:
        return f / total, False
    return pred / sequential_sum(pred), True


def update_joint(
    arr: LearnerArrays,
    agent: int,
    b: np.ndarray,
    actions: np.ndarray,
    weights: np.ndarray,
    z_k: int,
    r: float,
) -> tuple[np.ndarray, bool]:
    """Joint tracking: exact Bayes on the joint belief under the estimated actions.

    Parameters
    ----------
    b : (S,) belief before the step. ``actions``, ``weights``: from :func:`estimate_actions`.
    z_k : the agent's own observation; ``r``: the shared reward (used only with
        reward-conditioned beliefs).

    Returns
    -------
    b' : (S,) and whether the observation was impossible under the estimate.
    """
    pred = np.zeros_like(b)
    f = np.zeros_like(b)
    for a, wa in zip(actions, weights):
        if arr.reward_beliefs:
            L = _likelihood(arr, agent, a, z_k, r)
            for s in np.flatnonzero(b):  # P(s, y) = b[s] T[a, s, y], weighted by L_a(s, y)
                joint = b[s] * arr.env_T[a, s]
                pred += wa * joint
                f += wa * joint * L[s]
        else:
            p = belief_combination(b, arr.env_T[a])  # predict: Σ_s b[s] T[a, s, y]
            pred += wa * p
            f += wa * p * arr.O_k[agent, a, :, z_k]  # correct with O_k[a, y, z^k]
    return _normalise(f, pred)


def product_belief(arr: LearnerArrays, marginals: np.ndarray) -> np.ndarray:
    """``b[x] = Π_j b^j[x^j]`` over joint states, shape (S,), from (n, Xmax) marginals."""
    b = np.ones(arr.n_states)
    for j in range(arr.n_agents):
        b *= marginals[j, arr.state_table[:, j]]
    return b


def _predict_independent(arr: LearnerArrays, marginals: np.ndarray, a: int) -> np.ndarray:
    """``Σ_x Π_j b^j[x^j] T[a, x, y]`` without forming ``T``."""
    comps = arr.act_table[a]
    local = np.zeros_like(marginals)
    for j in range(arr.n_agents):
        X = arr.n_local[j]
        local[j, :X] = belief_combination(marginals[j, :X], arr.local_T[j, comps[j], :X, :X])
    pred = product_belief(arr, local)
    for e, x in enumerate(arr.exc_states):
        mass = np.prod([marginals[j, arr.state_table[x, j]] for j in range(arr.n_agents)])
        if mass > 0.0:
            rows = [arr.local_T[j, comps[j], arr.state_table[x, j]] for j in range(arr.n_agents)]
            pred -= mass * product_belief(arr, np.array(rows))  # the product's row for x ...
            pred += mass * arr.exc_T[e, a]  # ... replaced by the exception row
    return np.maximum(pred, 0.0)


def marginals_of(arr: LearnerArrays, b: np.ndarray) -> np.ndarray:
    """Project a joint belief (S,) onto its per-agent marginals (n, Xmax)."""
    out = np.zeros((arr.n_agents, arr.local_T.shape[2]))
    for j in range(arr.n_agents):
        out[j, : arr.n_local[j]] = np.bincount(
            arr.state_table[:, j], weights=b, minlength=arr.n_local[j]
        )
    return out


def update_independent(
    arr: LearnerArrays,
    agent: int,
    marginals: np.ndarray,
    actions: np.ndarray,
    weights: np.ndarray,
    z_k: int,
    r: float,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Independent tracking (the paper's "vector of beliefs", SPEC 5).

    Predict each marginal with its local model, form the product, apply the
    joint exceptions and the observation, project back onto the marginals.

    Parameters
    ----------
    marginals : (n, Xmax) the agent's marginals ``b^1..b^n`` before the step.

    Returns
    -------
    marginals' : (n, Xmax), their product b' : (S,), and whether the observation was impossible.
    """
    if arr.reward_beliefs:
        # the reward couples s and y, so the update needs the joint prior and T rows
        joint, impossible = update_joint(
            arr, agent, product_belief(arr, marginals), actions, weights, z_k, r
        )
    else:
        pred = np.zeros(arr.n_states)
        f = np.zeros(arr.n_states)
        for a, wa in zip(actions, weights):
            p = _predict_independent(arr, marginals, a)
            pred += wa * p
            f += wa * p * arr.O_k[agent, a, :, z_k]
        joint, impossible = _normalise(f, pred)
    new = marginals_of(arr, joint)
    return new, product_belief(arr, new), impossible
