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
  (:attr:`PomdpBound.policy`); :meth:`PomdpBound.lower_alpha` gives a stage's vectors.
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

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from decpomdp._rng import RngLike
from decpomdp.budget import Budget, BudgetExceeded, budget_record, resolve_budget
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.models.joint import component_table, joint_index
from decpomdp.planning._blas import single_threaded_blas
from decpomdp.planning.relaxations._pomdp_points import UpperSets, _Plans, _reachable
from decpomdp.planning.relaxations._pomdp_run import (
    _done,
    _flatten,
    _initial_bounds,
    _iterate,
    _options,
    _relative,
    _Run,
)
from decpomdp.planning.relaxations._pomdp_solver import bound_nbytes
from decpomdp.planning.result import PlanResult, legacy_positional, resolve_seed
from decpomdp.simulate import run_episodes

__all__ = ["PomdpBound", "CentralizedPolicy", "pomdp_bound", "bound_nbytes", "RELAXATION",
           "WORK_UNIT"]

RELAXATION = "centralized-pomdp"

#: What the bound's work budget counts (module docstring).
WORK_UNIT = "point backups"


@dataclass(frozen=True)
class PomdpBound(PlanResult):
    """Lower and upper bounds on the centralized POMDP's optimal value from ``b0``.

    A :class:`~decpomdp.planning.result.PlanResult` of method ``"bound"``: ``value`` is
    the lower bound, the exact value of the centralized :attr:`policy`; ``upper`` the
    upper bound; ``optimal`` True when the two meet (to rounding), so that the policy is
    optimal for the relaxation; ``work`` the point backups spent (``work_unit``).

    Attributes
    ----------
    lower : float
        ``max_i alpha_i . b0`` (= ``value``): the exact value of the centralized policy
        :attr:`policy` (so at most the centralized optimum).
    upper : float
        An upper bound on the centralized optimum, hence on every decentralized policy.
    policy : CentralizedPolicy
        The lower bound's policy in mode ``"plan"`` (:meth:`centralized_policy`); calling
        it, ``bound.policy(mode)``, is the deprecated form of :meth:`centralized_policy`.
    horizon, discount : the criterion ``E[sum_{t<H} gamma^t r_t]``.
    seconds : wall-clock time of the run.
    converged : whether ``upper - lower <= gap * |upper|`` was reached.
    budget : ``None``, or ``"work"`` / ``"time"`` / ``"memory"`` when that budget ended the run.
    n_points : belief points of the upper bound, over all stages.
    iterations : batches of trajectories explored (the first one simulated).
    relaxation : ``"centralized-pomdp"``.
    gap_target : the requested relative gap.
    n_alpha : alpha vectors (conditional plans) kept, over all stages.
    n_beliefs : distinct beliefs visited, over all stages.
    problem : the model's name.
    stats : counters (``fib_upper``: the fast informed bound alone; ``blind_lower``:
        the best blind policy; ``stalled``: exploration found nothing to improve) and
        the budget's record (:func:`decpomdp.budget.budget_record`).
    """

    converged: bool = False
    n_points: int = 0
    iterations: int = 0
    relaxation: str = RELAXATION
    gap_target: float = 0.01
    n_alpha: int = 0
    n_beliefs: int = 0
    problem: str = "model"
    _plans: _Plans | None = field(default=None, repr=False, compare=False)
    _model: DecPOMDP | None = field(default=None, repr=False, compare=False)
    _upper: UpperSets | None = field(default=None, repr=False, compare=False)

    @property
    def lower(self) -> float:
        """The lower bound: :attr:`value`, the exact value of :attr:`policy`."""
        return self.value

    @property
    def gap(self) -> float:
        """``(upper - lower) / |upper|`` (``upper - lower`` when ``upper`` is 0)."""
        return _relative(self.lower, self.upper)

    def to_dict(self) -> dict[str, Any]:
        """The JSON record of ``decpomdp bound``: the bound's keys, then the plan keys.

        The plan keys of :meth:`PlanResult.to_dict` (``method``, ``value``, ``optimal``,
        ``complete``, ``work``, ``work_unit``, the settings, ...) follow the bound's own,
        with ``work_limit`` and ``time_limit``: the record says how it was budgeted.
        """
        record = {
            "problem": self.problem,
            "relaxation": self.relaxation,
            "lower": self.lower,
            "upper": self.upper,
            "gap": self.gap,
            "gap_target": self.gap_target,
            "horizon": self.horizon,
            "discount": self.discount,
            "seconds": self.seconds,
            "converged": self.converged,
            "budget": self.budget,
            "iterations": self.iterations,
            "n_points": self.n_points,
            "n_alpha": self.n_alpha,
            "n_beliefs": self.n_beliefs,
        }
        for key, value in super().to_dict().items():
            record.setdefault(key, value)
        record.setdefault("work_limit", self.stats.get("work_limit"))
        record.setdefault("time_limit", self.stats.get("time_limit"))
        return record

    @property
    def has_upper_sets(self) -> bool:
        """Whether the stage-wise upper sets are here (:meth:`upper_values`): not when the
        bound was built by hand, or a budget ended the run before its first iteration."""
        return self._upper is not None

    def _parts(self) -> tuple[DecPOMDP, _Plans]:
        if self._plans is None or self._model is None:
            raise ConfigError("this PomdpBound carries no plans (it was built by hand)")
        return self._model, self._plans

    def bounds_at(self, belief: np.ndarray, steps: int) -> tuple[float, float]:
        """``(lower, upper)`` bounds on ``V*_steps(belief)``, the optimum with ``steps`` to go.

        ``belief`` : (S,) a distribution over states; ``0 <= steps <= horizon``.
        """
        if self._plans is None or self._upper is None:
            raise ConfigError("this PomdpBound carries no point sets (it was built by hand)")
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
            raise ConfigError("this PomdpBound carries no point sets (it was built by hand, "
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
        """The exact expected score of :attr:`policy` (``mode="plan"``) by forward propagation.

        Propagates the joint distribution of the state and the plan being followed,
        ``P(s_t, i_t)``, through ``T``, ``O`` and the plans' successor tables, and sums
        ``gamma^t E[R(a_t, s_t)]``: an evaluation independent of the alpha vectors, equal
        to :attr:`lower` up to rounding.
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
        its expected score is exactly :attr:`lower` (it is :attr:`policy`).
        ``mode="belief"`` tracks the joint belief and re-selects the best plan at every
        step; its value is at least :attr:`lower` (by induction on the steps to go).
        """
        model, plans = self._parts()
        assert self.horizon is not None
        return CentralizedPolicy(model, plans, self.horizon, mode)

    def simulate(
        self,
        n_episodes: int = 1000,
        rng: RngLike = 0,
        mode: Literal["plan", "belief"] = "plan",
    ) -> np.ndarray:
        """Deprecated: ``decpomdp.evaluation.evaluate(model, bound.policy, test_steps=H,
        episodes=n, discount=gamma, seed=rng)[0]`` gives the same scores, bit for bit.

        Discounted scores ``sum_{t<H} gamma^t r_t`` of runs of the policy in ``mode``,
        ``(n_episodes,)``, through the one Monte Carlo path
        :func:`decpomdp.simulate.run_episodes` (``1 + H (n + 2)`` uniforms per run).
        """
        warnings.warn(
            "PomdpBound.simulate is deprecated and will be removed in the next release; use "
            "decpomdp.evaluation.evaluate(model, bound.policy, test_steps=H, episodes=n, "
            "discount=gamma, seed=rng) (or bound.centralized_policy('belief'))",
            DeprecationWarning,
            stacklevel=2,
        )
        if isinstance(n_episodes, bool) or not isinstance(n_episodes, int | np.integer) or (
            n_episodes < 1
        ):
            raise ConfigError(f"n_episodes must be an integer >= 1, got {n_episodes!r}")
        policy = self.centralized_policy(mode)
        model = self._model
        assert model is not None and self.horizon is not None
        return run_episodes(model, policy, test_steps=self.horizon, episodes=int(n_episodes),
                            discount=self.discount, rng=rng)


class CentralizedPolicy:
    """The centralized POMDP policy of a :class:`PomdpBound` (implements ``Policy``).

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

    def __call__(self, mode: Literal["plan", "belief"] = "plan") -> CentralizedPolicy:
        """Deprecated: ``bound.policy(mode)`` was a method; use ``bound.centralized_policy(mode)``.

        Returns a new policy of the same plans in ``mode``.
        """
        warnings.warn(
            "bound.policy(mode) is deprecated and will stop working in the next release: "
            "bound.policy is the plan-mode policy itself; use bound.centralized_policy(mode)",
            DeprecationWarning,
            stacklevel=2,
        )
        return CentralizedPolicy(self._model, self._plans, self._horizon, mode)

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


def pomdp_bound(
    model: DecPOMDP | TIDecPOMDP,
    horizon: int,
    *legacy: Any,
    discount: float | None = None,
    seed: RngLike = 0,
    budget: Budget | None = None,
    work_limit: int | None = None,
    time_limit: float | None = None,
    memory_limit: int | str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    gap: float = 0.01,
    batch: int = 16,
    simulated: int = 64,
    max_iterations: int | None = None,
    spread: float = 0.5,
    tighten: int = 3,
    interpolation: Literal["fib", "corner"] = "fib",
    engine: Literal["compiled", "reference"] = "compiled",
) -> PomdpBound:
    """Bracket the centralized POMDP's optimal ``H``-step value from ``b0`` (module docstring).

    Parameters
    ----------
    model : DecPOMDP or TIDecPOMDP
        Flattened on entry, once the memory that takes is reserved (module docstring).
    horizon : int
        ``H >= 1`` steps. ``*legacy``: the deprecated positional ``discount``.
    discount : float, optional
        ``gamma`` in ``[0, 1]`` (default: the model's).
    seed : int, SeedSequence or Generator
        Seeds the simulated trajectories and the HSVI draws.
    budget, work_limit, time_limit, memory_limit
        A ready :class:`Budget`, or its limits (:func:`decpomdp.budget.resolve_budget`):
        point backups (:data:`WORK_UNIT`; deterministic), seconds and bytes (safety
        stops). When one runs out, the bounds reached come back with ``budget`` naming it.
    progress : callable, optional
        Hears ``{"building", "bytes", "text", ...}`` before something large is built (the
        flat model, the initial bounds, each FIB stage with ``"eta_seconds"``) and
        ``{"done", "lower", "upper", "gap", "work"}`` after each iteration.
    gap : float
        Stop when ``upper - lower <= gap * |upper|`` (0: run until the bounds meet).
    batch, simulated, max_iterations : int
        HSVI trajectories per iteration; trajectories of the first, simulated, iteration
        (QMDP-greedy, random and lower-greedy); a cap on iterations (``None``: none).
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
    PomdpBound
        ``value`` (= ``lower``) and ``upper``, the lower bound's policy (:attr:`policy`).

    Raises
    ------
    ConfigError
        A bad argument (it names itself).
    BudgetExceeded
        ``"memory"`` when not even the flat model and the initial bounds fit.
    """
    start = time.perf_counter()
    # called here, not under a decorator, so that the warning names the caller's line
    (discount,) = legacy_positional("pomdp_bound", legacy, ("discount",), {"discount": discount})
    options = _options(gap, batch, simulated, max_iterations, spread, tighten, interpolation,
                       engine)
    gen, seed_value = resolve_seed(seed)
    budget = resolve_budget(budget, time_limit, memory_limit, work_limit)
    with single_threaded_blas():
        flat, H, gamma = _flatten(model, horizon, discount, budget, progress)
        run = _Run(flat, H, gamma, budget, options)
        try:
            _initial_bounds(run, progress)
            _iterate(run, gen, progress)
        except BudgetExceeded as error:
            run.ended = error.budget
        settings = {"seed": seed_value, **options}
        return _result(run, settings, time.perf_counter() - start)
def _result(run: _Run, settings: dict[str, Any], seconds: float) -> PomdpBound:
    """The :class:`PomdpBound` of what the run reached (after a budget stop too)."""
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
    return PomdpBound(
        policy=CentralizedPolicy(flat, plans, H, "plan"),
        value=lower,
        upper=upper,
        horizon=H,
        discount=run.gamma,
        method="bound",
        optimal=_done(lower, upper, 0.0),
        seconds=seconds,
        stats={"fib_upper": run.fib_upper, "blind_lower": run.blind_lower,
               "stalled": run.stalled, **budget_record(run.budget, run.ended, WORK_UNIT)},
        budget=run.ended,
        work=int(run.budget.work),
        work_unit=WORK_UNIT,
        settings=settings,
        converged=_done(lower, upper, gap),
        n_points=n_points,
        iterations=run.iterations,
        gap_target=gap,
        n_alpha=n_alpha,
        n_beliefs=n_beliefs,
        problem=flat.name,
        _plans=plans,
        _model=flat,
        _upper=upper_sets,
    )
