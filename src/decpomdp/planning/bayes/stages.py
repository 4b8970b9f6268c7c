"""The stages of a search over Bayesian games: a distribution over (types, state), its
successor under a decision rule, its payoffs and the policy graph its types make.

GMAA*-ICE (:mod:`decpomdp.planning.exact.gmaa`) and FB-HSVI
(:mod:`decpomdp.planning.occupancy.search`) both hold a stage ``t`` as an array
``P (n_1, ..., n_n, S)``: the joint distribution of the agents' *types* (labels of their
clustered observation histories) and the state, under the decision rules taken so far
(the occupancy state of Dibangoye et al., JAIR 55, 2016). Both build the same pieces from
it, written once here:

- :func:`initial_state`: ``b0``, one (empty) history per agent;
- :func:`joint_actions`: the joint action a decision rule ``beta`` takes at each joint type;
- :func:`next_types`: the next stage under those actions,
  ``P'(s', (theta, a, z)) = 1[a = beta(theta)] sum_s P(s, theta) T^a(s, s') O^a(s', z)``,
  clustered without loss (:func:`~decpomdp.planning.bayes.types.cluster_types`), with the
  type each extended history was merged into;
- :func:`type_payoffs`: the Bayesian game's payoffs ``u(theta, a) = P(theta) Q(b_theta, a)``
  for a heuristic ``Q`` over beliefs;
- :func:`rule_stage` and :func:`type_graph`: a policy read off a chain of stages as a
  :class:`~decpomdp.planning.policies.trees.PolicyGraph` whose stage-``t`` nodes are the
  stage-``t`` types.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from decpomdp.budget import Budget, array_bytes
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table
from decpomdp.planning.bayes.types import cluster_types
from decpomdp.planning.policies.trees import PolicyGraph

__all__ = [
    "initial_state",
    "joint_actions",
    "next_types",
    "type_payoffs",
    "rule_stage",
    "type_graph",
]


def initial_state(model: DecPOMDP) -> np.ndarray:
    """``eta_0 = b0``: one (empty) history per agent, ``(1, ..., 1, S)``."""
    return model.b0.reshape((1,) * model.n_agents + (model.n_states,)).astype(float)


def joint_actions(ja: np.ndarray, beta: tuple[np.ndarray, ...], sizes: tuple[int, ...]
                  ) -> np.ndarray:
    """The joint action ``d(theta)`` of each joint type, ``(prod(sizes),)``.

    ``ja`` is :func:`decpomdp.planning.policies.evaluate.joint_action_table` of the action
    sizes; ``beta[k] (sizes[k],)`` agent ``k``'s decision rule over its types.
    """
    tcomp = _type_table(tuple(int(n) for n in sizes))
    return ja[tuple(beta[k][tcomp[:, k]] for k in range(len(sizes)))]


@functools.lru_cache(maxsize=4096)
def _type_table(sizes: tuple[int, ...]) -> np.ndarray:
    """:func:`~decpomdp.models.joint.component_table` of ``sizes``, kept (read-only)."""
    table = component_table(sizes)
    table.setflags(write=False)
    return table


def next_types(
    model: DecPOMDP, P: np.ndarray, actions: np.ndarray, budget: Budget, what: str
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The next stage's distribution over (types, state) under ``actions``, clustered.

    Parameters
    ----------
    model : flat Dec-POMDP.
    P : (n_1, ..., n_n, S) the stage's distribution over (types, state).
    actions : (prod n_k,) the joint action of each joint type (:func:`joint_actions`).
    budget : the memory of the successor's arrays is reserved in it first.
    what : the budget message's name of what is built (``"the stage-3 Bayesian game"``).

    Returns
    -------
    (P', succ) : the next stage ``(n'_1, ..., n'_n, S)``, clustered, and per agent
        ``succ[k] (n_k, |Z^k|)``: the type that type ``tau`` moves to on observation ``z``
        (``-1``: probability zero).
    """
    n, S = model.n_agents, model.n_states
    sizes = P.shape[:-1]
    flat = P.reshape(-1, S)
    # the successor distribution, its transposed copy and clustering's copies
    budget.reserve(
        6 * array_bytes((flat.shape[0], S, model.n_joint_observations)),
        f"{what} ({flat.shape[0]} joint types)",
    )
    nxt = np.empty((flat.shape[0], S, model.n_joint_observations))
    for action in np.unique(actions):
        rows = actions == action
        # sum_s P(s, theta) T^a(s, s') O^a(s', z), for the joint types taking a
        nxt[rows] = (flat[rows] @ model.T[action])[:, :, None] * model.O[action][None]
    # joint observations unravel C-order, last agent fastest (models.joint)
    X = nxt.reshape(tuple(sizes) + (S,) + tuple(model.n_observations))
    del nxt
    axes: list[int] = []
    for k in range(n):
        axes += [k, n + 1 + k]
    # agent k's extended history (type tau, observation z) is pre-type tau * |Z^k| + z
    X = X.transpose(axes + [n]).reshape(
        tuple(sizes[k] * model.n_observations[k] for k in range(n)) + (S,)
    )
    clustered, relabel = cluster_types(X)
    del X
    succ = [relabel[k].reshape(sizes[k], model.n_observations[k]) for k in range(n)]
    return clustered, succ


def type_payoffs(flat: np.ndarray, q: Callable[[np.ndarray], np.ndarray], n_joint_actions: int
                 ) -> np.ndarray:
    """``u(theta, a) = P(theta) q(b_theta)[a]``, ``(n_joint_types, A)``, 0 where ``P(theta) = 0``.

    ``flat (n_joint_types, S)`` is ``P(s, theta)``; ``q`` maps beliefs ``(m, S)`` (the rows
    ``b_theta = P(., theta) / P(theta)`` of the joint types of positive probability, in order)
    to their values ``(m, A)``, e.g. a heuristic ``Q^k(b, .)``.
    """
    prob = flat.sum(axis=1)
    u = np.zeros((flat.shape[0], n_joint_actions))
    live = prob > 0
    u[live] = prob[live, None] * q(flat[live] / prob[live, None])
    return u


def rule_stage(actions: list[np.ndarray], successors: list[np.ndarray], rule: np.ndarray,
               succ: np.ndarray | None, n_next: int, zero_node: bool) -> bool:
    """Append one stage of an agent's type graph; returns whether the next stage has the
    extra node of probability-zero histories.

    The stage's nodes are its types, acting ``rule (n_types,)``, and, when ``zero_node``,
    one more node acting 0 (it continues the histories of probability zero). With
    ``succ (n_types, |Z^k|)`` (the types' successors, ``-1``: probability zero), each node
    moves on observation ``z`` to its successor among the ``n_next`` next types, or to the
    next stage's extra node ``n_next``; ``succ=None`` ends the graph.
    """
    extra = np.zeros(int(zero_node), dtype=np.int64)
    actions.append(np.concatenate([np.asarray(rule, dtype=np.int64), extra]))
    if succ is None:
        return zero_node
    nxt = np.asarray(succ, dtype=np.int64)
    if zero_node:
        nxt = np.vstack([nxt, np.full((1, nxt.shape[1]), -1, dtype=np.int64)])
    successors.append(np.where(nxt < 0, n_next, nxt))
    return bool((nxt < 0).any())


def type_graph(model: DecPOMDP, horizon: int, actions: list[list[np.ndarray]],
               successors: list[list[np.ndarray]]) -> PolicyGraph:
    """The :class:`PolicyGraph` of every agent's stage tables (``actions[k][t]``,
    ``successors[k][t]``, built by :func:`rule_stage`)."""
    return PolicyGraph(
        tuple(tuple(a) for a in actions),
        tuple(tuple(s) for s in successors),
        model.n_actions,
        model.n_observations,
        horizon,
    )
