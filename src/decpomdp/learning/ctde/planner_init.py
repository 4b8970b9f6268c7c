"""The ctde learner's optional start from a planner's policy: ``CtdeConfig(planner_init=...)``.

With ``planner_init="mbdp"`` or ``"controllers"`` each agent's memory is the planner's own
nodes, and its actor starts on the planner's actions (docs/ctde.md, "Starting from a
planner"):

- ``mbdp``: MBDP (``max_trees = planner_size``, seed 0, at most :data:`MBDP_WORK_LIMIT`
  belief backups, the suite's budget; refused where a backup would choose among more than
  :data:`MBDP_MAX_COMBINATIONS` subtrees, as the suite refuses it) at the learning
  episode's horizon and the learner's discount. Its policy graph's nodes, numbered stage
  by stage from the root (memory 0), are the memories; a node's successor on the agent's
  own observation is its next memory, whatever the own action, and a last-stage node
  keeps itself, as :class:`~decpomdp.planning.policies.trees.PolicyGraph` does past its
  horizon;
- ``controllers``: the controllers planner (``n_nodes = planner_size``, seed 0, two agents)
  at the learner's discount, made deterministic: each node's likeliest next node on each
  own observation, the likeliest start node renumbered 0, each node's likeliest action.

``θ_k[m, a]`` starts at ``planner_margin`` on the planner's action at node ``m`` and 0
elsewhere, so the untrained actor plays the planner's action with probability
``e^κ / (e^κ + |A_k| - 1)``; learning then moves it like any other ``θ``.
"""

from __future__ import annotations

import numpy as np

from decpomdp.errors import ConfigError

__all__ = ["graph_memory", "controller_memory", "planner_memory", "MBDP_WORK_LIMIT",
           "MBDP_MAX_COMBINATIONS"]

#: MBDP's work budget for a start (belief backups; the suite's MBDP rows have the same):
#: where it runs out, MBDP completes its policy greedily, as it does in the suite.
MBDP_WORK_LIMIT = 5_000_000
#: The largest ``K^|Z_k|`` subtree choices of one MBDP backup a start runs (the suite's cap).
MBDP_MAX_COMBINATIONS = 20_000


def graph_memory(graph, n_actions: np.ndarray, n_observations: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A :class:`~decpomdp.planning.policies.trees.PolicyGraph` as the ctde memory table:
    ``(transitions (n, M, L), memories (n,), actions (n, M))`` with node ``j`` of stage
    ``t`` at memory ``offset_t + j`` (the root at 0), ``actions[k, m]`` its action (0 past an
    agent's memories)."""
    n = len(n_actions)
    memories = np.array([sum(graph.n_nodes(k)) for k in range(n)], dtype=np.int64)
    M, L = int(memories.max()), int((n_actions * n_observations).max())
    transitions = np.zeros((n, M, L), dtype=np.int64)
    actions = np.zeros((n, M), dtype=np.int64)
    for k in range(n):
        Z = int(n_observations[k])
        sizes = graph.n_nodes(k)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        for t, size in enumerate(sizes):
            rows = offsets[t] + np.arange(size)
            actions[k, rows] = graph.actions[k][t]
            if t + 1 < graph.horizon:
                nxt = offsets[t + 1] + np.asarray(graph.successors[k][t])  # (size, Z)
            else:
                nxt = np.repeat(rows[:, None], Z, axis=1)
            # the same next memory after every own action: the graph reads observations only
            transitions[k, rows, : int(n_actions[k]) * Z] = np.tile(nxt, int(n_actions[k]))
    return transitions, memories, actions


def controller_memory(psi, eta, iota, n_actions: np.ndarray, n_observations: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stochastic controllers (``psi`` ``(N, A)``, ``eta`` ``(N, Z, N)``, ``iota`` ``(N,)``
    per agent) made deterministic as the ctde memory table (the likeliest start node is
    memory 0; ties go to the lowest index): ``(transitions, memories, actions)``."""
    n = len(n_actions)
    memories = np.array([np.asarray(p).shape[0] for p in psi], dtype=np.int64)
    M, L = int(memories.max()), int((n_actions * n_observations).max())
    transitions = np.zeros((n, M, L), dtype=np.int64)
    actions = np.zeros((n, M), dtype=np.int64)
    for k in range(n):
        N, Z = int(memories[k]), int(n_observations[k])
        start = int(np.argmax(iota[k]))
        order = [start] + [q for q in range(N) if q != start]  # memory -> controller node
        place = np.empty(N, dtype=np.int64)
        place[order] = np.arange(N)                          # controller node -> memory
        nxt = place[np.argmax(np.asarray(eta[k]), axis=2)][order]   # (N, Z) in memories
        actions[k, :N] = np.argmax(np.asarray(psi[k]), axis=1)[order]
        transitions[k, :N, : int(n_actions[k]) * Z] = np.tile(nxt, int(n_actions[k]))
    return transitions, memories, actions


def planner_memory(flat, config, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``config.planner_init``'s planner on ``flat`` at discount ``gamma``: ``(transitions,
    memories, theta_start (n, M, A))``; refused with the planner's reason before it runs."""
    from decpomdp.planning import plan
    from decpomdp.planning.registry import get_planner

    name = config.planner_init
    if name == "mbdp":
        options = {"max_trees": config.planner_size, "work_limit": MBDP_WORK_LIMIT}
        caps = {"max_trees": config.planner_size, "max_combinations": MBDP_MAX_COMBINATIONS}
    else:  # "controllers" (CtdeConfig admits no other)
        options = caps = {"n_nodes": config.planner_size}
    reason = get_planner(name).applicable(flat, (config.episode, gamma), caps)
    if reason is not None:
        raise ConfigError(f"planner_init={name!r} on {flat.name!r}: {reason}")
    n_actions = np.asarray(flat.n_actions, dtype=np.int64)
    n_obs = np.asarray(flat.n_observations, dtype=np.int64)
    policy = plan(flat, config.episode, name, discount=gamma, seed=0, **options).policy
    if name == "mbdp":
        transitions, memories, actions = graph_memory(policy.to_policy_graph(), n_actions, n_obs)
    else:
        transitions, memories, actions = controller_memory(policy.psi, policy.eta, policy.iota,
                                                           n_actions, n_obs)
    theta = np.zeros((len(n_actions), int(memories.max()), int(n_actions.max())))
    for k in range(len(n_actions)):
        rows = np.arange(int(memories[k]))
        theta[k, rows, actions[k, rows]] = config.planner_margin
    return transitions, memories, theta
