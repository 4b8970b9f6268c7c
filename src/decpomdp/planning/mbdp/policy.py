"""The MBDP policy: per stage and agent a few kept trees, its file format and its exact value.

An :class:`MBDPPolicy` stores, per stage ``t`` and agent ``k``, the action of each kept
tree and the table ``(tree, own observation) -> tree of stage t + 1``: ``O(H K |Z^k|)``
numbers for a depth-``H`` joint policy, whatever ``H`` (the planner is
:func:`decpomdp.planning.mbdp.planner.mbdp`). This module holds what needs only the policy and a
model:

* its JSON record (:meth:`MBDPPolicy.to_dict` / :meth:`MBDPPolicy.from_dict`,
  :func:`save_mbdp_policy`, :func:`load_mbdp_policy`) and the conversions to the other
  policy forms (:class:`~decpomdp.planning.policies.trees.JointPolicy`,
  :class:`~decpomdp.planning.policies.trees.PolicyGraph`);
* its exact value by forward propagation of the joint-tree/state distribution
  (:func:`occupancy`, :func:`mbdp_stage_rewards`, :func:`evaluate_mbdp`), never by
  enumerating histories.

The one Monte Carlo path, :func:`decpomdp.evaluation.evaluate`, scores an
:class:`MBDPPolicy` as any other :class:`~decpomdp.policy.Policy`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from typing import Any

import numpy as np

from decpomdp._atomic import atomic_write_text
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table, n_joint
from decpomdp.planning.policies.acting import register_kind
from decpomdp.planning.policies.evaluate import joint_action_table
from decpomdp.planning.policies.trees import JointPolicy, PolicyGraph, history_offsets

__all__ = [
    "MBDPPolicy",
    "evaluate_mbdp",
    "mbdp_stage_rewards",
    "occupancy",
    "save_mbdp_policy",
    "load_mbdp_policy",
]

#: Largest action table :meth:`MBDPPolicy.to_joint_policy` builds (entries per agent).
_MAX_EXPANDED = 2_000_000


class MBDPPolicy:
    """A depth-``H`` joint policy of kept trees: an action per tree and its observation table.

    Agent ``k`` starts in tree ``start[k]`` of stage 0; in tree ``q`` of stage ``t`` it takes
    ``actions[t][k][q]``, and after its own observation ``z`` it moves to tree
    ``next[t][k][q, z]`` of stage ``t + 1``. Implements :class:`decpomdp.policy.Policy`
    (deterministic: :meth:`act` ignores its uniforms).

    Parameters
    ----------
    actions : ``actions[t][k]``: ``(K_t^k,)`` int64, ``t < H``.
    next : ``next[t][k]``: ``(K_t^k, |Z^k|)`` int64 in ``[0, K_{t+1}^k)``, ``t < H - 1``.
    start : ``(n,)`` agent ``k``'s tree at stage 0.
    n_actions, n_observations : the individual sizes of the model.
    """

    def __init__(
        self,
        actions: list | tuple,
        next: list | tuple,  # noqa: A002 (the paper's word)
        start: list | tuple | np.ndarray,
        n_actions: tuple[int, ...],
        n_observations: tuple[int, ...],
    ):
        self.n_actions = tuple(int(a) for a in n_actions)
        self.n_observations = tuple(int(z) for z in n_observations)
        H = len(actions)
        if H < 1:
            raise ConfigError("an MBDP policy needs at least one stage")
        if len(next) != H - 1:
            raise ConfigError(
                f"next: {len(next)} stages of tables for {H} stages (expected {H - 1})"
            )
        self.actions = tuple(tuple(_frozen(a) for a in stage) for stage in actions)
        self.next = tuple(tuple(_frozen(m) for m in stage) for stage in next)
        self.start = tuple(int(q) for q in np.asarray(start).ravel())
        self._validate()
        self._t = 0
        self._nodes = np.array(self.start, dtype=np.int64)

    def _validate(self) -> None:
        """Raise :class:`ConfigError` unless every table fits its stage, agent and model."""
        n = len(self.n_actions)
        if len(self.start) != n or any(len(stage) != n for stage in self.actions + self.next):
            raise ConfigError(f"every stage and start must have one entry per agent ({n})")
        for t, stage in enumerate(self.actions):
            for k, acts in enumerate(stage):
                if acts.ndim != 1 or acts.size < 1:
                    raise ConfigError(f"actions[{t}][{k}] must be a non-empty 1-D array")
                if acts.min() < 0 or acts.max() >= self.n_actions[k]:
                    raise ConfigError(f"actions[{t}][{k}] must lie in [0, {self.n_actions[k]})")
        for t, stage in enumerate(self.next):
            for k, table in enumerate(stage):
                shape = (self.actions[t][k].size, self.n_observations[k])
                if table.shape != shape:
                    raise ConfigError(f"next[{t}][{k}] has shape {table.shape}, expected {shape}")
                if table.min() < 0 or table.max() >= self.actions[t + 1][k].size:
                    raise ConfigError(
                        f"next[{t}][{k}] must lie in [0, {self.actions[t + 1][k].size})"
                    )
        for k, q in enumerate(self.start):
            if not 0 <= q < self.actions[0][k].size:
                raise ConfigError(f"start[{k}] = {q} is not a tree of stage 0")

    # -- sizes -------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return len(self.n_actions)

    @property
    def horizon(self) -> int:
        """``H``: the number of stages."""
        return len(self.actions)

    def n_trees(self, t: int) -> tuple[int, ...]:
        """``(K_t^1, ..., K_t^n)``: trees kept per agent at stage ``t``."""
        return tuple(int(a.size) for a in self.actions[t])

    # -- the Policy protocol -----------------------------------------------
    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Start an episode: every agent in its stage-0 tree (``rng``: unused, deterministic)."""
        self._t = 0
        self._nodes = np.array(self.start, dtype=np.int64)

    def act(self, u: np.ndarray | None = None) -> np.ndarray:
        """``(n,)`` actions of the agents' current trees (``u`` is ignored: deterministic)."""
        if self._t >= self.horizon:
            raise ConfigError(
                f"a policy of horizon {self.horizon} cannot act at step {self._t}; "
                f"evaluate it for at most {self.horizon} steps"
            )
        return np.array(
            [self.actions[self._t][k][q] for k, q in enumerate(self._nodes)], dtype=np.int64
        )

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        """Agent ``k`` moves to ``next[t][k][q^k, observations[k]]`` (its own entry only)."""
        if self._t < self.horizon - 1:
            self._nodes = np.array(
                [self.next[self._t][k][q, int(observations[k])] for k, q in enumerate(self._nodes)],
                dtype=np.int64,
            )
        self._t += 1

    # -- conversions -------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (``kind: "mbdp"``); :meth:`from_dict` is its inverse."""
        return {
            "kind": "mbdp",
            "horizon": self.horizon,
            "n_actions": list(self.n_actions),
            "n_observations": list(self.n_observations),
            "start": list(self.start),
            "actions": [[a.tolist() for a in stage] for stage in self.actions],
            "next": [[m.tolist() for m in stage] for stage in self.next],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MBDPPolicy:
        """Inverse of :meth:`to_dict`; a malformed record is a :class:`ConfigError`."""
        try:
            if data.get("kind", "mbdp") != "mbdp":
                raise ConfigError(f"not an MBDP policy (kind {data.get('kind')!r})")
            n_obs = tuple(data["n_observations"])
            nxt = [
                [np.asarray(m, dtype=np.int64).reshape(-1, n_obs[k]) for k, m in enumerate(stage)]
                for stage in data["next"]
            ]
            policy = cls(
                [[np.asarray(a, dtype=np.int64) for a in stage] for stage in data["actions"]],
                nxt,
                data["start"],
                tuple(data["n_actions"]),
                n_obs,
            )
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"malformed MBDP policy record: {exc}") from None
        if policy.horizon != int(data.get("horizon", policy.horizon)):
            raise ConfigError("MBDP policy record: horizon does not match its stages")
        return policy

    def to_joint_policy(self) -> JointPolicy:
        """The same policy as history-indexed action tables (:class:`JointPolicy`; small ``H``).

        Raises :class:`ConfigError` when a table would exceed 2,000,000 entries.
        """
        tables = []
        for k in range(self.n_agents):
            Zk = self.n_observations[k]
            size = int(history_offsets(Zk, self.horizon)[-1])
            if size > _MAX_EXPANDED:
                raise ConfigError(
                    f"agent {k}: {size} histories at horizon {self.horizon}; too many to expand"
                )
            nodes = np.array([self.start[k]], dtype=np.int64)
            parts = []
            for t in range(self.horizon):
                parts.append(self.actions[t][k][nodes])
                if t < self.horizon - 1:
                    # history h * Zk + z extends h by z: children in the order of the tables
                    nodes = self.next[t][k][nodes].reshape(-1)
            tables.append(np.concatenate(parts))
        return JointPolicy(tuple(tables), self.n_actions, self.n_observations, self.horizon)

    def to_policy_graph(self) -> PolicyGraph:
        """The same policy as a :class:`PolicyGraph` (stage 0: the start trees only).

        Any horizon; :func:`decpomdp.planning.evaluate_policy` evaluates it independently.
        """
        acts, succ = [], []
        for k in range(self.n_agents):
            a_k = [self.actions[0][k][[self.start[k]]]] + list(
                np.asarray(a) for a in (self.actions[t][k] for t in range(1, self.horizon))
            )
            s_k = []
            if self.horizon > 1:
                s_k.append(self.next[0][k][[self.start[k]]])
                s_k += [np.asarray(self.next[t][k]) for t in range(1, self.horizon - 1)]
            acts.append(tuple(a_k))
            succ.append(tuple(s_k))
        return PolicyGraph(
            tuple(acts), tuple(succ), self.n_actions, self.n_observations, self.horizon
        )


def _frozen(x: Any) -> np.ndarray:
    out = np.array(x, dtype=np.int64, copy=True)
    out.flags.writeable = False
    return out


def save_mbdp_policy(path: str | os.PathLike, record: dict[str, Any]) -> None:
    """Write ``record`` (a policy's :meth:`~MBDPPolicy.to_dict` under ``"policy"``) atomically."""
    atomic_write_text(path, json.dumps(record, indent=1) + "\n")


def load_mbdp_policy(path: str | os.PathLike) -> MBDPPolicy:
    """Read a policy written by :func:`save_mbdp_policy` (its ``"policy"`` entry, or the file)."""
    with open(path) as handle:
        data = json.load(handle)
    return MBDPPolicy.from_dict(data.get("policy", data))


def _check_fit(model: DecPOMDP, policy: MBDPPolicy) -> None:
    if policy.n_actions != model.n_actions or policy.n_observations != model.n_observations:
        raise ConfigError(
            f"policy for actions {policy.n_actions} / observations {policy.n_observations} "
            f"does not fit model {model.name!r} ({model.n_actions} / {model.n_observations})"
        )


def _gamma(model: DecPOMDP, discount: float | None) -> float:
    gamma = model.discount if discount is None else float(discount)
    if not 0.0 <= gamma <= 1.0:
        raise ConfigError(f"discount must lie in [0, 1], got {gamma}")
    return gamma


def _joint_next(policy: MBDPPolicy, t: int, zc: np.ndarray) -> np.ndarray:
    """``(Q_t, |Z|)``: the stage-``t+1`` joint tree after joint tree ``q`` and joint obs ``z``."""
    sizes = policy.n_trees(t)
    grids = component_table(sizes)  # (Q_t, n)
    nxt_sizes = policy.n_trees(t + 1)
    comps = [policy.next[t][k][grids[:, k][:, None], zc[None, :, k]] for k in range(len(sizes))]
    return np.ravel_multi_index(tuple(comps), nxt_sizes)


def _joint_actions(policy: MBDPPolicy, t: int, ja: np.ndarray) -> np.ndarray:
    """``(Q_t,)``: the joint action of each joint tree of stage ``t``."""
    grids = component_table(policy.n_trees(t))
    return ja[tuple(policy.actions[t][k][grids[:, k]] for k in range(policy.n_agents))]


def occupancy(model: DecPOMDP, policy: MBDPPolicy) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """Yield ``(t, P_t (Q_t, S), a_t (Q_t,))``: the joint-tree/state distribution per stage.

    ``P_0 = b0`` at the start trees and
    ``P_{t+1}(q', y) = sum_{q, s, z : next(q, z) = q'} P_t(q, s) T[a_q, s, y] O[a_q, y, z]``,
    ``q`` indexing the joint trees of stage ``t`` (last agent fastest) and ``a_q`` their joint
    action: ``sum_t |S| prod_k K_t^k`` work per step, never the histories.
    """
    ja = joint_action_table(model.n_actions)
    zc = component_table(model.n_observations)
    S = model.n_states
    P = np.zeros((n_joint(policy.n_trees(0)), S))
    P[np.ravel_multi_index(policy.start, policy.n_trees(0))] = model.b0
    for t in range(policy.horizon):
        a = _joint_actions(policy, t, ja)
        yield t, P, a
        if t == policy.horizon - 1:
            break
        nq = _joint_next(policy, t, zc)  # (Q, Z)
        live = np.flatnonzero(P.sum(axis=1) > 0.0)
        Pn = np.zeros((n_joint(policy.n_trees(t + 1)), S))
        for action in np.unique(a[live]):
            rows = live[a[live] == action]
            # (rows, S, Z): P(q, y, z) = sum_s P(q, s) T[a, s, y] O[a, y, z]
            mass = (P[rows] @ model.T[action])[:, :, None] * model.O[action][None]
            np.add.at(Pn, nq[rows].ravel(), mass.transpose(0, 2, 1).reshape(-1, S))
        P = Pn


def mbdp_stage_rewards(model: DecPOMDP, policy: MBDPPolicy) -> np.ndarray:
    """Expected reward ``E[R(a_t, s_t)]`` of each stage, undiscounted: ``(H,)``.

    Forward propagation of ``P_t(q, s)``, the probability of joint tree ``q`` of stage ``t``
    and state ``s`` (:func:`occupancy`); the stage reward is
    ``sum_{q, s} P_t(q, s) R[a_q, s]`` (Oliehoek, Spaan and Vlassis, JAIR 2008, eq. 2.6).
    """
    model = model.flatten()
    _check_fit(model, policy)
    out = np.zeros(policy.horizon)
    for t, P, a in occupancy(model, policy):
        out[t] = float(np.einsum("qs,qs->", P, model.R[a]))
    return out


def evaluate_mbdp(model: DecPOMDP, policy: MBDPPolicy, discount: float | None = None) -> float:
    """Exact value ``sum_{t<H} gamma^t E[R(a_t, s_t)]`` of ``policy`` from ``b0``.

    Parameters
    ----------
    model : flat Dec-POMDP (a TI model is flattened).
    policy : an :class:`MBDPPolicy`.
    discount : ``gamma`` (default: the model's).

    Notes
    -----
    See :func:`mbdp_stage_rewards` for the forward propagation.
    """
    gamma = _gamma(model, discount)
    rewards = mbdp_stage_rewards(model, policy)
    return float(np.sum(rewards * gamma ** np.arange(policy.horizon)))


register_kind(
    "mbdp",
    MBDPPolicy,
    lambda p: {"policy": p.to_dict()},
    lambda rec, model: MBDPPolicy.from_dict(rec.get("policy", rec)),
)
