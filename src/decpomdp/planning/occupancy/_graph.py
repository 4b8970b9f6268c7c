"""FB-HSVI's policy as a graph over the types (private to
:mod:`~decpomdp.planning.occupancy.search`).

The lower bound's policy is the chain of stages from ``b0`` (:meth:`_Search.chain
<decpomdp.planning.occupancy._search._Search.chain>`): each stage's decision rule with the
successor tables of its types, down to a last-stage rule, a blind joint action, or the
two-stage game's trees. Agent ``k``'s stage-``t`` nodes are the types of the stage-``t``
occupancy state, acting by its decision rule and moving on each observation to the type its
extended history was merged into (:func:`~decpomdp.planning.bayes.stages.rule_stage`);
histories of probability zero go to an extra node acting 0 from then on. A blind stage and
the stages after it act the blind joint action's component (one node per stage after it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from decpomdp.models import DecPOMDP
from decpomdp.planning.bayes.stages import rule_stage, type_graph
from decpomdp.planning.policies.trees import PolicyGraph


def policy_graph(model: DecPOMDP, horizon: int, stages: list[tuple[Any, str, Any]],
                 acomp: np.ndarray) -> PolicyGraph:
    """The policy of the chain ``stages`` (``(node, kind, payload)`` per stage; module
    docstring) as a :class:`PolicyGraph` whose stage-``t`` nodes are the types."""
    n = model.n_agents
    actions: list[list[np.ndarray]] = [[] for _ in range(n)]
    successors: list[list[np.ndarray]] = [[] for _ in range(n)]
    for k in range(n):
        _agent_graph(stages, k, model.n_observations[k], horizon, acomp, actions[k],
                     successors[k])
    return type_graph(model, horizon, actions, successors)


def _agent_graph(stages: list[tuple[Any, str, Any]], k: int, Zk: int, H: int,
                 acomp: np.ndarray, actions: list[np.ndarray], successors: list[np.ndarray]
                 ) -> None:
    """Agent ``k``'s stage actions and successor tables of :func:`policy_graph`, appended."""
    zero_node = False  # whether this stage has the extra node of probability-zero histories
    for t, (node, kind, payload) in enumerate(stages):
        if kind == "blind":
            a = int(acomp[payload, k])
            width = node.sizes[k] + int(zero_node)
            for u in range(t, H):
                actions.append(np.full(width if u == t else 1, a, dtype=np.int64))
                if u + 1 < H:
                    successors.append(np.zeros((width if u == t else 1, Zk), dtype=np.int64))
            return
        if kind == "tree":
            _tree_stages(payload, k, node.sizes[k], Zk, zero_node, actions, successors)
            return
        if kind == "rule":
            rule_stage(actions, successors, payload[k], None, 0, zero_node)
            return
        zero_node = rule_stage(actions, successors, payload.beta[k], payload.succ[k],
                               payload.child.sizes[k], zero_node)


def _tree_stages(trees: tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]], k: int,
                 n_types: int, Zk: int, zero_node: bool, actions: list[np.ndarray],
                 successors: list[np.ndarray]) -> None:
    """Agent ``k``'s last two stages from the two-stage game's trees ``(now, later)``: type
    ``tau`` acts ``now[k][tau]`` and moves on ``z`` to node ``tau |Z^k| + z``, which acts
    ``later[k][tau, z]`` (the extra node of probability-zero histories to one more node)."""
    now, later = trees
    n_next = n_types * Zk
    succ = np.arange(n_next, dtype=np.int64).reshape(n_types, Zk)
    zero_node = rule_stage(actions, successors, now[k], succ, n_next, zero_node)
    rule_stage(actions, successors, np.asarray(later[k]).reshape(-1), None, 0, zero_node)
