"""Occupancy states of a finite-horizon Dec-POMDP, compressed without loss.

The occupancy MDP of Dibangoye, Amato, Buffet and Charpillet (JAIR 55, 2016) has as its
state at stage ``t`` the occupancy state ``eta_t(s, theta_t) = P(s, theta_t | b0, psi_t)``,
the joint distribution of the hidden state and the joint history under the decision rules
``psi_t = (d_0, ..., d_{t-1})`` taken so far. It is a sufficient statistic for planning,
and it moves deterministically under a decentralized decision rule
``d_t = (d^1_t, ..., d^n_t)``, ``d^k_t: theta^k_t -> a^k`` ([OM-transition] of
:mod:`decpomdp.planning.occupancy.search`):

    eta_{t+1}(s', (theta, a, z)) = 1[a = d_t(theta)] sum_s eta_t(s, theta) T^a(s, s') O^a(s', z)

with the reward ``R(eta_t, d_t) = sum_{s, theta} eta_t(s, theta) R(s, d_t(theta))``
([OM-reward]).

Here an occupancy state is an array ``P (n_1, ..., n_n, S)`` over the agents' *types*
(labels of their histories) and the state. Two histories of an agent whose conditional
distributions over (state, the others' types) are equal are merged into one type: the
probabilistic equivalence of the JAIR paper ([OM-equivalence]; the lossless clustering of
Oliehoek, Whiteson and Spaan, AAMAS 2009), which
:func:`decpomdp.planning.bayes.types.cluster_types` implements. The value of an occupancy state
depends only on this distribution over (types, state), not on which histories the types
stand for, so each agent's types are put into a canonical order (:func:`canonical_order`)
and states equal up to relabelling share one key (:func:`state_key`): the occupancy MDP
is searched as a graph, each occupancy state once.
"""

from __future__ import annotations

import numpy as np

from decpomdp.budget import Budget
from decpomdp.models import DecPOMDP
from decpomdp.planning.bayes.stages import next_types
from decpomdp.planning.relaxations.mmdp import solve_mmdp_finite

__all__ = [
    "successor",
    "canonical_order",
    "state_key",
    "blind_values",
    "mdp_values",
]

#: Decimals of the probabilities in an occupancy state's key.
_KEY_DECIMALS = 12


def successor(
    model: DecPOMDP, P: np.ndarray, actions: np.ndarray, budget: Budget, t: int
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The next occupancy state under a decision rule ([OM-transition]), compressed and canonical.

    :func:`~decpomdp.planning.bayes.stages.next_types` of the occupancy state ``P`` at stage
    ``t`` (its arguments, ``t`` naming the stage in the budget's message), with each agent's
    types then put in canonical order (:func:`canonical_order`): ``(P', succ)``, ``succ[k]
    (n_k, |Z^k|)`` the canonical type that type ``tau`` moves to on observation ``z``
    (``-1``: probability zero).
    """
    # [OM-transition], clustered: sum_s eta(s, theta) T^a(s, s') O^a(s', z), a = d(theta)
    clustered, succ = next_types(model, P, actions, budget, f"the stage-{t + 1} occupancy state")
    canonical, rank = canonical_order(clustered)
    succ = [np.where(s >= 0, rank[k][np.maximum(s, 0)], -1) for k, s in enumerate(succ)]
    return canonical, succ


def canonical_order(P: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """``P`` with each agent's types sorted by a signature that relabelling leaves unchanged.

    A type's signature is its probability and the sorted multiset of its entries over
    (the others' types, state), both rounded: permuting any agent's types permutes the
    signatures of that agent and leaves the others' unchanged, so occupancy states equal
    up to relabelling come out equal (up to ties between signatures, which only cost a
    missed match, never a wrong one: :func:`state_key` compares the arrays themselves).

    Returns
    -------
    (P', rank) : the reordered array and per agent ``rank[k] (n_k,)``, the new position
        of each old type.
    """
    n = P.ndim - 1
    rank = []
    for k in range(n):
        X = np.moveaxis(P, k, 0)
        X = X.reshape(X.shape[0], -1)
        signature = -np.sort(np.round(X, _KEY_DECIMALS), axis=1)[:, ::-1]  # largest first
        keys = [signature[:, j] for j in range(signature.shape[1] - 1, -1, -1)]
        keys.append(-np.round(X.sum(axis=1), _KEY_DECIMALS))  # most probable first
        order = np.lexsort(keys)
        P = np.take(P, order, axis=k)
        r = np.empty_like(order)
        r[order] = np.arange(order.size)
        rank.append(r)
    return P, rank


def state_key(P: np.ndarray) -> bytes:
    """The hashable identity of an occupancy state: its shape and rounded probabilities."""
    shape = np.asarray(P.shape, dtype=np.int64).tobytes()
    return shape + (np.round(P, _KEY_DECIMALS) + 0.0).tobytes()  # + 0.0: no -0.0


def blind_values(model: DecPOMDP, horizon: int, gamma: float) -> np.ndarray:
    """``alpha[k, a, s]``: the value of taking joint action ``a`` for ``k`` steps from ``s``.

    ``alpha_0 = 0``, ``alpha_k[a] = R[a] + gamma T[a] alpha_{k-1}[a]`` (the blind policies of
    Hauskrecht, JAIR 2000): every agent repeating its component of ``a`` is a
    decentralized policy, so ``max_a sum_s P(s) alpha_k[a, s]`` is the exact value of a
    policy from an occupancy state whose state marginal is ``P(s)`` with ``k`` steps to go,
    the lower bound a new occupancy state starts with.

    Returns ``(horizon + 1, A, S)`` float64.
    """
    A, S = model.n_joint_actions, model.n_states
    alpha = np.zeros((horizon + 1, A, S))
    for k in range(1, horizon + 1):
        alpha[k] = model.R + gamma * np.einsum("asy,ay->as", model.T, alpha[k - 1])
    return alpha


def mdp_values(model: DecPOMDP, horizon: int, gamma: float) -> np.ndarray:
    """``V^MDP_k(s)`` for ``k = 0 .. H`` steps to go, ``(H + 1, S)``: the MMDP's bound."""
    solution = solve_mmdp_finite(model, horizon, gamma)
    values = np.zeros((horizon + 1, model.n_states))
    for t in range(horizon):
        values[horizon - t] = solution.Q[t].max(axis=1)
    return values
