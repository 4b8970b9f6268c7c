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
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from decpomdp._atomic import atomic_write_text

__all__ = [
    "JointPolicy",
    "history_offsets",
    "extend_history",
    "n_histories",
    "save_policy",
    "load_policy",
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


@dataclass(frozen=True, eq=False)
class JointPolicy:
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
                raise ValueError(
                    f"agent {k}: action table has shape {table.shape}, expected ({expected},) "
                    f"for horizon {self.horizon} and {self.n_observations[k]} observations"
                )
            if table.size and (table.min() < 0 or table.max() >= self.n_actions[k]):
                raise ValueError(f"agent {k}: actions must lie in [0, {self.n_actions[k]})")
            table.flags.writeable = False
            tables.append(table)
        if len(tables) != len(self.n_actions):
            raise ValueError(f"{len(tables)} action tables for {len(self.n_actions)} agents")
        set_(self, "actions", tuple(tables))

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return len(self.actions)

    def stage_actions(self, agent: int, t: int) -> np.ndarray:
        """Agent ``agent``'s actions for every history of length ``t``: ``(|Z^k|^t,)``."""
        off = history_offsets(self.n_observations[agent], self.horizon)
        return self.actions[agent][off[t] : off[t + 1]]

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


def save_policy(path: str | os.PathLike, record: dict[str, Any]) -> None:
    """Write ``record`` as JSON atomically (:mod:`decpomdp._atomic`)."""
    atomic_write_text(path, json.dumps(record, indent=1) + "\n")


def load_policy(path: str | os.PathLike) -> JointPolicy:
    """Read a policy written by :func:`save_policy` (its ``"policy"`` entry, or the whole file)."""
    with open(path) as handle:
        data = json.load(handle)
    return JointPolicy.from_dict(data.get("policy", data))
