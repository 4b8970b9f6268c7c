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
  (:meth:`_Solver.tighten_bases` of :mod:`~decpomdp.planning.relaxations._pomdp_solver`,
  the corner decomposition of :mod:`decpomdp.planning.relaxations._pomdp_points`).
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

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from decpomdp.budget import BudgetExceeded, budget_record
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table, joint_index
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.relaxations._pomdp_points import UpperSets, _Plans, _reachable
from decpomdp.planning.relaxations._pomdp_run import (
    _done,
    _flatten,
    _initial_bounds,
    _iterate,
    _options,
    _Run,
)
from decpomdp.planning.relaxations._pomdp_solver import bound_nbytes
from decpomdp.planning.result import PlanResult

__all__ = ["CentralizedBound", "CentralizedPolicy", "pomdp_bound", "bound_nbytes", "RELAXATION",
           "WORK_UNIT"]

RELAXATION = "centralized-pomdp"

#: What the bound's work budget counts (module docstring).
WORK_UNIT = "point backups"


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


def _register_policy_file() -> None:
    """Make the centralized policy savable
    (:func:`decpomdp.planning.policies.acting.save_policy_file`)."""
    from decpomdp.planning.policies.acting import register_kind

    register_kind("centralized-pomdp", CentralizedPolicy, CentralizedPolicy.to_record,
                  CentralizedPolicy.from_record)


_register_policy_file()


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
