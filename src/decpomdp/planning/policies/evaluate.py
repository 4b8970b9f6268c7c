"""Exact evaluation of a deterministic joint policy over a finite horizon.

(Monte Carlo evaluation of any policy is :func:`decpomdp.evaluation.evaluate`.)

The value of joint policy ``pi`` from ``b0`` is ``V(pi) = E[sum_{t<H} gamma^t R(a_t, s_t)]``
(Oliehoek, Spaan and Vlassis, JAIR 2008, eq. 2.6). The exact evaluator propagates the
joint distribution ``P(s_t, q^1_t, ..., q^n_t)`` over states and the agents' nodes of the
policy graph (:class:`~decpomdp.planning.policies.trees.PolicyGraph`: observation histories
with equal subtrees merged, the clustered types of a fixed policy) forward, keeping only
the joint nodes of positive probability, so it costs what the policy actually
distinguishes rather than ``prod_k |Z^k|^t`` joint histories.
"""

from __future__ import annotations

import numpy as np

from decpomdp.budget import Budget, array_bytes
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.policies.trees import (
    JointPolicy,
    PolicyGraph,
    extend_history,
    history_offsets,
)

__all__ = [
    "evaluate_policy",
    "stage_rewards",
    "state_distribution",
    "joint_action_table",
]


def joint_action_table(sizes: tuple[int, ...]) -> np.ndarray:
    """Array of shape ``sizes``: entry ``[c_1, ..., c_n]`` is the joint index (``models.joint``)."""
    table = component_table(sizes)
    out = np.empty(tuple(int(s) for s in sizes), dtype=np.int64)
    out[tuple(table.T)] = np.arange(table.shape[0])
    return out


def _discount(model: DecPOMDP, discount: float | None) -> float:
    gamma = model.discount if discount is None else float(discount)
    if not 0.0 <= gamma <= 1.0:
        raise ConfigError(f"discount must lie in [0, 1], got {gamma}")
    return gamma


def _check(model: DecPOMDP, policy: JointPolicy | PolicyGraph) -> None:
    if policy.n_actions != model.n_actions or policy.n_observations != model.n_observations:
        raise ConfigError(
            f"policy for actions {policy.n_actions} / observations {policy.n_observations} "
            f"does not fit model {model.name!r} ({model.n_actions} / {model.n_observations})"
        )


def evaluate_policy(
    model: DecPOMDP,
    policy: JointPolicy | PolicyGraph,
    discount: float | None = None,
    *,
    budget: Budget | None = None,
) -> float:
    """Exact value ``sum_{t<H} gamma^t E[R(a_t, s_t)]`` of ``policy`` from ``b0``.

    Parameters
    ----------
    model : flat Dec-POMDP (``T (A,S,S)``, ``O (A,S,Z)``, ``R (A,S)``, ``b0 (S,)``).
    policy : deterministic joint policy of horizon ``H`` (action tables or a graph).
    discount : ``gamma`` (default: the model's); 1 gives the undiscounted value.
    budget : optional time / memory budget (:class:`~decpomdp.budget.BudgetExceeded`).

    Notes
    -----
    Computed by :func:`stage_rewards`, forward over (state, joint node).
    """
    gamma = _discount(model, discount)
    rewards = stage_rewards(model, policy, budget=budget)
    return float(np.sum(rewards * gamma ** np.arange(policy.horizon)))


def stage_rewards(
    model: DecPOMDP, policy: JointPolicy | PolicyGraph, *, budget: Budget | None = None
) -> np.ndarray:
    """Expected reward ``E[R(a_t, s_t)]`` of each stage ``t < H``, undiscounted: ``(H,)``.

    Propagates ``P(s_t, q^1_t, ..., q^n_t)`` forward, ``q^k_t`` agent ``k``'s node of
    the policy graph (:class:`PolicyGraph`: its histories with equal subtrees merged),
    keeping the joint nodes of positive probability and summing the mass of joint
    histories that reach the same joint node. Two histories in one node act alike
    from then on, so merging them is exact, and the cost is the number of reachable
    joint nodes, not of joint histories (on broadcastChannel's optimal policies, a
    handful per stage instead of ``4^t``). The recursion is eq. 2.6 of Oliehoek,
    Spaan and Vlassis (JAIR 2008) over the nodes instead of the histories.
    """
    model = model.flatten()
    _check(model, policy)
    graph = PolicyGraph.from_policy(policy)
    stage_reward = np.zeros(graph.horizon)
    for t, P, a in _forward(model, graph, budget):
        stage_reward[t] = float(np.einsum("ks,ks->", P, model.R[a]))
    return stage_reward


def state_distribution(
    model: DecPOMDP, policy: JointPolicy | PolicyGraph, *, budget: Budget | None = None
) -> np.ndarray:
    """``(S,)``: the distribution of the state ``s_H`` after the policy's ``H`` steps from ``b0``.

    The same forward propagation as :func:`stage_rewards`, one transition further:
    ``P(s_H = y) = sum_{q, s} P(s_{H-1} = s, q) T[a_q, s, y]``. Where every agent's
    memory is reset at step ``H`` (a policy run in periods on the shared clock), this is
    the start distribution of the next period.
    """
    model = model.flatten()
    _check(model, policy)
    graph = PolicyGraph.from_policy(policy)
    out = np.zeros(model.n_states)
    for t, P, a in _forward(model, graph, budget):
        if t == graph.horizon - 1:
            for action in np.unique(a):
                out += (P[a == action] @ model.T[action]).sum(axis=0)
    return out


def _forward(model: DecPOMDP, graph: PolicyGraph, budget: Budget | None):
    """Yield ``(t, P (K, S), a (K,))`` for each stage ``t < H``: the probability of each
    reachable joint node and state, and the joint node's joint action (:func:`stage_rewards`)."""
    n, S = model.n_agents, model.n_states
    Z = model.n_joint_observations
    ja = joint_action_table(model.n_actions)
    zc = component_table(model.n_observations)  # (Z, n)
    nodes = np.zeros((1, n), dtype=np.int64)
    P = model.b0[None, :].astype(float)
    meter = Meter(budget, every=1)
    for t in range(graph.horizon):
        acts = np.stack([graph.actions[k][t][nodes[:, k]] for k in range(n)], axis=1)
        a = ja[tuple(acts.T)]
        yield t, P, a
        if t == graph.horizon - 1:
            break
        meter.tick("evaluating a policy")
        if budget is not None:
            budget.reserve(3 * array_bytes((P.shape[0], S, Z)), "the policy evaluation")
        nxt = np.empty((P.shape[0], S, Z))
        for action in np.unique(a):
            rows = a == action
            # P(s', z | q) = sum_s P(s, q) T[a, s, s'] O[a, s', z], grouped by joint action
            nxt[rows] = (P[rows] @ model.T[action])[:, :, None] * model.O[action][None]
        mass = nxt.sum(axis=1)  # (K, Z)
        keep_k, keep_z = np.nonzero(mass > 0.0)
        child = np.stack(
            [graph.successors[k][t][nodes[keep_k, k], zc[keep_z, k]] for k in range(n)], axis=1
        )
        nodes, inverse = np.unique(child, axis=0, return_inverse=True)
        P = np.zeros((nodes.shape[0], S))
        np.add.at(P, inverse.reshape(-1), nxt[keep_k, :, keep_z])


def _stage_rewards_by_histories(model: DecPOMDP, policy: JointPolicy) -> np.ndarray:
    """:func:`stage_rewards` by enumerating every joint history of positive probability.

    The evaluator this module had before the policy graphs: ``P(s, h^1, ..., h^n)``
    forward over the joint observation histories themselves (up to ``prod_k |Z^k|^t``
    rows). Kept as the independent reference the tests compare :func:`stage_rewards`
    with; do not use it on long horizons.
    """
    model = model.flatten()
    _check(model, policy)
    n = model.n_agents
    ja = joint_action_table(model.n_actions)
    zc = component_table(model.n_observations)  # (Z, n)
    offsets = [history_offsets(z, policy.horizon) for z in model.n_observations]
    hist = np.zeros((1, n), dtype=np.int64)
    P = model.b0[None, :].copy()
    stage_reward = np.zeros(policy.horizon)
    for t in range(policy.horizon):
        acts = np.stack([policy.actions[k][offsets[k][t] + hist[:, k]] for k in range(n)], axis=1)
        a = ja[tuple(acts.T)]
        stage_reward[t] = float(np.einsum("ks,ks->", P, model.R[a]))
        if t == policy.horizon - 1:
            break
        nxt = np.empty((P.shape[0], model.n_states, model.n_joint_observations))
        for action in np.unique(a):
            rows = a == action
            nxt[rows] = (P[rows] @ model.T[action])[:, :, None] * model.O[action][None]
        mass = nxt.sum(axis=1)  # (K, Z)
        keep_k, keep_z = np.nonzero(mass > 0.0)
        P = nxt[keep_k, :, keep_z]
        hist = np.stack(
            [
                extend_history(hist[keep_k, k], zc[keep_z, k], model.n_observations[k])
                for k in range(n)
            ],
            axis=1,
        )
    return stage_reward
