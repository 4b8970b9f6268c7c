"""Memory-bounded dynamic programming (MBDP) for finite-horizon Dec-POMDPs, with IMBDP's option.

Seuken and Zilberstein, "Memory-bounded dynamic programming for Dec-POMDPs", IJCAI 2007
(MBDP); "Improved memory-bounded dynamic programming for decentralized POMDPs", UAI 2007
(IMBDP: observation compression).

MBDP builds policy trees bottom-up, from the last stage ``t = H - 1`` to the first, and keeps
at most ``K = max_trees`` trees per agent per stage, so that a depth-``H`` joint policy costs
``O(H K |Z^k|)`` memory instead of the ``|A^k|^{(|Z^k|^H - 1)/(|Z^k| - 1)}`` trees of exact DP:

1. **Full backup.** Agent ``k``'s candidate trees at stage ``t`` are every action ``a^k``
   with every map ``z^k -> q'`` onto the ``K_{t+1}`` trees kept at stage ``t + 1``:
   ``|A^k| K_{t+1}^{|Z^k|}`` of them (the last stage's candidates are the actions).
2. **Evaluation.** A joint tree ``q = (q^1, ..., q^n)`` with joint action ``a`` and maps
   ``m^k`` has the value vector (Seuken and Zilberstein 2007, section 3)

   ``V_t(q)[s] = R[a, s] + gamma sum_{y, z} T[a, s, y] O[a, y, z] V_{t+1}(m(z))[y]``,
   with ``m(z) = (m^1(z^1), ..., m^n(z^n))`` the joint tree of stage ``t + 1`` after ``z``.

3. **Selection.** For each of up to ``K`` beliefs ``b`` of stage ``t``, sampled by the
   heuristic portfolio (a trajectory from ``b0`` that follows the MMDP policy, or random
   joint actions, or the MMDP's Q on its belief, drawn with given weights; the belief is the
   joint Bayesian belief of that trajectory's actions and joint observations), keep the joint
   candidate ``argmax_q b . V_t(q)``; each agent keeps its component. Stage 0 keeps the best
   joint tree at ``b0``.

The argmax over every candidate pair is exact but never forms their value vectors: for a fixed
joint action and fixed maps of agents ``1 .. n-1``, the value at ``b`` is a sum over the last
agent's observations of terms that each depend on one branch of its map, so its best map is a
per-observation argmax. So each belief costs ``|A| prod_{k<n} K^{|Z^k|} |Z| K`` instead of
``prod_k |A^k| K^{|Z^k|}`` candidate pairs; :func:`_candidate_values` is the plain enumeration
the tests compare it with.

**IMBDP** (``max_observations = M``): at each belief and joint action only agent ``k``'s
``M`` most likely observations get a subtree choice in the enumeration; the others map to the
default tree 0 (the first tree kept at stage ``t + 1``). The incomplete trees are then
completed by a local search (this library's reading of IMBDP's completion): each agent in
turn gives every branch its best subtree given the others' maps (one pass).

**Beyond the paper** (each an option; docs/mbdp.md says why): a share of the sampled
beliefs are one agent's own belief (``own_belief_probability``); an agent whose component of
the best joint tree is already kept keeps its best tree not yet kept (``distinct``); later
``passes`` also select at the beliefs the best policy so far reaches; and
``improve_rounds`` of best-response sweeps (:func:`_best_response_sweep`) rebuild each
agent's trees against the others' at the multiagent beliefs of the policy's execution.
Plain MBDP is ``own_belief_probability=0, distinct=False, passes=1, improve_rounds=0``.

**Budgets.** Bottom-up DP holds no complete policy until stage 0 is done, so when the time
or memory budget ends the stages still to build are completed greedily: the stage in progress
keeps the trees it selected so far, and every earlier stage keeps one tree per agent, found
with ``M = 1`` (linear cost). The result says which budget ended it (``stats["budget"]``); if
even the greedy completion cannot fit in memory, :class:`~decpomdp.budget.BudgetExceeded` is
raised. No further passes or sweeps run after a budget ends (a sweep is not interrupted).

The returned policy is the compact :class:`MBDPPolicy` (per stage and agent: an action per
kept tree and a table ``(tree, own observation) -> next stage's tree``), evaluated exactly by
forward propagation over (joint tree, state) per stage (:func:`evaluate_mbdp`), never by
enumerating histories; :func:`monte_carlo_mbdp` simulates it with :mod:`decpomdp.simulate`.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from decpomdp._atomic import atomic_write_text
from decpomdp._rng import RngLike, resolve_rng
from decpomdp.budget import Budget, array_bytes
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table, n_joint
from decpomdp.planning.evaluate import joint_action_table
from decpomdp.planning.mmdp import solve_mmdp_finite
from decpomdp.planning.policy_tree import JointPolicy, PolicyGraph, history_offsets
from decpomdp.simulate import realized_reward_table, sample_index, sample_start, step
from decpomdp.statistics import Summary

__all__ = [
    "MBDPPolicy",
    "MBDPResult",
    "mbdp",
    "evaluate_mbdp",
    "mbdp_stage_rewards",
    "monte_carlo_mbdp",
    "save_mbdp_policy",
    "load_mbdp_policy",
]

#: The heuristics of the belief portfolio (see :func:`_sample_beliefs`).
HEURISTICS = ("mmdp", "qmdp", "random")
#: The default portfolio: the MMDP policy with probability 0.5, else random actions.
DEFAULT_HEURISTICS: dict[str, float] = {"mmdp": 0.5, "random": 0.5}

#: Largest action table :meth:`MBDPPolicy.to_joint_policy` builds (entries per agent).
_MAX_EXPANDED = 2_000_000


# --------------------------------------------------------------------------------------
# The compact policy
# --------------------------------------------------------------------------------------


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
        n = len(self.n_actions)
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
        self._t = 0
        self._nodes = np.array(self.start, dtype=np.int64)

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


# --------------------------------------------------------------------------------------
# Exact evaluation and simulation
# --------------------------------------------------------------------------------------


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


def _occupancy(model: DecPOMDP, policy: MBDPPolicy):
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
    and state ``s`` (:func:`_occupancy`); the stage reward is
    ``sum_{q, s} P_t(q, s) R[a_q, s]`` (Oliehoek, Spaan and Vlassis, JAIR 2008, eq. 2.6).
    """
    model = model.flatten()
    _check_fit(model, policy)
    out = np.zeros(policy.horizon)
    for t, P, a in _occupancy(model, policy):
        out[t] = float(np.einsum("qs,qs->", P, model.R[a]))
    return out


def _policy_beliefs(model: DecPOMDP, policy: MBDPPolicy, n_max: int) -> list[list[np.ndarray]]:
    """Per stage, up to ``n_max`` beliefs that ``policy`` reaches, the most probable first.

    Each agent's own belief in each of its trees, ``b(s | q^k) ∝ sum_{q^-k} P_t(q, s)``,
    and the joint belief of each joint tree, ``b(s | q) ∝ P_t(q, s)`` (:func:`_occupancy`).
    """
    out: list[list[np.ndarray]] = []
    for t, P, _ in _occupancy(model, policy):
        sizes = policy.n_trees(t)
        full = P.reshape(sizes + (model.n_states,))
        rows, mass = [P], [P.sum(axis=1)]
        for k in range(policy.n_agents):
            own = full.sum(axis=tuple(j for j in range(len(sizes)) if j != k))
            rows.append(own)
            mass.append(own.sum(axis=1))
        B, m = np.concatenate(rows), np.concatenate(mass)
        keep = [i for i in np.argsort(-m, kind="stable") if m[i] > 1e-12][:n_max]
        out.append([B[i] / m[i] for i in keep])
    return out


def evaluate_mbdp(model: DecPOMDP, policy: MBDPPolicy, discount: float | None = None) -> float:
    """Exact value ``sum_{t<H} gamma^t E[R(a_t, s_t)]`` of ``policy`` from ``b0``.

    Parameters
    ----------
    model : flat Dec-POMDP (a TI model is flattened). policy : an :class:`MBDPPolicy`.
    discount : ``gamma`` (default: the model's).

    See :func:`mbdp_stage_rewards` for the forward propagation.
    """
    gamma = _gamma(model, discount)
    rewards = mbdp_stage_rewards(model, policy)
    return float(np.sum(rewards * gamma ** np.arange(policy.horizon)))


def monte_carlo_mbdp(
    model: DecPOMDP,
    policy: MBDPPolicy,
    n_episodes: int = 10_000,
    discount: float | None = None,
    rng: RngLike = None,
) -> Summary:
    """Seeded simulation of ``policy``: mean, standard error and CI of the discounted return.

    Every episode draws ``s_0 ~ b0`` and then, per step, the policy's joint action, one step of
    :func:`decpomdp.simulate.step` (next state, joint observation, the *realized* reward of
    :func:`decpomdp.simulate.realized_reward_table`, as the environment gives it), and hands
    each agent its own observation. Uniforms: one for the start, then ``n + 2`` per step
    (the agents' action uniforms, unused by this deterministic policy, then ``u_y``, ``u_z``).

    Parameters
    ----------
    model, policy, discount : as in :func:`evaluate_mbdp`.
    n_episodes : independent runs (at least 2). rng : ``Generator | int | None``.
    """
    flat = model.flatten()
    _check_fit(flat, policy)
    if n_episodes < 2:
        raise ConfigError(f"n_episodes must be at least 2, got {n_episodes}")
    gamma = _gamma(flat, discount)
    gen = resolve_rng(rng)
    n, H = policy.n_agents, policy.horizon
    ja = joint_action_table(flat.n_actions)
    zc = component_table(flat.n_observations)
    T, O = np.asarray(flat.T), np.asarray(flat.O)
    reward = realized_reward_table(flat)
    scores = np.empty(n_episodes)
    for e in range(n_episodes):
        u = gen.random(1 + H * (n + 2))
        s = sample_start(flat.b0, u[0])
        policy.reset()
        total, disc = 0.0, 1.0
        for t in range(H):
            row = u[1 + t * (n + 2) : 1 + (t + 1) * (n + 2)]
            acts = policy.act(row[:n])
            y, z, r = step(T, O, reward, s, int(ja[tuple(acts)]), row[n], row[n + 1])
            total += disc * r
            disc *= gamma
            policy.observe(acts, zc[z], r)
            s = y
        scores[e] = total
    policy.reset()
    return Summary.of(scores)


# --------------------------------------------------------------------------------------
# The planner
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MBDPResult:
    """An MBDP policy with its exact value; the attributes of :class:`PlanResult`.

    Attributes
    ----------
    policy : MBDPPolicy
    value : float
        Exact ``sum_{t<H} gamma^t E[r_t]`` of ``policy`` from ``b0`` (:func:`evaluate_mbdp`).
    upper_bound : float
        ``nan``: MBDP proves no bound.
    horizon, discount : the criterion planned for.
    method : ``"mbdp"`` (IMBDP is MBDP with ``max_observations`` set).
    optimal : always False (MBDP claims no optimality, even when no stage was pruned).
    seconds : wall-clock time of the search and the evaluation.
    max_trees, max_observations : the settings (``None``: every observation).
    budget : ``"time"`` or ``"memory"`` when that budget cut a pass short (its remaining
        stages were then completed greedily; the policy returned is the best pass's) or
        ended the best-response sweeps early, else ``None``; also ``stats["budget"]``.
    stats : ``trees`` (kept trees per stage, ``(H, n)``), ``beliefs`` (beliefs evaluated),
        ``pruned`` (whether any stage dropped candidates), ``budget`` (``None``, ``"time"``
        or ``"memory"``: the budget that ended full MBDP or cut the best-response sweeps
        short), ``greedy_from_stage`` (the
        stage the greedy completion began at, or ``None``), ``dp_value`` (``b0 . V_0`` of the
        best pass's backed-up value vectors), ``mbdp_value`` (the exact value of that pass's
        policy: equal to ``dp_value`` up to rounding, and at most ``value``, which the
        best-response sweeps may raise), ``pass_values``, ``improve_rounds``, ``seed``.
    """

    policy: MBDPPolicy
    value: float
    upper_bound: float
    horizon: int
    discount: float
    method: str
    optimal: bool
    seconds: float
    max_trees: int
    max_observations: int | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    budget: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The plan keys: ``value``, ``horizon``, ``method``, ``discount``, ``seconds``, ..."""
        return {
            "method": self.method,
            "horizon": self.horizon,
            "discount": self.discount,
            "value": self.value,
            "optimal": self.optimal,
            "upper_bound": self.upper_bound,
            "seconds": self.seconds,
            "max_trees": self.max_trees,
            "max_observations": self.max_observations,
            "budget": self.budget,
        }


@dataclass
class _Stage:
    """Agent ``k``'s kept trees of one stage: ``actions[k] (K,)``, ``maps[k] (K, |Z^k|)``."""

    actions: list[np.ndarray]
    maps: list[np.ndarray]
    V: np.ndarray  # (K^1, ..., K^n, S) value vectors of every kept joint tree


class _Problem:
    """The arrays one MBDP run reads, with its joint-index tables."""

    def __init__(self, model: DecPOMDP, gamma: float):
        self.m = model
        self.gamma = gamma
        self.n = model.n_agents
        self.A, self.Z, self.S = model.n_actions, model.n_observations, model.n_states
        self.T, self.O, self.R = np.asarray(model.T), np.asarray(model.O), np.asarray(model.R)
        self.ja = joint_action_table(self.A)
        self.ac = component_table(self.A)  # (|A|, n)
        self.zc = component_table(self.Z)  # (|Z|, n)


def _mapping_table(K: int, Zk: int, searched: np.ndarray) -> np.ndarray:
    """``(K^{|searched|}, Zk)``: every map of the searched observations onto ``K`` trees.

    Observations not in ``searched`` map to the default tree 0.
    """
    table = np.zeros((K ** len(searched), Zk), dtype=np.int64)
    if len(searched):
        table[:, searched] = component_table((K,) * len(searched))
    return table


def _enumeration_bytes(K_next: tuple[int, ...], Z: tuple[int, ...], n_searched: list[int]) -> int:
    """Bytes of the largest array :func:`_best_at_belief` forms for one joint action."""
    n = len(Z)
    M, worst = 1, 0
    for k in range(n - 1):
        Mk = K_next[k] ** n_searched[k]
        rest = int(np.prod(Z[k + 1 :])) * int(np.prod(K_next[k + 1 :]))
        worst = max(worst, array_bytes((M, Mk, Z[k], rest)))
        M *= Mk
    return worst + array_bytes((max(M, 1), Z[-1], K_next[-1]))


def _branch_values(G: np.ndarray, maps: list[np.ndarray], k: int, Z: tuple[int, ...]) -> np.ndarray:
    """``(|Z^k|, K^k)``: agent ``k``'s value of each subtree per own observation, others fixed.

    ``G (Z^1..Z^n, K^1..K^n)``: the continuation value of each joint observation and joint
    next tree; ``maps[j] (|Z^j|,)`` the other agents' maps.
    """
    n = len(Z)
    out = np.zeros((Z[k], G.shape[n + k]))
    for z in np.ndindex(*Z):
        idx = tuple(z) + tuple(slice(None) if j == k else int(maps[j][z[j]]) for j in range(n))
        out[z[k]] += G[idx]
    return out


@dataclass
class _Backup:
    """One belief's backup quantities: ``G (|A|, |Z|, prod K')`` continuations, ``r (|A|,)``."""

    b: np.ndarray
    G: np.ndarray
    r: np.ndarray
    pz: np.ndarray  # (|A|, |Z|): P(z | b, a), for IMBDP's most likely observations


def _backup(P: _Problem, b: np.ndarray, Vn: np.ndarray) -> _Backup:
    """``G[a, z, q'] = gamma sum_y P(y, z | b, a) V_{t+1}(q')[y]`` and ``r[a] = b . R[a]``."""
    pred = np.einsum("s,asy->ay", b, P.T)  # (A, S): P(y | b, a)
    W = pred[:, :, None] * P.O  # (A, S, Z): P(y, z | b, a)
    G = P.gamma * np.einsum("ayz,qy->azq", W, Vn.reshape(-1, P.S))
    return _Backup(b, G, P.R @ b, W.sum(axis=1))


def _sum_over_maps(Xm: np.ndarray, searched: np.ndarray) -> np.ndarray:
    """``Y[m * M_j + r] = sum_z Xm[m, z, map_r(z)]`` for every map ``r`` of :func:`_mapping_table`.

    ``Xm (M, Z_j, K_j, rest...)``. The maps are a Cartesian product over the searched
    observations (the others at tree 0), so the sums are built by broadcasting, one
    observation at a time, without gathering ``Z_j`` copies.
    """
    M, Zj = Xm.shape[0], Xm.shape[1]
    rest = Xm.shape[3:]
    others = np.setdiff1d(np.arange(Zj), searched)
    acc = Xm[:, others, 0].sum(axis=1)[:, None]  # (M, 1, rest...)
    for z in searched:
        acc = acc[:, :, None] + Xm[:, z][:, None]  # (M, P, K_j, rest...)
        acc = acc.reshape((M, -1) + rest)
    return acc.reshape((-1,) + rest)


def _search(
    P: _Problem,
    bk: _Backup,
    K_next: tuple[int, ...],
    max_obs: int | None,
    first: int = 0,
) -> tuple[float, np.ndarray, list[np.ndarray], np.ndarray, np.ndarray]:
    """The best joint candidate at a belief, and agent ``first``'s value of each candidate.

    The agents are enumerated in the order ``first``, then the others; the last of that
    order best-responds per observation (module docstring). With ``max_obs`` (IMBDP) the
    enumerated agents search only their ``max_obs`` most likely observations under each
    joint action, the others at the default tree 0.

    Returns
    -------
    value, actions (n,), maps (one ``(|Z^k|,)`` per agent) : the best joint candidate
        (before IMBDP's completion, :func:`_complete`).
    codes, values : ``(C,)`` agent ``first``'s searched candidates, coded
        ``a * K'^{|Z|} + ravel(map)``, and the best value of each with the others' best.
    """
    n = P.n
    order = [first] + [k for k in range(n) if k != first]
    Z = tuple(P.Z[k] for k in order)
    Kn = tuple(K_next[k] for k in order)
    perm = order + [n + k for k in order]
    restricted = max_obs is not None and any(max_obs < Z[j] for j in range(n - 1))
    full = [_mapping_table(Kn[j], Z[j], np.arange(Z[j])) for j in range(n - 1)]
    best_val, best = -math.inf, None
    codes, values = [], []
    for a in range(bk.G.shape[0]):
        G = bk.G[a].reshape(P.Z + K_next).transpose(perm)
        if restricted:
            pz = bk.pz[a].reshape(P.Z).transpose(order)
            tables, searched_sets = [], []
            for j in range(n - 1):
                marg = pz.sum(axis=tuple(i for i in range(n) if i != j))
                n_searched = min(int(max_obs or Z[j]), Z[j])
                searched = np.sort(np.argsort(-marg, kind="stable")[:n_searched])
                tables.append(_mapping_table(Kn[j], Z[j], searched))
                searched_sets.append(searched)
        else:
            tables, searched_sets = full, [np.arange(Z[j]) for j in range(n - 1)]
        X = G[None]
        for j in range(n - 1):
            Xm = np.moveaxis(X, 1 + (n - j), 2)  # (M, Z_j, K_j, Z_{j+1}.., K_{j+1}..)
            X = _sum_over_maps(Xm, searched_sets[j])  # (M * M_j, Z_{j+1}.., K_{j+1}..)
        last = bk.r[a] + X.max(axis=2).sum(axis=1)  # (M,): the last agent's best map each
        i = int(np.argmax(last))
        acts = P.ac[a][order]
        if n > 1:
            rows = np.unravel_index(i, [t.shape[0] for t in tables])
            maps = [tables[j][rows[j]] for j in range(n - 1)]
            per_first = last.reshape(tables[0].shape[0], -1).max(axis=1)
            first_maps = tables[0]
        else:
            maps, per_first = [], last
            first_maps = X[0].argmax(axis=1)[None]
        maps = maps + [X[i].argmax(axis=1).astype(np.int64)]
        codes.append(acts[0] * Kn[0] ** Z[0] + np.ravel_multi_index(first_maps.T, (Kn[0],) * Z[0]))
        values.append(per_first)
        if last[i] > best_val:
            best_val, best = float(last[i]), (acts, maps)
    assert best is not None
    acts, maps = best
    out_acts = np.empty(n, dtype=np.int64)
    out_maps: list[np.ndarray] = [np.empty(0, np.int64)] * n
    for j, k in enumerate(order):
        out_acts[k], out_maps[k] = acts[j], np.asarray(maps[j], dtype=np.int64).copy()
    return best_val, out_acts, out_maps, np.concatenate(codes), np.concatenate(values)


def _complete(
    P: _Problem, bk: _Backup, K_next: tuple[int, ...], acts: np.ndarray, maps: list[np.ndarray]
) -> list[np.ndarray]:
    """IMBDP's completion: each agent in turn gives each branch its best subtree, others fixed.

    One pass of coordinate ascent over the agents' maps for the joint action ``acts``
    (never lowers the joint value at the belief).
    """
    a = int(P.ja[tuple(acts)])
    G = bk.G[a].reshape(P.Z + K_next)
    maps = [m.copy() for m in maps]
    for k in range(P.n):
        maps[k] = _branch_values(G, maps, k, P.Z).argmax(axis=1).astype(np.int64)
    return maps


def _decode(code: int, Kn: int, Zk: int) -> tuple[int, ...]:
    """Inverse of the candidate code of :func:`_search`: ``(action, map...)``."""
    a, rest = divmod(int(code), Kn**Zk)
    return (a,) + tuple(int(x) for x in np.unravel_index(rest, (Kn,) * Zk))


def _best_at_belief(
    P: _Problem, b: np.ndarray, Vn: np.ndarray, max_obs: int | None
) -> tuple[float, np.ndarray, list[np.ndarray]]:
    """The best joint candidate at belief ``b`` (completed for IMBDP): value, actions, maps.

    Exact over every joint candidate when ``max_obs`` is ``None``
    (:func:`_candidate_values` is its plain twin).
    """
    K_next = Vn.shape[:-1]
    bk = _backup(P, b, Vn)
    value, acts, maps, _, _ = _search(P, bk, K_next, max_obs)
    if max_obs is not None and max_obs < max(P.Z):
        maps = _complete(P, bk, K_next, acts, maps)
        a = int(P.ja[tuple(acts)])
        G = bk.G[a].reshape(P.Z + K_next)
        value = float(bk.r[a]) + sum(
            float(G[tuple(z) + tuple(int(maps[j][z[j]]) for j in range(P.n))])
            for z in np.ndindex(*P.Z)
        )
    return value, acts, maps


def _select(
    P: _Problem,
    b: np.ndarray,
    Vn: np.ndarray,
    max_obs: int | None,
    K: int,
    keep_all: list[bool],
    chosen: list[dict[tuple, int]],
    distinct: bool,
) -> None:
    """Add to each agent's kept trees (``chosen[k]``, tree -> index) its tree for belief ``b``.

    MBDP's rule: agent ``k`` keeps its component of the best joint candidate at ``b``. With
    ``distinct``, an agent whose component is already kept keeps instead its best candidate
    not yet kept (valued with the others' best response at ``b``), so repeated beliefs still
    fill the ``K`` trees.
    """
    K_next = Vn.shape[:-1]
    imbdp = max_obs is not None and max_obs < max(P.Z)
    bk = _backup(P, b, Vn)
    _, acts, maps, codes0, vals0 = _search(P, bk, K_next, max_obs)
    if imbdp:
        maps = _complete(P, bk, K_next, acts, maps)
    for k in range(P.n):
        if keep_all[k] or len(chosen[k]) >= K:
            continue
        tree = (int(acts[k]),) + tuple(int(x) for x in maps[k])
        if tree not in chosen[k]:
            chosen[k][tree] = len(chosen[k])
            continue
        if not distinct:
            continue
        codes, vals = (codes0, vals0) if k == 0 else _search(P, bk, K_next, max_obs, k)[3:]
        for code in codes[np.argsort(-vals, kind="stable")]:
            cand = _decode(code, K_next[k], P.Z[k])
            if imbdp:  # complete the searched candidate against the best joint's partners
                other = acts.copy()
                other[k] = cand[0]
                trial = [m.copy() for m in maps]
                trial[k] = np.array(cand[1:], dtype=np.int64)
                cand = (cand[0],) + tuple(int(x) for x in _complete(P, bk, K_next, other, trial)[k])
            if cand not in chosen[k]:
                chosen[k][cand] = len(chosen[k])
                break


def _candidate_values(P: _Problem, Vn: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Value vectors of every joint candidate, by plain enumeration (twin of the search).

    Returns ``V (C^1, ..., C^n, S)`` and per agent its candidates ``(C^k, 1 + |Z^k|)``
    (action, then the map). Memory ``prod_k C^k |S|``: small models only.
    """
    n, Z = P.n, P.Z
    K_next = Vn.shape[:-1]
    cands = []
    for k in range(n):
        maps = component_table((K_next[k],) * Z[k])
        acts = np.repeat(np.arange(P.A[k]), maps.shape[0])
        cands.append(np.column_stack([acts, np.tile(maps, (P.A[k], 1))]))
    sizes = tuple(c.shape[0] for c in cands)
    V = np.empty(sizes + (P.S,))
    for idx in np.ndindex(*sizes):
        a = int(P.ja[tuple(int(cands[k][idx[k], 0]) for k in range(n))])
        cont = np.zeros(P.S)
        for zi, z in enumerate(P.zc):
            nxt = tuple(int(cands[k][idx[k], 1 + z[k]]) for k in range(n))
            cont += P.O[a, :, zi] * Vn[nxt]
        V[idx] = P.R[a] + P.gamma * P.T[a] @ cont
    return V, cands


def _stage_values(P: _Problem, actions: list[np.ndarray], maps: list[np.ndarray], Vn: np.ndarray):
    """``(K^1, ..., K^n, S)``: value vectors of every kept joint tree of a stage (eq. above)."""
    sizes = tuple(a.size for a in actions)
    grid = component_table(sizes)  # (Q, n)
    a = P.ja[tuple(actions[k][grid[:, k]] for k in range(P.n))]  # (Q,)
    K_next = Vn.shape[:-1]
    nq = np.ravel_multi_index(
        tuple(maps[k][grid[:, k][:, None], P.zc[None, :, k]] for k in range(P.n)), K_next
    )  # (Q, Z)
    Vflat = Vn.reshape(-1, P.S)
    V = np.empty((grid.shape[0], P.S))
    for action in np.unique(a):
        rows = np.flatnonzero(a == action)
        cont = np.einsum("yz,qzy->qy", P.O[action], Vflat[nq[rows]])  # (rows, S)
        V[rows] = P.R[action] + P.gamma * cont @ P.T[action].T
    return V.reshape(sizes + (P.S,))


def _sample_beliefs(
    P: _Problem,
    horizon: int,
    n_traj: int,
    weights: dict[str, float],
    own_belief_probability: float,
    gen: np.random.Generator,
) -> np.ndarray:
    """``(H, n_traj, S)``: the portfolio's beliefs of each stage (stage 0: ``b0``).

    Trajectory ``i`` draws one heuristic from ``weights`` and follows it from ``s_0 ~ b0``:
    ``"mmdp"``, the finite-horizon MMDP policy ``argmax_a Q_t[s_t, a]`` on the true state;
    ``"qmdp"``, the same Q on the trajectory's belief, ``argmax_a sum_s b_t(s) Q_t[s, a]``;
    ``"random"``, uniformly random joint actions. Its belief is the exact joint belief
    ``b'(y) ∝ O[a, y, z] sum_s b(s) T[a, s, y]`` given its actions and joint observations
    (Seuken and Zilberstein 2007, section 4: beliefs from heuristic policies run forward).
    """
    S, nA = P.S, P.T.shape[0]
    out = np.empty((horizon, n_traj, S))
    out[0] = P.m.b0
    if horizon == 1 or n_traj == 0:
        return out
    names = sorted(weights)
    p = np.array([weights[h] for h in names], dtype=float)
    kind = np.array(names)[gen.choice(len(names), size=n_traj, p=p / p.sum())]
    observer = np.where(
        gen.random(n_traj) < own_belief_probability, gen.integers(P.n, size=n_traj), -1
    )
    mmdp_Q = solve_mmdp_finite(P.m, horizon, P.gamma).Q  # (H, S, A)
    s = np.array([sample_start(P.m.b0, u) for u in gen.random(n_traj)])
    b = np.repeat(P.m.b0[None], n_traj, axis=0)
    for t in range(horizon - 1):
        rand_a = gen.integers(nA, size=n_traj)
        uy, uz = gen.random(n_traj), gen.random(n_traj)
        on_state = mmdp_Q[t].argmax(axis=1)[s]
        on_belief = (b @ mmdp_Q[t]).argmax(axis=1)
        a = np.where(kind == "mmdp", on_state, np.where(kind == "qmdp", on_belief, rand_a))
        for i in range(n_traj):
            y = sample_index(P.T[a[i], s[i]], uy[i])
            z = sample_index(P.O[a[i], y], uz[i])
            if observer[i] < 0:
                like = P.O[a[i], :, z]
            else:  # agent observer[i]'s own belief: its observation only
                like = P.O[a[i]][:, P.zc[:, observer[i]] == P.zc[z, observer[i]]].sum(axis=1)
            nb = like * (b[i] @ P.T[a[i]])
            total = nb.sum()
            b[i] = nb / total if total > 0 else b[i] @ P.T[a[i]]
            s[i] = y
        out[t + 1] = b
    return out


def mbdp(
    model: DecPOMDP,
    horizon: int,
    discount: float | None = None,
    max_trees: int = 5,
    *,
    max_observations: int | None = None,
    heuristics: dict[str, float] | None = None,
    belief_tries: int = 4,
    own_belief_probability: float = 0.5,
    distinct: bool = True,
    passes: int = 3,
    improve_rounds: int = 4,
    rng: RngLike = 0,
    time_limit: float | None = None,
    memory_limit: int | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> MBDPResult:
    """Memory-bounded dynamic programming (MBDP), or IMBDP with ``max_observations``.

    Parameters
    ----------
    model : the Dec-POMDP (a TI model is flattened).
    horizon : ``H >= 1`` stages. discount : ``gamma`` (default: the model's).
    max_trees : ``K >= 1``, trees kept per agent per stage. A stage whose candidates number
        at most ``K`` for an agent keeps them all (no pruning), so a large ``K`` is exact DP.
    max_observations : IMBDP's ``M >= 1``: observations per agent searched at each belief
        (``None``: all, plain MBDP).
    heuristics : the portfolio, ``{name: weight}`` over ``"mmdp"``, ``"qmdp"``, ``"random"``
        (:func:`_sample_beliefs`); default :data:`DEFAULT_HEURISTICS`.
    own_belief_probability : the share of sampled trajectories whose belief is one agent's
        own (its observations only, the heuristic's joint actions known) instead of the
        joint one.
    distinct : when an agent's component of the best joint tree is already kept, keep its
        best tree not yet kept instead (:func:`_select`); False is MBDP's plain rule.
    passes : MBDP passes; pass ``i > 1`` selects first at the beliefs that the best policy so
        far reaches (each agent's own belief in each of its trees and the joint belief of
        each joint tree, :func:`_policy_beliefs`), then at the portfolio's. The best pass is
        returned (``stats["pass_values"]`` lists them all).
    improve_rounds : rounds of best-response sweeps after the passes (0: none): in each,
        every agent in turn rebuilds its trees as best responses to the others' at the
        beliefs of the policy's own execution (:func:`_best_response_sweep`); a sweep is
        kept only when it raises the exact value. Stops early when a round improves nothing.
    belief_tries : beliefs sampled per kept tree: a stage stops selecting once every agent
        has ``K`` distinct trees or ``belief_tries * K`` beliefs were tried.
    rng : seed of the belief sampling (``Generator | int | None``).
    time_limit : seconds; memory_limit : bytes of resident memory (default: half the
        machine's). When either ends, the remaining stages are completed greedily (module
        docstring) and ``stats["budget"]`` names it.
    progress : called after each stage with ``{"done", "stage", "trees"}``.

    Returns
    -------
    MBDPResult with the exact value of the returned policy.

    Seuken and Zilberstein, IJCAI 2007 (Algorithm 1, MBDP); UAI 2007 (IMBDP).
    """
    started = time.perf_counter()
    budget = Budget(time_limit, memory_limit)
    flat = model.flatten()
    gamma = _gamma(flat, discount)
    weights = _check_settings(horizon, max_trees, max_observations, heuristics, belief_tries)
    if not isinstance(passes, (int, np.integer)) or isinstance(passes, bool) or passes < 1:
        raise ConfigError(f"passes must be an integer >= 1, got {passes!r}")
    if not isinstance(improve_rounds, (int, np.integer)) or improve_rounds < 0:
        raise ConfigError(f"improve_rounds must be an integer >= 0, got {improve_rounds!r}")
    if not (isinstance(own_belief_probability, (int, float)) and 0 <= own_belief_probability <= 1):
        raise ConfigError(
            f"own_belief_probability must lie in [0, 1], got {own_belief_probability!r}"
        )
    gen = resolve_rng(rng)
    P = _Problem(flat, gamma)
    n_traj = max_trees * belief_tries
    budget.reserve(array_bytes((horizon, n_traj, P.S)), "the sampled beliefs")
    beliefs = _sample_beliefs(P, horizon, n_traj, weights, own_belief_probability, gen)

    best: tuple[MBDPPolicy, dict[str, Any]] | None = None
    policy_points: list[list[np.ndarray]] | None = None
    values = []
    cut_by: str | None = None  # the budget that cut a pass or the sweeps short
    for pass_ in range(passes):
        if pass_ > 0 and (budget.out_of_time() or cut_by is not None):
            break
        points = [list(beliefs[t]) for t in range(horizon)]
        if policy_points is not None:  # the previous pass's own beliefs first
            points = [policy_points[t] + points[t] for t in range(horizon)]
        policy, stats = _dp(
            P, horizon, points, max_trees, max_observations, distinct, budget, progress
        )
        value = evaluate_mbdp(flat, policy, gamma)
        values.append(value)
        stats["value"] = value
        cut_by = cut_by or stats["budget"]
        if best is None or value > best[1]["value"]:
            best = (policy, stats)
        policy_points = _policy_beliefs(flat, best[0], n_traj)
    assert best is not None
    policy, stats = best
    rounds_done = 0
    stats["mbdp_value"] = stats["value"]
    if P.n > 1 and cut_by is None:
        value = stats["value"]
        for _ in range(improve_rounds):
            improved = False
            for k in range(P.n):
                if budget.out_of_time():
                    break
                candidate = _best_response_sweep(P, policy, k, max_trees)
                cand_value = evaluate_mbdp(flat, candidate, gamma)
                if cand_value > value + 1e-12 * max(1.0, abs(value)):
                    policy, value, improved = candidate, cand_value, True
            rounds_done += 1
            if not improved:
                break
            if budget.out_of_time():
                if rounds_done < improve_rounds:
                    cut_by = "time"  # the sweeps were cut short
                break
        stats["value"] = value
        stats["trees"] = [list(policy.n_trees(t)) for t in range(horizon)]
    stats["improve_rounds"] = rounds_done
    stats["budget"] = cut_by
    return MBDPResult(
        policy=policy,
        value=stats.pop("value"),
        upper_bound=float("nan"),
        horizon=horizon,
        discount=gamma,
        method="mbdp",
        optimal=False,
        seconds=time.perf_counter() - started,
        max_trees=max_trees,
        max_observations=max_observations,
        stats={**stats, "pass_values": values, "seed": rng if isinstance(rng, int) else None},
        budget=cut_by,
    )


def _dp(
    P: _Problem,
    horizon: int,
    points: list[list[np.ndarray]],
    max_trees: int,
    max_observations: int | None,
    distinct: bool,
    budget: Budget,
    progress: Callable[[dict[str, Any]], None] | None,
) -> tuple[MBDPPolicy, dict[str, Any]]:
    """One bottom-up MBDP pass with the beliefs ``points[t]`` of each stage.

    Returns the policy and its ``stats`` (see :class:`MBDPResult`).
    """
    n = P.n

    stages: list[_Stage] = []
    Vn = np.zeros((1,) * n + (P.S,))  # beyond the last stage: one empty tree, value 0
    greedy_from: int | None = None
    ended_by: str | None = None
    pruned = False
    n_beliefs = 0
    for t in range(horizon - 1, -1, -1):
        K = 1 if greedy_from is not None else max_trees
        M = 1 if greedy_from is not None else max_observations
        K_next = Vn.shape[:-1]
        n_cands = [P.A[k] * K_next[k] ** P.Z[k] for k in range(n)]
        searched = [P.Z[k] if M is None else min(M, P.Z[k]) for k in range(n)]
        need = _enumeration_bytes(K_next, P.Z, searched)
        if greedy_from is None and not budget.fits(need):
            greedy_from, ended_by, K, M = t, "memory", 1, 1
            searched = [1] * n
            need = _enumeration_bytes(K_next, P.Z, searched)
        budget.reserve(need, f"the stage-{t} backup")
        keep_all = [n_cands[k] <= K and t > 0 for k in range(n)]
        if t > 0:
            pruned = pruned or any(n_cands[k] > K for k in range(n))
        chosen: list[dict[tuple, int]] = [{} for _ in range(n)]
        seen: set[bytes] = set()
        stage_points = [P.m.b0] if t == 0 else points[t]
        if not all(keep_all):
            for b in stage_points:
                started_all = all(keep_all[k] or chosen[k] for k in range(n))
                if greedy_from is None and started_all and budget.out_of_time():
                    greedy_from, ended_by = t, "time"
                    break
                key = np.round(b, 12).tobytes()
                if key in seen and not distinct:
                    continue  # the same belief would select the same trees again
                seen.add(key)
                n_beliefs += 1
                _select(P, b, Vn, M, K, keep_all, chosen, distinct and t > 0)
                if t == 0 or all(keep_all[k] or len(chosen[k]) >= K for k in range(n)):
                    break
        actions, tree_maps = [], []
        for k in range(n):
            if keep_all[k]:
                table = component_table((K_next[k],) * P.Z[k])
                acts_k = np.repeat(np.arange(P.A[k]), table.shape[0])
                maps_k = np.tile(table, (P.A[k], 1))
            else:
                trees = np.array(list(chosen[k]), dtype=np.int64).reshape(-1, 1 + P.Z[k])
                acts_k, maps_k = trees[:, 0], trees[:, 1:]
            actions.append(np.ascontiguousarray(acts_k, dtype=np.int64))
            tree_maps.append(np.ascontiguousarray(maps_k, dtype=np.int64))
        Q = int(np.prod([a.size for a in actions]))
        budget.reserve(array_bytes((Q, n_joint(P.Z), P.S)), f"the stage-{t} values")
        V = _stage_values(P, actions, tree_maps, Vn)
        stages.append(_Stage(actions, tree_maps, V))
        Vn = V
        if progress is not None:
            progress({"done": horizon - t, "stage": t, "trees": [a.size for a in actions]})
    stages.reverse()

    start = np.zeros(n, dtype=np.int64)
    policy = MBDPPolicy(
        [st.actions for st in stages],
        [st.maps for st in stages[:-1]],
        start,
        P.A,
        P.Z,
    )
    return policy, {
        "trees": [list(policy.n_trees(t)) for t in range(horizon)],
        "beliefs": n_beliefs,
        "pruned": pruned,
        "budget": ended_by,
        "greedy_from_stage": greedy_from,
        "dp_value": float(stages[0].V[tuple(start)] @ P.m.b0),
    }


def _best_response_sweep(P: _Problem, policy: MBDPPolicy, k: int, max_trees: int) -> MBDPPolicy:
    """Agent ``k``'s trees rebuilt as best responses to the others' fixed trees (one sweep).

    Bottom-up, as MBDP, but at the *multiagent* beliefs of ``policy``'s own execution: at
    stage ``t`` each belief is ``B(s, q^{-k})``, the distribution over the state and the
    others' trees given agent ``k``'s tree at ``t - 1`` and its last observation (from the
    occupancy of :func:`_occupancy`; stage 0: ``b0`` and the others' start trees), the
    ``max_trees`` most probable of them. At each, agent ``k`` keeps its best candidate
    ``(a^k, z^k -> q')`` against the others' trees, whose value is separable per own
    observation (Nair et al., IJCAI 2003, JESP's best response, restricted to ``K`` trees
    per stage). The others' trees are unchanged. Needs two or more agents.
    """
    n, H, S = P.n, policy.horizon, P.S
    others = [j for j in range(n) if j != k]
    occ = [Pt.copy() for _, Pt, _ in _occupancy(P.m, policy)]
    Zk = P.Z[k]
    Zo = tuple(P.Z[j] for j in others)
    new_acts: list[np.ndarray] = [np.empty(0, np.int64)] * H
    new_maps: list[np.ndarray] = [np.empty((0, Zk), np.int64)] * H
    V_next = None  # (K^k_{t+1}, Q^{-k}_{t+1}, S): values of (new tree, others' joint tree)
    for t in range(H - 1, -1, -1):
        sizes = policy.n_trees(t)
        Qo_sizes = tuple(sizes[j] for j in others)
        grid_o = component_table(Qo_sizes)  # (Qo, n - 1)
        acts_o = [policy.actions[t][j][grid_o[:, i]] for i, j in enumerate(others)]
        if t + 1 < H:
            nxt_sizes = policy.n_trees(t + 1)
            zc_o = component_table(Zo)  # (|Z^-k|, n - 1)
            nq_o = np.ravel_multi_index(
                tuple(
                    policy.next[t][j][grid_o[:, i][:, None], zc_o[None, :, i]]
                    for i, j in enumerate(others)
                ),
                tuple(nxt_sizes[j] for j in others),
            )  # (Qo, |Z^-k|)
        # the stage's beliefs B(s, q^-k)
        if t == 0:
            B = [np.zeros((len(grid_o), S))]
            B[0][np.ravel_multi_index(tuple(policy.start[j] for j in others), Qo_sizes)] = P.m.b0
        else:
            prev = policy.n_trees(t - 1)
            Pp = occ[t - 1].reshape(prev + (S,))
            Pp = np.moveaxis(Pp, k, 0).reshape(prev[k], -1, S)  # (K^k_{t-1}, Qo_{t-1}, S)
            grid_p = component_table(tuple(prev[j] for j in others))
            zc_o = component_table(Zo)
            nq_p = np.ravel_multi_index(
                tuple(
                    policy.next[t - 1][j][grid_p[:, i][:, None], zc_o[None, :, i]]
                    for i, j in enumerate(others)
                ),
                Qo_sizes,
            )  # (Qo_{t-1}, |Z^-k|)
            cands, mass = [], []
            for qk in range(prev[k]):
                ak = policy.actions[t - 1][k][qk]
                for zk in range(Zk):
                    Bq = np.zeros((len(grid_o), S))
                    for qo in range(len(grid_p)):
                        w = Pp[qk, qo]
                        if not w.any():
                            continue
                        ao = [policy.actions[t - 1][j][grid_p[qo, i]] for i, j in enumerate(others)]
                        comps = [0] * n
                        comps[k] = int(ak)
                        for i, j in enumerate(others):
                            comps[j] = int(ao[i])
                        a = int(P.ja[tuple(comps)])
                        Oa = P.O[a].reshape((S,) + P.Z)
                        Oa = np.moveaxis(Oa, 1 + k, 1)[:, zk].reshape(S, -1)  # (S, |Z^-k|)
                        pred = w @ P.T[a]  # (S,)
                        np.add.at(Bq, nq_p[qo], (pred[:, None] * Oa).T)
                    m = Bq.sum()
                    if m > 1e-12:
                        cands.append(Bq / m)
                        mass.append(m)
            order = np.argsort(-np.array(mass), kind="stable")[:max_trees]
            B = [cands[i] for i in order]
        # best candidate of agent k at each belief
        chosen: dict[tuple, int] = {}
        for Bq in B:
            best_val, best_tree = -math.inf, None
            for ak in range(P.A[k]):
                r = 0.0
                G = np.zeros((Zk, 1 if V_next is None else V_next.shape[0]))
                for qo in np.flatnonzero(Bq.any(axis=1)).tolist():
                    comps = [0] * n
                    comps[k] = ak
                    for i, j in enumerate(others):
                        comps[j] = int(acts_o[i][qo])
                    a = int(P.ja[tuple(comps)])
                    r += float(Bq[qo] @ P.R[a])
                    if V_next is None:
                        continue
                    pred = Bq[qo] @ P.T[a]  # (S,)
                    Oa = np.moveaxis(P.O[a].reshape((S,) + P.Z), 1 + k, 1).reshape(S, Zk, -1)
                    # G[zk, c] += gamma sum_{y, zo} pred[y] O[y, zk, zo] V_next[c, nq(qo, zo), y]
                    Vsel = V_next[:, nq_o[qo], :]  # (C, |Z^-k|, S)
                    G += P.gamma * np.einsum("y,yzo,coy->zc", pred, Oa, Vsel)
                maps = G.argmax(axis=1)
                val = r + float(G.max(axis=1).sum())
                if val > best_val:
                    best_val, best_tree = val, (ak,) + tuple(int(x) for x in maps)
            assert best_tree is not None
            chosen.setdefault(best_tree, len(chosen))
        trees = np.array(list(chosen), dtype=np.int64).reshape(-1, 1 + Zk)
        new_acts[t], new_maps[t] = trees[:, 0], trees[:, 1:]
        # values of (new tree of agent k, others' joint tree) at stage t
        Vt = np.empty((len(trees), len(grid_o), S))
        for c, tree in enumerate(trees):
            for qo in range(len(grid_o)):
                comps = [0] * n
                comps[k] = int(tree[0])
                for i, j in enumerate(others):
                    comps[j] = int(acts_o[i][qo])
                a = int(P.ja[tuple(comps)])
                v = np.array(P.R[a], dtype=float)
                if V_next is not None:
                    Oa = np.moveaxis(P.O[a].reshape((S,) + P.Z), 1 + k, 1).reshape(S, Zk, -1)
                    Vsel = V_next[tree[1:]][:, nq_o[qo], :]  # (Zk, |Z^-k|, S)
                    v = v + P.gamma * P.T[a] @ np.einsum("yzo,zoy->y", Oa, Vsel)
                Vt[c, qo] = v
        V_next = Vt
    actions = [list(stage) for stage in policy.actions]
    nexts = [list(stage) for stage in policy.next]
    for t in range(H):
        actions[t][k] = new_acts[t]
        if t < H - 1:
            nexts[t][k] = new_maps[t]
    start = list(policy.start)
    start[k] = 0
    return MBDPPolicy(actions, nexts, start, policy.n_actions, policy.n_observations)


def _check_settings(
    horizon: Any, max_trees: Any, max_observations: Any, heuristics: Any, belief_tries: Any
) -> dict[str, float]:
    """Check the settings (a :class:`ConfigError` names the bad one); the portfolio's weights."""
    named = (("horizon", horizon), ("max_trees", max_trees), ("belief_tries", belief_tries))
    for name, value in named:
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
            raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
    if max_observations is not None and (
        not isinstance(max_observations, (int, np.integer)) or max_observations < 1
    ):
        raise ConfigError(
            f"max_observations must be an integer >= 1 or None, got {max_observations!r}"
        )
    weights = dict(DEFAULT_HEURISTICS if heuristics is None else heuristics)
    for name, weight in weights.items():
        if name not in HEURISTICS:
            raise ConfigError(
                f"heuristics: unknown heuristic {name!r}; choose from {', '.join(HEURISTICS)}"
            )
        if not (isinstance(weight, (int, float)) and math.isfinite(weight) and weight >= 0):
            raise ConfigError(f"heuristics: weight of {name!r} must be >= 0, got {weight!r}")
    if not sum(weights.values()) > 0:
        raise ConfigError("heuristics: the weights must not all be 0")
    return weights
