"""Deterministic finite-horizon joint policies: one policy tree per agent, as action tables.

Agent ``k``'s policy tree for horizon ``H`` maps each of its observation histories
``(z^k_1, ..., z^k_t)``, ``t < H``, to an action (its own past actions are implied
by the tree, so observation histories suffice; Oliehoek, Spaan and Vlassis, JAIR
2008, section 2). The compact form is one integer table per agent:

- the histories of length ``t`` are numbered ``0 .. |Z^k|^t - 1`` with the latest
  observation varying fastest: extending history ``h`` by observation ``z`` gives
  ``h * |Z^k| + z`` (:func:`extend_history`);
- ``actions[k][history_offsets(|Z^k|, H)[t] + h]`` is the action after history
  ``h`` of length ``t``.

Tables grow as ``|Z^k|^t``. A :class:`PolicyGraph` stores the same policy with its
identical subtrees shared: per agent and stage, a list of nodes, each with an
action and, per observation, the node it moves to (the form GMAA*-ICE's clustered
types give directly, and the one the evaluator propagates over). It reaches
horizons whose tables could never be written out (broadcastChannel at 100).

Both implement :class:`decpomdp.policy.Policy` (reset / act / observe): agent ``k``
keeps its own history index (tables) or node (graph) and moves on with its own
observation only, so a planner's policy is scored by :func:`decpomdp.evaluation.evaluate`
as it is.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from decpomdp._atomic import atomic_write_text
from decpomdp.errors import ConfigError

__all__ = [
    "JointPolicy",
    "PolicyGraph",
    "history_offsets",
    "extend_history",
    "n_histories",
    "save_policy",
    "load_policy",
    "concatenate",
    "truncate",
]


def history_offsets(n_obs: int, horizon: int) -> np.ndarray:
    """Start of each stage's block in an action table: ``offsets[t] = sum_{u<t} n_obs^u``.

    Returns ``(horizon + 1,)`` int64; ``offsets[horizon]`` is the table's length.
    """
    sizes = [int(n_obs) ** t for t in range(horizon)]
    return np.concatenate([[0], np.cumsum(sizes, dtype=np.int64)]).astype(np.int64)


def n_histories(n_obs: int, t: int) -> int:
    """Number of observation histories of length ``t``: ``n_obs ** t``."""
    return int(n_obs) ** int(t)


def extend_history(history: np.ndarray | int, obs: np.ndarray | int, n_obs: int) -> np.ndarray:
    """Index of history ``history`` extended by observation ``obs`` (latest fastest)."""
    return np.asarray(history, dtype=np.int64) * int(n_obs) + np.asarray(obs, dtype=np.int64)


class _FollowsTree:
    """The :class:`~decpomdp.policy.Policy` methods of a deterministic finite-horizon policy.

    The episode's position lives in ``_t`` (the step) and ``_where`` (per agent, the
    history index of a table or the node of a graph), set on the frozen dataclass with
    ``object.__setattr__``: it is scratch state of the episode being run, not part of
    the policy (equality is identity: ``eq=False``).
    """

    horizon: int
    n_observations: tuple[int, ...]
    _t: int  # set by reset(), which the dataclasses' __post_init__ calls
    _where: list[int]
    _offsets: list[np.ndarray]  # JointPolicy: each agent's stage offsets (__post_init__)

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return len(self.n_observations)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Every agent back to the empty history (``rng`` unused: the policy is deterministic)."""
        object.__setattr__(self, "_t", 0)
        object.__setattr__(self, "_where", [0] * self.n_agents)

    def act(self, u: np.ndarray | None = None) -> np.ndarray:
        """Each agent's action at its history, ``(n_agents,)`` (``u`` unused)."""
        t, where = self._t, self._where
        if t >= self.horizon:
            raise ConfigError(
                f"a policy of horizon {self.horizon} cannot act at step {t}; "
                f"evaluate it for at most {self.horizon} steps"
            )
        return np.array(
            [self._action_at(k, t, where[k]) for k in range(self.n_agents)], dtype=np.int64
        )

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        """Agent ``k`` extends its own history by ``observations[k]``."""
        t, where = self._t, self._where
        for k in range(self.n_agents):
            where[k] = self._next_at(k, t, where[k], int(observations[k]))
        object.__setattr__(self, "_t", t + 1)

    def _action_at(self, k: int, t: int, where: int) -> int:  # pragma: no cover - abstract
        raise NotImplementedError

    def _next_at(self, k: int, t: int, where: int, z: int) -> int:  # pragma: no cover
        raise NotImplementedError


@dataclass(frozen=True, eq=False)
class JointPolicy(_FollowsTree):
    """A deterministic joint policy for horizon ``H``: one action table per agent.

    Attributes
    ----------
    actions : tuple of (sum_{t<H} |Z^k|^t,) int64
        ``actions[k][offsets_k[t] + h]``: agent ``k``'s action after its
        observation history ``h`` of length ``t``.
    n_actions, n_observations : tuple of int
        The individual sizes of the model the policy is for.
    horizon : int
        ``H``.
    """

    actions: tuple[np.ndarray, ...]
    n_actions: tuple[int, ...]
    n_observations: tuple[int, ...]
    horizon: int

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "n_actions", tuple(int(n) for n in self.n_actions))
        set_(self, "n_observations", tuple(int(n) for n in self.n_observations))
        set_(self, "horizon", int(self.horizon))
        tables = []
        for k, table in enumerate(self.actions):
            table = np.array(table, dtype=np.int64, copy=True)
            expected = int(history_offsets(self.n_observations[k], self.horizon)[-1])
            if table.shape != (expected,):
                raise ConfigError(
                    f"agent {k}: action table has shape {table.shape}, expected ({expected},) "
                    f"for horizon {self.horizon} and {self.n_observations[k]} observations"
                )
            if table.size and (table.min() < 0 or table.max() >= self.n_actions[k]):
                raise ConfigError(f"agent {k}: actions must lie in [0, {self.n_actions[k]})")
            table.flags.writeable = False
            tables.append(table)
        if len(tables) != len(self.n_actions):
            raise ConfigError(f"{len(tables)} action tables for {len(self.n_actions)} agents")
        set_(self, "actions", tuple(tables))
        set_(self, "_offsets", [history_offsets(z, self.horizon) for z in self.n_observations])
        self.reset()

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return len(self.actions)

    def stage_actions(self, agent: int, t: int) -> np.ndarray:
        """Agent ``agent``'s actions for every history of length ``t``: ``(|Z^k|^t,)``."""
        off = history_offsets(self.n_observations[agent], self.horizon)
        return self.actions[agent][off[t] : off[t + 1]]

    def _action_at(self, k: int, t: int, where: int) -> int:
        return int(self.actions[k][self._offsets[k][t] + where])

    def _next_at(self, k: int, t: int, where: int, z: int) -> int:
        return int(extend_history(where, z, self.n_observations[k]))

    def action(self, agent: int, observations: tuple[int, ...] | list[int]) -> int:
        """Agent ``agent``'s action after the observation sequence ``observations``."""
        h = 0
        for z in observations:
            h = int(extend_history(h, z, self.n_observations[agent]))
        return int(self.stage_actions(agent, len(observations))[h])

    @classmethod
    def constant(cls, model: Any, horizon: int, actions: tuple[int, ...]) -> JointPolicy:
        """The open-loop policy in which agent ``k`` always takes ``actions[k]``."""
        tables = tuple(
            np.full(int(history_offsets(z, horizon)[-1]), a, dtype=np.int64)
            for z, a in zip(model.n_observations, actions)
        )
        return cls(tables, model.n_actions, model.n_observations, horizon)

    @classmethod
    def from_stages(
        cls,
        stages: list[tuple[np.ndarray, ...]],
        n_actions: tuple[int, ...],
        n_observations: tuple[int, ...],
    ) -> JointPolicy:
        """Build from ``stages[t][k]``, agent ``k``'s actions ``(|Z^k|^t,)`` at stage ``t``."""
        n = len(n_actions)
        tables = tuple(
            np.concatenate([np.asarray(st[k], np.int64) for st in stages]) for k in range(n)
        )
        return cls(tables, n_actions, n_observations, len(stages))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (``actions[k][t]`` is the stage-``t`` list of agent ``k``)."""
        return {
            "horizon": self.horizon,
            "n_actions": list(self.n_actions),
            "n_observations": list(self.n_observations),
            "actions": [
                [self.stage_actions(k, t).tolist() for t in range(self.horizon)]
                for k in range(self.n_agents)
            ],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JointPolicy:
        """Inverse of :meth:`to_dict`."""
        tables = tuple(
            np.concatenate([np.asarray(s, dtype=np.int64) for s in stages])
            if stages
            else np.zeros(0, np.int64)
            for stages in data["actions"]
        )
        return cls(tables, tuple(data["n_actions"]), tuple(data["n_observations"]), data["horizon"])


@dataclass(frozen=True, eq=False)
class PolicyGraph(_FollowsTree):
    """A deterministic joint policy for horizon ``H`` with shared subtrees (a layered graph).

    Attributes
    ----------
    actions : per agent ``k``, per stage ``t < H``: ``(n^k_t,)`` int64, the action of each
        node; stage 0 has one node (the root).
    successors : per agent ``k``, per stage ``t < H - 1``: ``(n^k_t, |Z^k|)`` int64, the
        stage-``t + 1`` node reached from each node on each observation.
    n_actions, n_observations : the individual sizes of the model the policy is for.
    horizon : ``H``.

    Agent ``k`` after observations ``z_1 .. z_t`` is in the node reached from the root
    along them and takes its action; histories that reach the same node have the same
    subtree, so the graph is the policy tree with equal subtrees merged.
    """

    actions: tuple[tuple[np.ndarray, ...], ...]
    successors: tuple[tuple[np.ndarray, ...], ...]
    n_actions: tuple[int, ...]
    n_observations: tuple[int, ...]
    horizon: int

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "n_actions", tuple(int(n) for n in self.n_actions))
        set_(self, "n_observations", tuple(int(n) for n in self.n_observations))
        set_(self, "horizon", int(self.horizon))
        n, H = len(self.n_actions), self.horizon
        if len(self.actions) != n or len(self.successors) != n:
            raise ConfigError(f"graph has {len(self.actions)} agents' actions for {n} agents")
        acts_out, succ_out = [], []
        for k in range(n):
            acts = [np.array(a, dtype=np.int64, copy=True).reshape(-1) for a in self.actions[k]]
            succ = [np.array(x, dtype=np.int64, copy=True) for x in self.successors[k]]
            if len(acts) != H or len(succ) != max(H - 1, 0):
                raise ConfigError(
                    f"agent {k}: {len(acts)} action stages and {len(succ)} successor stages "
                    f"for horizon {H} (expected {H} and {max(H - 1, 0)})"
                )
            if H and acts[0].size != 1:
                raise ConfigError(f"agent {k}: stage 0 must have one node, has {acts[0].size}")
            for t, a in enumerate(acts):
                if a.size and (a.min() < 0 or a.max() >= self.n_actions[k]):
                    raise ConfigError(f"agent {k}, stage {t}: actions must lie in [0, "
                                     f"{self.n_actions[k]})")
                a.flags.writeable = False
            for t, x in enumerate(succ):
                shape = (acts[t].size, self.n_observations[k])
                if x.shape != shape:
                    raise ConfigError(f"agent {k}, stage {t}: successors have shape {x.shape}, "
                                     f"expected {shape}")
                if x.size and (x.min() < 0 or x.max() >= acts[t + 1].size):
                    raise ConfigError(f"agent {k}, stage {t}: successors must lie in [0, "
                                     f"{acts[t + 1].size})")
                x.flags.writeable = False
            acts_out.append(tuple(acts))
            succ_out.append(tuple(succ))
        set_(self, "actions", tuple(acts_out))
        set_(self, "successors", tuple(succ_out))
        self.reset()

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return len(self.actions)

    def n_nodes(self, agent: int) -> list[int]:
        """Nodes of agent ``agent`` per stage."""
        return [int(a.size) for a in self.actions[agent]]

    def table_size(self) -> int:
        """Entries the action tables of :meth:`to_policy` would hold (Python int, exact)."""
        return sum(sum(int(z) ** t for t in range(self.horizon)) for z in self.n_observations)

    def _action_at(self, k: int, t: int, where: int) -> int:
        return int(self.actions[k][t][where])

    def _next_at(self, k: int, t: int, where: int, z: int) -> int:
        if t + 1 < self.horizon:
            return int(self.successors[k][t][where, z])
        return where

    def action(self, agent: int, observations: tuple[int, ...] | list[int]) -> int:
        """Agent ``agent``'s action after the observation sequence ``observations``."""
        node = 0
        for t, z in enumerate(observations):
            node = int(self.successors[agent][t][node, int(z)])
        return int(self.actions[agent][len(observations)][node])

    @classmethod
    def from_policy(cls, policy: JointPolicy | PolicyGraph) -> PolicyGraph:
        """The graph of a table policy: equal subtrees merged, stage by stage from the last.

        A history's node is identified by its action and its children's nodes, so two
        histories share a node exactly when their subtrees are equal.
        """
        if isinstance(policy, PolicyGraph):
            return policy
        H = policy.horizon
        acts_all, succ_all = [], []
        for k in range(policy.n_agents):
            Z = policy.n_observations[k]
            child: np.ndarray | None = None  # node of each history of the next stage
            acts: list[np.ndarray] = []
            succ: list[np.ndarray] = []
            for t in range(H - 1, -1, -1):
                a = policy.stage_actions(k, t)
                if child is None:
                    key = a[:, None]
                else:
                    key = np.concatenate([a[:, None], child.reshape(-1, Z)], axis=1)
                uniq, first, inverse = np.unique(
                    key, axis=0, return_index=True, return_inverse=True
                )
                # number nodes in order of their first history, so that the root is node 0
                rank = np.empty(first.size, dtype=np.int64)
                rank[np.argsort(first, kind="stable")] = np.arange(first.size)
                order = np.argsort(rank)
                acts.append(uniq[order, 0])
                if child is not None:
                    succ.append(uniq[order, 1:])
                child = rank[inverse.reshape(-1)]
            acts.reverse()
            succ.reverse()
            acts_all.append(tuple(acts))
            succ_all.append(tuple(succ))
        return cls(
            tuple(acts_all), tuple(succ_all), policy.n_actions, policy.n_observations, H
        )

    def to_policy(self) -> JointPolicy:
        """The same policy as action tables (``|Z^k|^t`` entries per stage: small horizons)."""
        tables = []
        for k in range(self.n_agents):
            node = np.zeros(1, dtype=np.int64)
            parts = []
            for t in range(self.horizon):
                parts.append(self.actions[k][t][node])
                if t + 1 < self.horizon:
                    node = self.successors[k][t][node].reshape(-1)  # history h * Z + z
            tables.append(np.concatenate(parts) if parts else np.zeros(0, np.int64))
        return JointPolicy(tuple(tables), self.n_actions, self.n_observations, self.horizon)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description: ``graph.actions[k][t]``, ``graph.successors[k][t]``."""
        return {
            "horizon": self.horizon,
            "n_actions": list(self.n_actions),
            "n_observations": list(self.n_observations),
            "graph": {
                "actions": [[a.tolist() for a in acts] for acts in self.actions],
                "successors": [[x.tolist() for x in succ] for succ in self.successors],
            },
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PolicyGraph:
        """Inverse of :meth:`to_dict`."""
        H = int(data["horizon"])
        Zs = data["n_observations"]
        acts = tuple(tuple(np.asarray(a, np.int64) for a in agent)
                     for agent in data["graph"]["actions"])
        succ = tuple(
            tuple(np.asarray(x, np.int64).reshape(-1, int(Zs[k])) for x in agent)
            for k, agent in enumerate(data["graph"]["successors"])
        )
        return cls(acts, succ, tuple(data["n_actions"]), tuple(Zs), H)


def concatenate(graphs: list[PolicyGraph] | tuple[PolicyGraph, ...]) -> PolicyGraph:
    """The graphs run one after another, every agent's memory reset between two of them.

    Stage ``t`` of the result is stage ``t - H_0 - ... - H_{j-1}`` of graph ``j``; after the
    last stage of graph ``j`` every node moves, on every observation, to the root of graph
    ``j + 1``. The agents share the clock, so they all reset at the same step: the result
    is a decentralized policy of horizon ``sum_j H_j`` (a periodic policy when the graphs
    are equal).
    """
    if not graphs:
        raise ConfigError("concatenate needs at least one policy graph")
    first = graphs[0]
    for g in graphs[1:]:
        if (g.n_actions, g.n_observations) != (first.n_actions, first.n_observations):
            raise ConfigError("concatenate: the graphs are for different models")
    acts_all, succ_all = [], []
    for k in range(first.n_agents):
        acts: list[np.ndarray] = []
        succ: list[np.ndarray] = []
        for j, g in enumerate(graphs):
            acts += list(g.actions[k])
            succ += list(g.successors[k])
            if j + 1 < len(graphs):  # the last stage's nodes all go to the next root
                succ.append(np.zeros((g.actions[k][-1].size, g.n_observations[k]), np.int64))
        acts_all.append(tuple(acts))
        succ_all.append(tuple(succ))
    return PolicyGraph(tuple(acts_all), tuple(succ_all), first.n_actions, first.n_observations,
                       sum(g.horizon for g in graphs))


def truncate(graph: PolicyGraph, horizon: int) -> PolicyGraph:
    """The first ``horizon`` stages of ``graph`` (``1 <= horizon <= graph.horizon``)."""
    if not 1 <= int(horizon) <= graph.horizon:
        raise ConfigError(f"truncate: horizon must lie in [1, {graph.horizon}], got {horizon}")
    H = int(horizon)
    return PolicyGraph(tuple(a[:H] for a in graph.actions),
                       tuple(s[:H - 1] for s in graph.successors),
                       graph.n_actions, graph.n_observations, H)


def save_policy(path: str | os.PathLike, record: dict[str, Any]) -> None:
    """Write ``record`` as JSON atomically (:mod:`decpomdp._atomic`)."""
    atomic_write_text(path, json.dumps(record, indent=1) + "\n")


def load_policy(path: str | os.PathLike) -> JointPolicy | PolicyGraph:
    """Read a policy written by :func:`save_policy` (its ``"policy"`` entry, or the whole file).

    Action tables give a :class:`JointPolicy`, a ``"graph"`` entry a :class:`PolicyGraph`.
    """
    with open(path) as handle:
        data = json.load(handle)
    data = data.get("policy", data)
    if "graph" in data:
        return PolicyGraph.from_dict(data)
    return JointPolicy.from_dict(data)
