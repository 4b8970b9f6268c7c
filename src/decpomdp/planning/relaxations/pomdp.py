"""The centralized POMDP bound: lower and upper bounds on the team's value with free communication.

If every agent sees every agent's observation, the team acts as one controller
on the joint belief ``b`` over states: the Dec-POMDP becomes the POMDP with
joint actions ``A = ×A^k``, joint observations ``Z = ×Z^k``, ``T (A, S, S)``,
``O (A, S, Z)``, expected reward ``R (A, S)`` and start ``b0`` (the
*communication relaxation*; Pynadath and Tambe, JAIR 2002, the "MTDP with free
communication"). Every decentralized policy is also a policy of this POMDP, so
its finite-horizon optimum bounds every decentralized value from above, and it
is at most the fully observable MMDP's value. Its optimal value with ``k``
steps to go, ``V*_k(b) = max_a [b . R_a + gamma sum_z P(z | b, a) V*_{k-1}(b^{a,z})]``,
``V*_0 = 0``, with the belief update ``b^{a,z}(y) ∝ O[a, y, z] sum_s b(s) T[a, s, y]``,
is bracketed by :func:`pomdp_bound` on the paper's criterion
``E[sum_{t<H} gamma^t r_t]`` (any horizon ``H``, any ``gamma`` in ``[0, 1]``):

- **Lower bound**: point-based backups (Pineau, Gordon and Thrun, IJCAI 2003;
  Spaan and Vlassis, JAIR 2005) of alpha vectors per stage, at belief points
  gathered by forward simulation from ``b0``. A backup at ``b`` builds
  ``alpha = R_a + gamma sum_z M_{a,z} alpha_{i(z)}`` (``M_{a,z}[s, y] = T[a, s, y] O[a, y, z]``)
  from the best ``alpha_{i(z)}`` of the stage below, so every vector is the exact
  value of a conditional plan and ``max_i alpha_i . b0`` is the value of a policy
  (the result's ``policy``); :meth:`CentralizedBound.lower_alpha` gives a stage's vectors.
- **Upper bound**: the fast informed bound (Hauskrecht, JAIR 2000, section 4.3)
  per stage, tightened by sawtooth interpolation of belief points whose values are
  upper backups (Hauskrecht 2000, section 5.3). Every few batches the FIB vectors
  themselves are re-bounded through the current upper bound of the stage below
  (:meth:`_Solver.tighten_bases`, the corner decomposition of
  :mod:`decpomdp.planning.relaxations._pomdp_points`).
- **Exploration**: after the simulated points, HSVI trials (Smith and Simmons,
  UAI 2004 and 2005): from ``b0``, act greedily on the upper bound and follow the
  observation with the largest weighted excess gap
  ``P(z | b, a) (U - L)(b^{a,z}) - P(z | b, a) eps gamma^{-(t+1)}`` (sampled in
  proportion to it, so that a batch of trials spreads), then back the points up
  from the end of the horizon to ``b0``.

The run ends when ``upper - lower <= gap * |upper|`` at ``b0``, or when the
:class:`~decpomdp.budget.Budget` runs out; then the bounds reached so far (both
valid at every moment) come back with ``converged=False`` and the budget's name.

**Work** is counted in *point backups* (:data:`WORK_UNIT`): the one-step backup of
one (belief, joint action) pair, i.e. its ``Z`` successor beliefs formed and bounded.
The fast informed bound and its tightening back up the ``S`` corners ``e_s`` under
every action, ``S A`` point backups per stage; exploration and the point updates
count the pairs they branch on. The count depends on the model, the settings and the
seed only, so a run that a work limit ends is the same on every machine and under
any load, while a time limit is a safety stop (:mod:`decpomdp.budget`).

**Memory**: before a :class:`~decpomdp.models.TIDecPOMDP` is flattened, the flat
arrays' size (:meth:`~decpomdp.models.TIDecPOMDP.flatten_peak_nbytes`) and the bound's
own arrays (:func:`bound_nbytes`) are estimated from the sizes alone and reserved in
the budget, so a model whose flat form does not fit (``twoCorridors_2``: 3.3 GiB of
``T`` and ``O``, twice that while flattening) is refused at once with the estimate.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from decpomdp.budget import Budget, BudgetExceeded, array_bytes, budget_record
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.models.joint import component_table, joint_index
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.relaxations._pomdp_points import (
    LowerSets,
    UpperSets,
    belief_key,
    distinct_rows,
)
from decpomdp.planning.relaxations.mmdp import solve_mmdp_finite
from decpomdp.planning.result import PlanResult, check_problem

__all__ = ["CentralizedBound", "CentralizedPolicy", "pomdp_bound", "bound_nbytes", "RELAXATION",
           "WORK_UNIT"]

RELAXATION = "centralized-pomdp"

#: What the bound's work budget counts (module docstring).
WORK_UNIT = "point backups"

#: HSVI explores toward this fraction of the target width (below 1: past the target, so that
#: the last stretch to the target is not explored by ever narrower trajectories).
_EXPLORE = 0.25

#: Bytes of the corners' successors kept in memory, or built at once per chunk.
_CORNER_CHUNK = 64 * 2**20

#: Rounds of one action per belief before the remaining candidates of an upper backup.
_ROUNDS = 2
#: Actions (those of highest upper bound) on which the lower bound is backed up.
_LOWER_ACTIONS = 4

#: How a trajectory chooses its actions: greedy on the upper bound (HSVI), on the
#: lower bound, on the MMDP's Q-values (QMDP), or uniformly at random.
_MODES = ("upper", "lower", "qmdp", "random")


@dataclass(frozen=True)
class _Plans:
    """The lower bound's conditional plans (a frozen copy of :class:`LowerSets`)."""

    alpha: tuple[np.ndarray, ...]  # alpha[k] (N_k, S), k = steps to go
    action: tuple[np.ndarray, ...]  # action[k] (N_k,) joint action
    succ: tuple[np.ndarray, ...]  # succ[k] (N_k, Z) index into stage k - 1


@dataclass(frozen=True)
class CentralizedBound:
    """The centralized bound's typed extra (:attr:`PlanResult.extra` of method ``"bound"``):
    its counters, and the point sets that bound the optimum at any belief.

    The :class:`~decpomdp.planning.result.PlanResult` itself says the bracket: ``value``
    is the lower bound, the exact value of the centralized policy (``policy``, a
    :class:`CentralizedPolicy` in mode ``"plan"``); ``upper`` the upper bound, on the
    centralized optimum and hence on every decentralized policy; ``gap`` their relative
    gap; ``optimal`` True when they meet (to rounding); ``work`` the point backups spent;
    ``stats`` the counters (``fib_upper``: the fast informed bound alone; ``blind_lower``:
    the best blind policy; ``stalled``: exploration found nothing to improve) and the
    budget's record (:func:`decpomdp.budget.budget_record`).

    Attributes
    ----------
    horizon, discount : the criterion ``E[sum_{t<H} gamma^t r_t]``.
    converged : whether ``upper - lower <= gap * |upper|`` was reached.
    n_points : belief points of the upper bound, over all stages.
    iterations : batches of trajectories explored (the first one simulated).
    n_alpha : alpha vectors (conditional plans) kept, over all stages.
    n_beliefs : distinct beliefs visited, over all stages.
    gap_target : the requested relative gap.
    problem : the model's name.
    relaxation : ``"centralized-pomdp"``.
    """

    horizon: int
    discount: float
    converged: bool = False
    n_points: int = 0
    iterations: int = 0
    n_alpha: int = 0
    n_beliefs: int = 0
    gap_target: float = 0.01
    problem: str = "model"
    relaxation: str = RELAXATION
    _plans: _Plans | None = field(default=None, repr=False, compare=False)
    _model: DecPOMDP | None = field(default=None, repr=False, compare=False)
    _upper: UpperSets | None = field(default=None, repr=False, compare=False)

    def plan_record(self, result: PlanResult, keys: dict[str, Any]) -> dict[str, Any]:
        """The JSON record of ``decpomdp bound`` (:meth:`PlanResult.to_dict`): the bound's
        keys, then the plan ``keys`` (``method``, ``value``, ``optimal``, ``complete``,
        ``work``, ``work_unit``, the settings, ...), with ``work_limit`` and ``time_limit``:
        the record says how it was budgeted."""
        record = {
            "problem": self.problem,
            "relaxation": self.relaxation,
            "lower": result.value,
            "upper": result.upper,
            "gap": result.gap,
            "gap_target": self.gap_target,
            "horizon": result.horizon,
            "discount": result.discount,
            "seconds": result.seconds,
            "converged": self.converged,
            "budget": result.budget,
            "iterations": self.iterations,
            "n_points": self.n_points,
            "n_alpha": self.n_alpha,
            "n_beliefs": self.n_beliefs,
        }
        for key, value in keys.items():
            record.setdefault(key, value)
        record.setdefault("work_limit", result.stats.get("work_limit"))
        record.setdefault("time_limit", result.stats.get("time_limit"))
        return record

    @property
    def has_upper_sets(self) -> bool:
        """Whether the stage-wise upper sets are here (:meth:`upper_values`): not when the
        bound was built by hand, or a budget ended the run before its first iteration."""
        return self._upper is not None

    def _parts(self) -> tuple[DecPOMDP, _Plans]:
        if self._plans is None or self._model is None:
            raise ConfigError("this CentralizedBound carries no plans (it was built by hand)")
        return self._model, self._plans

    def bounds_at(self, belief: np.ndarray, steps: int) -> tuple[float, float]:
        """``(lower, upper)`` bounds on ``V*_steps(belief)``, the optimum with ``steps`` to go.

        ``belief`` : (S,) a distribution over states; ``0 <= steps <= horizon``.
        """
        if self._plans is None or self._upper is None:
            raise ConfigError("this CentralizedBound carries no point sets (it was built by hand)")
        assert self.horizon is not None
        if not 0 <= steps <= self.horizon:
            raise ConfigError(f"steps must lie in [0, {self.horizon}], got {steps}")
        b = np.asarray(belief, dtype=np.float64)[None, :]
        lower = float(np.max(b @ self._plans.alpha[steps].T))
        return lower, float(self._upper.value(steps, b)[0])

    def lower_alpha(self, steps: int) -> np.ndarray:
        """The lower bound's alpha vectors with ``steps`` to go, ``(n_plans, S)``, a copy.

        Row ``i`` is the exact value vector of a conditional plan with ``steps`` steps
        (``steps = 0``: the single zero vector), so ``max_i alpha_i . b`` is a lower bound on
        ``V*_steps(b)``, exact for the policy that picks the best plan at ``b``; it is
        positively homogeneous, so ``max_i alpha_i . tau`` with ``tau = P(z | b, a) b^{a,z}``
        (unnormalised) is ``P(z | b, a)`` times that bound at ``b^{a,z}``.
        ``0 <= steps <= horizon``.
        """
        _, plans = self._parts()
        assert self.horizon is not None
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or not (
            0 <= steps <= self.horizon
        ):
            raise ConfigError(f"steps must be an integer in [0, {self.horizon}], got {steps!r}")
        return plans.alpha[int(steps)].copy()

    def upper_values(self, steps: int, beliefs: np.ndarray) -> np.ndarray:
        """The upper bound on ``V*_steps`` at each row of ``beliefs (N, S)``, ``(N,)``.

        The sawtooth evaluation of the stage's upper set, vectorised; positively
        homogeneous, so unnormalised rows ``tau = P(z | b, a) b^{a,z}`` give
        ``P(z | b, a)`` times the bound at ``b^{a,z}`` (the occupancy search's payoffs,
        :mod:`decpomdp.planning.occupancy._bound`). ``0 <= steps <= horizon``.
        """
        if self._upper is None:
            raise ConfigError("this CentralizedBound carries no point sets (it was built by hand, "
                              "or a budget ended it before its first iteration)")
        assert self.horizon is not None
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or not (
            0 <= steps <= self.horizon
        ):
            raise ConfigError(f"steps must be an integer in [0, {self.horizon}], got {steps!r}")
        rows = np.asarray(beliefs, dtype=np.float64)
        if rows.ndim != 2:
            raise ConfigError(f"beliefs must be a 2-d array (N, S), got shape {rows.shape}")
        return np.asarray(self._upper.value(int(steps), rows), dtype=np.float64)

    def plan_value(self) -> float:
        """The exact expected score of the result's policy (``mode="plan"``) by forward
        propagation.

        Propagates the joint distribution of the state and the plan being followed,
        ``P(s_t, i_t)``, through ``T``, ``O`` and the plans' successor tables, and sums
        ``gamma^t E[R(a_t, s_t)]``: an evaluation independent of the alpha vectors, equal
        to the lower bound (the result's ``value``) up to rounding.
        """
        model, plans = self._parts()
        H = self.horizon
        assert H is not None
        nodes = np.array([int(np.argmax(plans.alpha[H] @ model.b0))])
        mass = model.b0[None, :].copy()  # (nodes, S): P(s_t = s, i_t = node)
        value = 0.0
        for t in range(H):
            k = H - t
            actions = plans.action[k][nodes]
            value += self.discount**t * float(np.einsum("ns,ns->", mass, model.R[actions]))
            if k == 1:
                break
            # P(s', z, node) for every node, then merge the rows that continue with one plan
            predicted = np.empty_like(mass)
            for a in np.unique(actions):
                predicted[actions == a] = mass[actions == a] @ model.T[a]
            nxt = predicted[:, :, None] * model.O[actions]
            succ = plans.succ[k][nodes]  # (nodes, Z)
            nodes, inverse = np.unique(succ.ravel(), return_inverse=True)
            merged = np.zeros((len(nodes), model.n_states))
            np.add.at(merged, inverse.reshape(succ.shape), nxt.transpose(0, 2, 1))
            mass = merged
        return value

    def centralized_policy(self, mode: Literal["plan", "belief"] = "plan") -> CentralizedPolicy:
        """The lower bound's centralized policy (a :class:`~decpomdp.policy.Policy`), new.

        ``mode="plan"`` follows the conditional plan of ``argmax_i alpha_i . b0``:
        its expected score is exactly the lower bound (it is the result's ``policy``).
        ``mode="belief"`` tracks the joint belief and re-selects the best plan at every
        step; its value is at least the lower bound (by induction on the steps to go).
        """
        model, plans = self._parts()
        assert self.horizon is not None
        return CentralizedPolicy(model, plans, self.horizon, mode)


class CentralizedPolicy:
    """The centralized POMDP policy of the bound (implements ``Policy``).

    It is **not** a decentralized policy: :meth:`observe` uses *all* agents'
    observations (``observations`` is the joint observation, one entry per agent)
    to choose the next joint action, as a team with free communication would.
    Only the communication relaxation may be scored with it; its scores are not
    achievable by agents that see only their own observations.
    """

    def __init__(self, model: DecPOMDP, plans: _Plans, horizon: int, mode: str = "plan"):
        if mode not in ("plan", "belief"):
            raise ConfigError(f"mode must be 'plan' or 'belief', got {mode!r}")
        self._model, self._plans, self._horizon, self.mode = model, plans, horizon, mode
        self._actions = component_table(model.n_actions)
        self.reset()

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return self._model.n_agents

    def to_record(self) -> dict[str, Any]:
        """The policy-file record (kind ``"centralized-pomdp"``, :mod:`.acting`), exact floats.

        In mode ``"plan"`` only the plans reachable from the start plan are written (the
        policy never leaves them, so it acts the same); in mode ``"belief"`` every plan,
        since the best one is chosen afresh at each step.
        """
        plans = self._plans
        if self.mode == "plan":
            plans = _reachable(plans, self._horizon, self._model.b0)
        return {
            "mode": self.mode,
            "horizon": self._horizon,
            "alpha": [a.tolist() for a in plans.alpha],
            "action": [a.tolist() for a in plans.action],
            "succ": [a.tolist() for a in plans.succ],
        }

    @classmethod
    def from_record(cls, record: dict[str, Any], model: Any) -> CentralizedPolicy:
        """The policy of a :meth:`to_record` record, on ``model`` (needed: it tracks beliefs)."""
        if model is None:
            raise ConfigError("a centralized-pomdp policy file needs its model to be read")
        flat = model.flatten()
        plans = _Plans(
            alpha=tuple(np.asarray(a, dtype=np.float64).reshape(-1, flat.n_states)
                        for a in record["alpha"]),
            action=tuple(np.asarray(a, dtype=np.int64) for a in record["action"]),
            succ=tuple(np.asarray(a, dtype=np.int64).reshape(-1, flat.n_joint_observations)
                       for a in record["succ"]),
        )
        return cls(flat, plans, int(record["horizon"]), record.get("mode", "plan"))

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Back to ``b0`` with ``H`` steps to go (``rng`` unused: the policy is deterministic)."""
        self._k = self._horizon
        self._belief = self._model.b0.copy()
        self._node = int(np.argmax(self._plans.alpha[self._k] @ self._belief))
        self._joint_action: int | None = None

    def act(self, u: np.ndarray | None = None) -> np.ndarray:
        """Every agent's component of the plan's joint action, ``(n_agents,)`` (``u`` unused)."""
        if self._k < 1:
            raise ConfigError(f"the policy's horizon of {self._horizon} steps is used up")
        if self.mode == "belief":
            self._node = int(np.argmax(self._plans.alpha[self._k] @ self._belief))
        self._joint_action = int(self._plans.action[self._k][self._node])
        return self._actions[self._joint_action].copy()

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        """Move on with the *joint* observation (all agents' ``observations``)."""
        model = self._model
        a = joint_index([int(c) for c in actions], model.n_actions)
        z = joint_index([int(c) for c in observations], model.n_observations)
        if self.mode == "plan":
            self._node = int(self._plans.succ[self._k][self._node, z])
        else:
            b = model.O[a, :, z] * (self._belief @ model.T[a])
            mass = b.sum()
            # An impossible observation keeps the prediction (as the belief trackers do).
            self._belief = b / mass if mass > 0.0 else self._belief @ model.T[a]
        self._k -= 1


def _reachable(plans: _Plans, horizon: int, b0: np.ndarray) -> _Plans:
    """The plans that the plan-mode policy can reach from ``b0``'s best plan, renumbered.

    Stage ``H`` keeps the start plan alone (so ``argmax_i alpha_i . b0`` still picks it),
    each stage below the plans a kept plan continues with; ``succ`` is remapped.
    """
    keep = [np.zeros(1, dtype=np.int64) for _ in range(horizon + 1)]
    keep[horizon] = np.array([int(np.argmax(plans.alpha[horizon] @ b0))])
    for k in range(horizon, 1, -1):
        keep[k - 1] = np.unique(plans.succ[k][keep[k]])
    succ = [plans.succ[0][keep[0]]]
    for k in range(1, horizon + 1):
        succ.append(np.searchsorted(keep[k - 1], plans.succ[k][keep[k]]).astype(np.int64))
    return _Plans(
        alpha=tuple(plans.alpha[k][keep[k]] for k in range(horizon + 1)),
        action=tuple(plans.action[k][keep[k]] for k in range(horizon + 1)),
        succ=tuple(succ),
    )


def _register_policy_file() -> None:
    """Make the centralized policy savable by :func:`decpomdp.planning.policies.acting.save_policy_file`."""
    from decpomdp.planning.policies.acting import register_kind

    register_kind("centralized-pomdp", CentralizedPolicy, CentralizedPolicy.to_record,
                  CentralizedPolicy.from_record)


_register_policy_file()


@dataclass
class _Solver:
    """The state of one run: the model's arrays, both bounds' point sets, the visited beliefs."""

    T: np.ndarray
    Oz: np.ndarray
    R: np.ndarray
    b0: np.ndarray
    gamma: float
    horizon: int
    lower: LowerSets
    upper: UpperSets
    qmdp: np.ndarray  # (H, S, A): MMDP Q-values, qmdp[t] with H - t steps to go
    budget: Budget
    visited: list[np.ndarray] = field(default_factory=list)
    keys: list[dict[bytes, int]] = field(default_factory=list)
    spread: float = 0.5  # share of HSVI trajectories that draw a non-greedy action

    def __post_init__(self) -> None:
        self._corners: tuple[int, np.ndarray, np.ndarray] | None = None
        # reading the resident memory costs a file read: the meter checks it every 64 backups
        self._meter = Meter(self.budget, every=64)

    def tighten_bases(self) -> float:
        """Re-bound every stage's FIB Q-values through the current upper bound (bottom up).

        ``Q'_k(s, a) = R(a, s) + gamma sum_z U_{k-1}(tau_{s,a,z})``, ``tau_{s,a,z}(y) =
        T[a, s, y] O[a, y, z]`` (the successors of the corners, :meth:`_corner_chunks`);
        see :class:`UpperSets`.
        Returns the largest decrease of a Q-value.
        """
        A, S = self.R.shape
        Z = self.Oz.shape[1]
        chunks = self._corner_chunks()
        drop = 0.0
        for k in range(1, self.horizon + 1):
            # one point backup per corner and action: S A of them per stage
            self.budget.spend(S * A, "tightening the fast informed bound")
            self.budget.check_time("tightening the fast informed bound")
            values = np.zeros(S * A * Z)
            for lo, rows, live in chunks():
                values[lo + live] = self.upper.value(k - 1, rows)
            Q = self.R.T + self.gamma * values.reshape(S, A, Z).sum(axis=2)
            drop = max(drop, self.upper.tighten_base(k, Q))
        return drop

    def _corner_chunks(self) -> Callable[[], Any]:
        """The corners' successors ``tau_{s,a,z}`` with positive mass, in chunks of states.

        Returns a function yielding ``(offset, rows, live)`` per chunk: ``rows`` the
        successors of the chunk's ``(s, a, z)`` with positive mass and ``live`` their flat
        indices from ``offset``. Kept in memory when the whole set takes at most 64 MiB,
        else rebuilt chunk by chunk on each pass (each chunk reserved in the budget).
        """
        A, S = self.R.shape
        Z = self.Oz.shape[1]
        per_state = array_bytes((A * Z, S))
        step = max(1, _CORNER_CHUNK // per_state)

        def build(lo: int) -> tuple[int, np.ndarray, np.ndarray]:
            hi = min(S, lo + step)
            self.budget.reserve(per_state * (hi - lo) * 2, "the corners' successors")
            # tau[s, a, z, y] = T[a, s, y] O[a, y, z] for the chunk's states s
            tau = self.T[:, lo:hi].transpose(1, 0, 2)[:, :, None, :] * self.Oz[None]
            tau = tau.reshape(-1, S)
            live = np.flatnonzero(tau.sum(axis=1) > 0.0)
            return lo * A * Z, np.ascontiguousarray(tau[live]), live

        if self._corners is None and per_state * S <= _CORNER_CHUNK:
            self._corners = build(0)
        if self._corners is not None:
            cached = self._corners
            return lambda: iter([cached])
        return lambda: (build(lo) for lo in range(0, S, step))

    def branch(self, k: int, beliefs: np.ndarray, actions: np.ndarray, lower: bool = True):
        """Successors of ``(b_j, a_j)`` for each row, with the stage ``k - 1`` bounds there.

        Returns ``tau (m, Z, S)`` (unnormalised: ``tau[j, z].sum() = P(z | b_j, a_j)``),
        ``uv (m, Z)`` the upper bound at each successor and ``QU (m,)``
        ``= b_j . R_{a_j} + gamma sum_z uv``; with ``lower`` also ``lv``, ``li (m, Z)``
        (the best plan of stage ``k - 1`` at each successor) and ``QL (m,)``.
        """
        m, S = beliefs.shape
        A, Z = self.Oz.shape[:2]
        nbytes = array_bytes((m, S)) + array_bytes((m, Z, S)) * 3 + self.upper.nbytes_for(
            m * Z, k - 1
        )
        # the work first (m point backups), so that a work limit stops every machine at the
        # same backup; a large request is reserved now, small ones are left to the meter
        self.budget.spend(m, "backing up beliefs")
        if nbytes > 2**24:
            self.budget.reserve(nbytes, "the successor beliefs of a backup")
        self._meter.tick("backing up beliefs")
        predicted = np.empty((m, S))
        for a in np.unique(actions):
            sel = actions == a
            predicted[sel] = beliefs[sel] @ self.T[a]
        tau = predicted[:, None, :] * self.Oz[actions]  # (m, Z, S)
        flat = tau.reshape(-1, S)
        live = flat.sum(axis=1) > 0.0
        rb = np.einsum("ms,ms->m", beliefs, self.R[actions])
        uv = np.zeros(m * Z)
        uv[live] = self.upper.value(k - 1, flat[live])
        uv = uv.reshape(m, Z)
        out = {"tau": tau, "uv": uv, "QU": rb + self.gamma * uv.sum(axis=1)}
        if lower:
            lv = np.zeros(m * Z)
            li = np.zeros(m * Z, dtype=np.int64)
            lv[live], li[live] = self.lower.value(k - 1, flat[live])
            lv, li = lv.reshape(m, Z), li.reshape(m, Z)
            out.update(lv=lv, li=li, QL=rb + self.gamma * lv.sum(axis=1))
        return out

    def backup(self, k: int, beliefs: np.ndarray, lower: bool = True) -> dict[str, np.ndarray]:
        """Both bounds' one-step backups at ``beliefs (K, S)`` with ``k`` steps to go.

        Returns ``QU (K, A)``: upper bounds on ``Q*_k(b, a)``, the smaller of the backup
        ``b . R_a + gamma sum_z U_{k-1}(tau_{b,a,z})`` and ``b . Q_{k, a}`` (the stage's FIB
        vectors, themselves upper bounds on ``Q*_k``). Actions are backed up in two rounds,
        first the best by ``b . Q_{k, a}``, then only those whose ``b . Q_{k, a}`` exceeds the
        best backed-up value (the others cannot be the maximum, and keep ``b . Q_{k, a}``).
        With ``lower``: ``QL (K, A)`` (``-inf`` where not backed up) and ``li (K, A, Z)``,
        for the actions whose upper bound exceeds the lower bound's current value at ``b``
        (no other action can improve it), and ``L (K,)`` that current value.
        """
        K = len(beliefs)
        A, Z = self.Oz.shape[:2]
        base = beliefs @ self.upper.fib[k]  # (K, A)
        QU = base.copy()
        done = np.zeros((K, A), dtype=bool)
        best = np.full(K, -np.inf)
        for round_ in range(_ROUNDS + 1):
            open_ = (base > best[:, None]) & ~done
            if round_ < _ROUNDS:
                # one action per belief: its best by b . Q_{k, a} among those still open
                i = np.flatnonzero(open_.any(axis=1))
                a = np.where(open_[i], base[i], -np.inf).argmax(axis=1)
            else:
                i, a = np.nonzero(open_)
            if len(i) == 0:
                break
            QU[i, a] = np.minimum(self.branch(k, beliefs[i], a, lower=False)["QU"], base[i, a])
            done[i, a] = True
            best = np.where(done, QU, -np.inf).max(axis=1)
        out = {"QU": QU}
        if lower:
            current = self.lower.value(k, beliefs)[0]
            QL = np.full((K, A), -np.inf)
            li = np.zeros((K, A, Z), dtype=np.int64)
            hopeful = QU > current[:, None] + 1e-12 * (1.0 + np.abs(current[:, None]))
            if A > _LOWER_ACTIONS:
                # the lower bound is backed up on the actions of highest upper bound only
                top = np.argsort(-QU, axis=1)[:, :_LOWER_ACTIONS]
                mask = np.zeros_like(hopeful)
                np.put_along_axis(mask, top, True, axis=1)
                hopeful &= mask
            i, a = np.nonzero(hopeful)
            if len(i):
                got = self.branch(k, beliefs[i], a, lower=True)
                QL[i, a], li[i, a] = got["QL"], got["li"]
            out.update(QL=QL, li=li, L=current)
        return out

    def update(self, k: int, beliefs: np.ndarray) -> int:
        """Point-based backups of both bounds at ``beliefs (K, S)`` (stage ``k``); returns changes.

        The lower bound gains the plan ``(a*, i(z))`` at each belief where it beats
        the stage's best vector there; the upper bound gains ``(b, max_a QU)``.
        """
        out = self.backup(k, beliefs, lower=True)
        K = len(beliefs)
        rows = np.arange(K)
        best = out["QL"].argmax(axis=1)
        nxt = out["li"][rows, best]  # (K, Z)
        current = out["L"]
        gain = out["QL"][rows, best] > current + 1e-12 * (1.0 + np.abs(current))
        changes = 0
        if gain.any():
            a, nz = best[gain], nxt[gain]
            cont = self.lower.alpha[k - 1][nz]  # (m, Z, S)
            mixed = (self.Oz[a] * cont).sum(axis=1)  # (m, S): sum_z O[a, y, z] alpha_z(y)
            alphas = np.empty_like(mixed)
            for action in np.unique(a):
                sel = a == action
                alphas[sel] = self.R[action] + self.gamma * (mixed[sel] @ self.T[action].T)
            first = distinct_rows(alphas)
            self.lower.add(k, alphas[first], a[first], nz[first])
            changes += len(first)
        changes += self.upper.add(k, beliefs, out["QU"].max(axis=1))
        return changes

    def remember(self, k: int, beliefs: np.ndarray) -> None:
        """Record the distinct beliefs visited with ``k`` steps to go."""
        keys, new = self.keys[k], []
        for b in beliefs:
            key = belief_key(b)
            if key not in keys:
                keys[key] = len(keys)
                new.append(b)
        if new:
            self.visited[k] = np.concatenate([self.visited[k], np.array(new)])

    def bounds(self) -> tuple[float, float]:
        """``(lower, upper)`` at ``b0``."""
        b0 = self.b0[None, :]
        return float(self.lower.value(self.horizon, b0)[0][0]), float(
            self.upper.value(self.horizon, b0)[0]
        )

    def _upper_actions(
        self,
        k: int,
        t: int,
        beliefs: np.ndarray,
        QU: np.ndarray,
        eps: float,
        gen: np.random.Generator,
    ) -> np.ndarray:
        """HSVI's actions: greedy on ``QU`` for the first trajectory at each belief; the others
        draw among the actions that may still be optimal, in proportion to their excess
        ``QU(b, a) - L(b) - eps gamma^{-t}``, so that a batch refutes several at once.
        """
        actions = QU.argmax(axis=1)
        if self.spread <= 0.0 or len(actions) < 2:
            return actions
        low = self.lower.value(k, beliefs)[0]
        excess = np.maximum(QU - low[:, None] - _excess_threshold(eps, self.gamma, t), 0.0)
        draw = (gen.random(len(actions)) < self.spread) & (excess.sum(axis=1) > 0.0)
        draw[0] = False
        if draw.any():
            cum = np.cumsum(excess[draw], axis=1)
            u = gen.random(int(draw.sum()))[:, None] * cum[:, -1:]
            actions[draw] = np.minimum((u >= cum).sum(axis=1), QU.shape[1] - 1)
        return actions

    def explore(self, modes: np.ndarray, eps: float, gen: np.random.Generator) -> int:
        """One batch of trajectories from ``b0`` (one per entry of ``modes``), then backups.

        Forward: at each stage the trajectories' distinct beliefs get their upper
        Q-values (and lower ones where a trajectory needs them), each picks its action by its mode,
        and its observation by ``P(z | b, a)`` (simulated modes) or by the excess
        gap (``"upper"``, HSVI); an HSVI trajectory ends where no observation has
        a positive excess. Backward: the visited beliefs are backed up from the
        last stage to the first, so improvements reach ``b0``. Returns the number
        of changes to the point sets.
        """
        H = self.horizon
        A = self.R.shape[0]
        beliefs = np.repeat(self.b0[None, :], len(modes), axis=0)
        path: list[np.ndarray] = []
        changes = 0
        for t in range(H):
            k = H - t
            self.budget.check_time("exploring beliefs")
            first = distinct_rows(beliefs)
            uniq = beliefs[first]
            inverse = _inverse(beliefs, uniq)
            self.remember(k, uniq)
            path.append(uniq)
            if k == 1:
                break
            need_lower = bool((modes == 1).any())
            out = self.backup(k, uniq, lower=need_lower)
            out = {key: value[inverse] for key, value in out.items()}
            actions = np.empty(len(modes), dtype=np.int64)
            for m, mode in enumerate(_MODES):
                sel = modes == m
                if not sel.any():
                    continue
                if mode == "upper":
                    actions[sel] = self._upper_actions(k, t, beliefs[sel], out["QU"][sel], eps,
                                                       gen)
                elif mode == "lower":
                    actions[sel] = out["QL"][sel].argmax(axis=1)
                elif mode == "qmdp":
                    actions[sel] = (beliefs[sel] @ self.qmdp[t]).argmax(axis=1)
                else:
                    actions[sel] = gen.integers(0, A, size=int(sel.sum()))
            hsvi = modes == 0
            chosen = self.branch(k, beliefs, actions, lower=bool(hsvi.any()))
            tau = chosen["tau"]  # (K, Z, S)
            prob = tau.sum(axis=2)  # (K, Z)
            weight = prob.copy()
            if hsvi.any():
                threshold = _excess_threshold(eps, self.gamma, t + 1)
                excess = np.maximum(chosen["uv"] - chosen["lv"] - prob * threshold, 0.0)
                weight[hsvi] = excess[hsvi]
            total = weight.sum(axis=1)
            alive = total > 0.0
            if not alive.any():
                break
            u = gen.random(len(modes))
            cum = np.cumsum(weight[alive], axis=1)
            z = np.minimum((u[alive, None] * cum[:, -1:] >= cum).sum(axis=1), weight.shape[1] - 1)
            tau = tau[alive, z]
            beliefs = tau / tau.sum(axis=1, keepdims=True)
            modes = modes[alive]
        for t in range(len(path) - 1, -1, -1):
            self.budget.check_time("backing up beliefs")
            changes += self.update(H - t, path[t])
        return changes


def _inverse(rows: np.ndarray, distinct: np.ndarray) -> np.ndarray:
    """For each row of ``rows``, the index of the equal row of ``distinct`` (to 12 decimals)."""
    lookup = {belief_key(b): i for i, b in enumerate(distinct)}
    return np.array([lookup[belief_key(b)] for b in rows], dtype=np.int64)


def _excess_threshold(eps: float, gamma: float, t: int) -> float:
    """HSVI's target width at depth ``t``: ``eps gamma^{-t}`` (``inf`` past the first step at 0)."""
    if gamma == 0.0:
        return eps if t == 0 else np.inf
    with np.errstate(over="ignore"):
        return float(eps * gamma ** (-t))


def _options(
    gap: float, batch: int, simulated: int, max_iterations: int | None, spread: float,
    tighten: int, interpolation: str, engine: str,
) -> dict[str, Any]:
    """The method's own options, checked (a :class:`ConfigError` names the bad one)."""

    def count(name: str, value: Any, low: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
        return int(value)

    def number(name: str, value: Any) -> float:
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{name} must be a number, got {value!r}") from None

    gap, spread = number("gap", gap), number("spread", spread)
    if not (gap >= 0.0 and math.isfinite(gap)):
        raise ConfigError(f"gap must be a finite number >= 0, got {gap}")
    if not 0.0 <= spread <= 1.0:
        raise ConfigError(f"spread must lie in [0, 1], got {spread}")
    if interpolation not in ("fib", "corner"):
        raise ConfigError(f"interpolation must be 'fib' or 'corner', got {interpolation!r}")
    if engine not in ("compiled", "reference"):
        raise ConfigError(f"engine must be 'compiled' or 'reference', got {engine!r}")
    return {
        "gap_target": gap,
        "batch": count("batch", batch, 1),
        "simulated": count("simulated", simulated, 1),
        "max_iterations": None if max_iterations is None else count(
            "max_iterations", max_iterations, 0),
        "spread": spread,
        "tighten": count("tighten", tighten, 0),
        "interpolation": interpolation,
        "engine": engine,
    }


def bound_nbytes(n_actions: int, n_states: int, n_observations: int, horizon: int) -> int:
    """Bytes the bound allocates beyond the flat model, estimated from the sizes alone.

    ``O`` by observation ``(A, Z, S)``; one action's fast-informed backup, ``(S, Z A)``
    twice; four ``(H + 1, S, A)`` stage arrays (the FIB, the blind plans, the MMDP's
    ``Q`` and the points' kernel arrays); the corners' successors, at most two chunks of
    :data:`_CORNER_CHUNK` (:meth:`_Solver._corner_chunks`). The point sets grow during the
    run and are checked as they do (:meth:`_Solver.branch`).
    """
    A, S, Z, H = (int(n_actions), int(n_states), int(n_observations), int(horizon))
    corners = min(array_bytes((S * A * Z, S)), max(_CORNER_CHUNK, array_bytes((A * Z, S))))
    return (array_bytes((A, Z, S)) + 2 * array_bytes((S, Z * A))
            + 4 * array_bytes((H + 1, S, A)) + 2 * corners)


def _gib(nbytes: int) -> str:
    """``nbytes`` in GiB, two decimals (as :meth:`Budget.reserve` writes them)."""
    return f"{nbytes / 2**30:.2f} GiB"


def _flatten(
    model: Any, horizon: Any, discount: float | None, budget: Budget,
    progress: Callable[[dict[str, Any]], None] | None,
) -> tuple[DecPOMDP, int, float]:
    """The flat model, ``H`` and ``gamma``, after reserving the memory they and the bound need.

    The estimate (the flattening's peak, or the flat arrays plus :func:`bound_nbytes`,
    whichever is larger) comes from the sizes alone and is reserved *before* anything is
    allocated, so a model that does not fit is refused in a moment with the estimate in
    the :class:`BudgetExceeded` message, instead of after minutes of flattening.
    """
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
        raise ConfigError(f"horizon must be an integer >= 1, got {horizon!r}")
    if not isinstance(model, DecPOMDP | TIDecPOMDP) and hasattr(model, "ti"):
        model = model.ti()  # a generated factored problem (robot-grid): its TI form is small
    if not hasattr(model, "n_joint_actions"):
        raise ConfigError(f"model must be a DecPOMDP or TIDecPOMDP, got {type(model).__name__}")
    A, S, Z = model.n_joint_actions, model.n_states, model.n_joint_observations
    own = bound_nbytes(A, S, Z, int(horizon))
    flattening = isinstance(model, TIDecPOMDP) and not model.is_flattened
    if flattening:
        flat_bytes, peak = model.flat_nbytes(), model.flatten_peak_nbytes()
        arrays = f"T {(A, S, S)}" + ("" if model.O is not None else f" and O {(A, S, Z)}")
        sizes = f"{_gib(flat_bytes)}, {_gib(peak)} while flattening"
        budget.reserve(max(peak, flat_bytes + own), f"the flat model of {model.name} "
                       f"({arrays}: {sizes}) and the bound's arrays ({_gib(own)})")
        if progress is not None:
            progress({"building": "flat model", "shape": (A, S, S), "bytes": flat_bytes,
                      "peak_bytes": peak,
                      "text": f"flattening {model.name}: {arrays}, {sizes}"})
    else:
        budget.reserve(own, f"the bound's arrays for {S} states, {A} joint actions and "
                            f"{Z} joint observations")
    start = time.perf_counter()
    flat, H, gamma = check_problem(model, horizon, discount)
    if flattening and progress is not None:
        progress({"built": "flat model", "seconds": time.perf_counter() - start})
    assert H is not None
    return flat, H, gamma


@dataclass
class _Run:
    """What one run holds so far: whatever a budget stop leaves is turned into the result."""

    flat: DecPOMDP
    horizon: int
    gamma: float
    budget: Budget
    options: dict[str, Any]
    lower_sets: LowerSets | None = None
    mmdp: Any = None
    solver: _Solver | None = None
    iterations: int = 0
    stalled: bool = False
    fib_upper: float = float("nan")
    blind_lower: float = float("nan")
    ended: str | None = None


@planner("bound", WORK_UNIT, problem=_flatten)
def pomdp_bound(
    run: Run,
    *,
    gap: float = 0.01,
    batch: int = 16,
    simulated: int = 64,
    max_iterations: int | None = None,
    spread: float = 0.5,
    tighten: int = 3,
    interpolation: Literal["fib", "corner"] = "fib",
    engine: Literal["compiled", "reference"] = "compiled",
) -> Outcome:
    """Bracket the centralized POMDP's optimal ``H``-step value from ``b0`` (module docstring).

    The vocabulary's arguments are the harness's (:func:`~decpomdp.planning.harness.planner`):
    ``model`` a DecPOMDP or TIDecPOMDP, flattened on entry once the memory that takes is
    reserved (module docstring); ``horizon`` ``H >= 1`` steps; ``discount`` in ``[0, 1]``
    (default: the model's); ``seed`` seeds the simulated trajectories and the HSVI draws;
    the work budget counts point backups (:data:`WORK_UNIT`; deterministic), time and
    memory are safety stops, and when one runs out the bounds reached come back with
    ``budget`` naming it; ``progress`` hears ``{"building", "bytes", "text", ...}`` before
    something large is built (the flat model, the initial bounds, each FIB stage with
    ``"eta_seconds"``) and ``{"done", "lower", "upper", "gap", "work"}`` after each
    iteration.

    Parameters
    ----------
    gap : float
        Stop when ``upper - lower <= gap * |upper|`` (0: run until the bounds meet).
    batch, simulated, max_iterations : int
        HSVI trajectories per iteration; trajectories of the first, simulated, iteration
        (QMDP-greedy, random and lower-greedy); a cap on iterations (``None``: none). The
        cap counts batches of trajectories, not point backups, so it is not the work
        budget: a batch's backups depend on the beliefs it reaches.
    spread : float
        Share of the HSVI trajectories that draw their action, at each step, among those
        whose upper bound still exceeds the lower one by more than the target (0: HSVI).
    tighten : int
        Every this many iterations, re-bound the FIB Q-values of every stage through the
        upper bound of the stage below (:meth:`_Solver.tighten_bases`; 0: never).
    interpolation, engine : str
        The sawtooth's remainder bound, ``"fib"`` (tighter) or ``"corner"`` (Hauskrecht's);
        its evaluation, ``"compiled"`` (Numba) or ``"reference"`` (NumPy; equal results).

    Returns
    -------
    PlanResult
        ``method="bound"``; ``value`` the lower bound and ``upper`` the upper bound; the
        lower bound's centralized policy (``policy``); ``settings`` the options as run
        (``gap_target`` the gap) and ``seed``; ``extra`` a :class:`CentralizedBound`
        (counters and point sets).

    Raises
    ------
    ConfigError
        A bad argument (it names itself).
    BudgetExceeded
        ``"memory"`` when not even the flat model and the initial bounds fit.
    """
    options = _options(gap, batch, simulated, max_iterations, spread, tighten, interpolation,
                       engine)
    assert run.horizon is not None
    state = _Run(run.model, run.horizon, run.discount, run.budget, options)
    with run.stoppable("computing the centralized bound"):
        _initial_bounds(state, run.progress)
        _iterate(state, run.rng, run.progress)
    state.ended = run.ended
    return _result(state, {"seed": run.seed, **options})


def _initial_bounds(run: _Run, progress: Callable[[dict[str, Any]], None] | None) -> None:
    """The blind plans, the MMDP and the fast informed bound: the first bracket."""
    flat, H, gamma, options = run.flat, run.horizon, run.gamma, run.options
    A, S, Z = flat.n_joint_actions, flat.n_states, flat.n_joint_observations
    if progress is not None:
        nbytes = bound_nbytes(A, S, Z, H)
        progress({"building": "initial bounds", "bytes": nbytes,
                  "text": f"the blind plans, the MMDP and the fast informed bound "
                          f"({H} stages, {_gib(nbytes)})"})
    Oz = np.ascontiguousarray(flat.O.transpose(0, 2, 1))
    run.lower_sets = LowerSets(flat.T, flat.R, gamma, H, Z)
    run.mmdp = solve_mmdp_finite(flat, H, gamma)
    upper = UpperSets(flat.T, Oz, flat.R, gamma, H, options["interpolation"], options["engine"],
                      run.budget, progress)
    run.solver = _Solver(
        T=flat.T,
        Oz=Oz,
        R=flat.R,
        b0=flat.b0,
        gamma=gamma,
        horizon=H,
        lower=run.lower_sets,
        upper=upper,
        qmdp=run.mmdp.Q,
        budget=run.budget,
        spread=options["spread"],
        visited=[np.zeros((0, S)) for _ in range(H + 1)],
        keys=[{} for _ in range(H + 1)],
    )
    run.blind_lower, run.fib_upper = run.solver.bounds()


def _iterate(run: _Run, gen: np.random.Generator,
             progress: Callable[[dict[str, Any]], None] | None) -> None:
    """Batches of trajectories and backups until the gap, a cap, a stall or a budget ends it."""
    solver, options = run.solver, run.options
    assert solver is not None
    gap = options["gap_target"]
    lower, upper = run.blind_lower, run.fib_upper
    while not _done(lower, upper, gap):
        if options["max_iterations"] is not None and run.iterations >= options["max_iterations"]:
            break
        run.budget.check_time("exploring beliefs")
        eps = _EXPLORE * gap * abs(upper)
        if run.iterations == 0:
            modes = gen.choice([1, 2, 3], size=options["simulated"], p=[0.25, 0.5, 0.25])
        else:
            modes = np.zeros(options["batch"], dtype=np.int64)
            modes[: options["batch"] // 8] = 1  # a few lower-greedy trajectories keep plans coming
        changes = solver.explore(modes.astype(np.int64), eps, gen)
        run.iterations += 1
        if options["tighten"] and run.iterations % options["tighten"] == 0:
            changes += int(solver.tighten_bases() > 0.0)
        lower, upper = solver.bounds()
        if run.iterations % 5 == 0 or changes == 0:
            solver.lower.prune(solver.visited)
        if progress is not None:
            progress({"done": run.iterations, "lower": lower, "upper": upper,
                      "gap": _relative(lower, upper), "work": run.budget.work})
        if changes == 0 and run.iterations > 1:
            run.stalled = True
            break


def _result(run: _Run, settings: dict[str, Any]) -> Outcome:
    """The bound's outcome from what the run reached (after a budget stop too)."""
    flat, H, solver = run.flat, run.horizon, run.solver
    if solver is None:
        if run.lower_sets is None or run.mmdp is None or run.ended is None:
            raise BudgetExceeded("memory", "not even the initial bounds fit in the memory budget")
        # the budget ran out while the FIB was computed: the blind plans and the MMDP bracket it
        sets = run.lower_sets
        plans = _Plans(tuple(sets.alpha), tuple(sets.action), tuple(sets.succ))
        lower, upper = float(np.max(sets.alpha[H] @ flat.b0)), float(run.mmdp.value)
        run.blind_lower, n_points, n_alpha, n_beliefs, upper_sets = lower, 0, sets.size(), 0, None
    else:
        solver.lower.prune(solver.visited)
        lower, upper = solver.bounds()
        plans = _Plans(
            alpha=tuple(a.copy() for a in solver.lower.alpha),
            action=tuple(a.copy() for a in solver.lower.action),
            succ=tuple(a.copy() for a in solver.lower.succ),
        )
        n_points, n_alpha = solver.upper.size(), solver.lower.size()
        n_beliefs, upper_sets = sum(len(v) for v in solver.visited), solver.upper
    gap = settings["gap_target"]
    return Outcome(
        CentralizedPolicy(flat, plans, H, "plan"),
        lower,
        upper,
        optimal=_done(lower, upper, 0.0),
        budget=run.ended,
        stats={"fib_upper": run.fib_upper, "blind_lower": run.blind_lower,
               "stalled": run.stalled, **budget_record(run.budget, run.ended, WORK_UNIT)},
        settings=settings,
        extra=CentralizedBound(
            horizon=H,
            discount=run.gamma,
            converged=_done(lower, upper, gap),
            n_points=n_points,
            iterations=run.iterations,
            n_alpha=n_alpha,
            n_beliefs=n_beliefs,
            gap_target=gap,
            problem=flat.name,
            _plans=plans,
            _model=flat,
            _upper=upper_sets,
        ),
    )


def _relative(lower: float, upper: float) -> float:
    """``(upper - lower) / |upper|``, or ``upper - lower`` when ``upper`` is 0."""
    return (upper - lower) / abs(upper) if upper != 0.0 else upper - lower


def _done(lower: float, upper: float, gap: float) -> bool:
    """``upper - lower <= gap |upper|``, with a rounding allowance of ``1e-9 (1 + |upper|)``."""
    return upper - lower <= gap * abs(upper) + 1e-9 * (1.0 + abs(upper))
