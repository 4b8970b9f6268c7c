"""Stochastic finite-state controllers for infinite-horizon discounted Dec-POMDPs.

Each agent ``k`` runs an ``N``-node controller: in node ``q`` it draws its action
from ``psi^k[q, a]``, and on observing ``z`` moves to node ``q'`` with probability
``eta^k[q, z, q']``; it starts in node ``q`` with probability ``iota^k[q]``
(Bernstein, Hansen and Zilberstein, IJCAI 2005; Amato, Bernstein and Zilberstein,
JAAMAS 2010). For two agents the controllers' value solves the linear system
over joint nodes and states (the Bellman equation of the Markov chain they induce)

    V(q, s) = sum_a Psi(q, a) [R(a, s) + gamma sum_{s', z} T(a, s, s') O(a, s', z)
              sum_{q'} H(q, z, q') V(q', s')],

``Psi(q, a) = prod_k psi^k(q_k, a_k)``, ``H(q, z, q') = prod_k eta^k(q_k, z_k, q'_k)``,
and the value from the start is ``J = sum_{q, s} iota(q) b0(s) V(q, s)``.

The controllers are optimised by gradient ascent (Adam) on softmax logits of
``psi``, ``eta`` and ``iota``, using the exact gradient of ``J``: with the
discounted occupancy ``d = (I - gamma M)^{-T} (iota b0)``,
``dJ/dPsi(q, a) = sum_s d(q, s) Q(q, s, a)`` and
``dJ/dH(q, z, q') = gamma sum_{s'} F(q, z, s') V(q', s')`` (the policy-gradient
theorem for the joint controller; cf. Meuleau, Peshkin, Kim and Kaelbling,
UAI 1999), from several random starts. The ``H-step score`` is computed exactly
by propagating the joint distribution over nodes and states.

Two entry points: :func:`optimize_controllers` (the infinite-horizon optimiser, which
returns the controllers' arrays as a :class:`ControllerResult`) and :func:`controllers`,
the same search in the planner vocabulary (SPEC 10), which returns a
:class:`~decpomdp.planning.result.PlanResult` whose policy is a
:class:`~decpomdp.planning.policies.acting.ControllerPolicy`.

The chain and its exact value and gradient are :mod:`~decpomdp.planning.controllers._system`'s;
the restarts (local search, then gradient ascent) :mod:`~decpomdp.planning.controllers._restarts`'s.

**Work.** Both count their work in *evaluations* (:data:`WORK_UNIT`): one exact
evaluation of a joint controller, i.e. one linear solve of the system above, for a
candidate of the local search or (with the gradient, two solves of one matrix) for
one gradient step of one restart. The count depends only on the model, the settings
and the seed, so a ``work_limit`` stops the search at the same evaluation on every
machine; ``time_limit`` and ``memory_limit`` are safety stops.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from decpomdp._rng import RngLike
from decpomdp.budget import Budget, BudgetExceeded, array_bytes, resolve_budget
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.planning._blas import blas_single_threaded
from decpomdp.planning._budgeting import Meter, guarded
from decpomdp.planning.controllers._restarts import _DOING, _restarts
from decpomdp.planning.controllers._system import _evaluate, _to_shape, controller_system
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.policies.acting import ControllerPolicy
from decpomdp.planning.result import check_problem, resolve_seed

__all__ = [
    "WORK_UNIT",
    "ControllerResult",
    "controllers",
    "optimize_controllers",
    "controller_system",
]

#: What the controllers' work budget counts (module docstring).
WORK_UNIT = "evaluations"

#: The largest discount the half-open ``[0, 1)`` admits (for :func:`check_problem`).
_BELOW_ONE = math.nextafter(1.0, 0.0)


def _check_two_agents(model: DecPOMDP) -> None:
    if model.n_agents != 2:
        raise ConfigError(
            f"finite-state controllers are implemented for two agents; {model.name!r} has "
            f"{model.n_agents}"
        )


def _problem(model: Any, horizon: Any, discount: Any) -> tuple[DecPOMDP, int | None, float]:
    """The flat two-agent model, ``H`` (``None``: infinite) and ``gamma < 1``, or ConfigError.

    The discount is checked here first, with the hint the CLI has always given, since the
    bundled files of undiscounted problems (Dec-Tiger) have discount 1.
    """
    if hasattr(model, "discount"):
        gamma = model.discount if discount is None else discount
        try:
            ok = 0.0 <= float(gamma) < 1.0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ConfigError(
                f"controllers need a discount in [0, 1), got {gamma} (pass --discount 0.95)"
            )
    flat, H, gamma = check_problem(
        model, horizon, discount, max_discount=_BELOW_ONE, allow_infinite=True
    )
    _check_two_agents(flat)
    return flat, H, gamma


def _count(name: str, value: Any, low: int) -> int:
    """``value`` as an int ``>= low``, or a ConfigError naming the setting."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class _Settings:
    """The search's options, checked (:func:`_settings`)."""

    n_nodes: int
    restarts: int
    iterations: int
    learning_rate: float
    local_search: int


def _settings(
    model: DecPOMDP, n_nodes: Any, restarts: Any, iterations: Any, learning_rate: Any,
    local_search: Any,
) -> _Settings:
    """Checked options; ``local_search=None`` becomes its default for the system's order."""
    N = _count("n_nodes", n_nodes, 1)
    try:
        rate_ok = math.isfinite(float(learning_rate)) and float(learning_rate) > 0
    except (TypeError, ValueError):
        rate_ok = False
    if not rate_ok:
        raise ConfigError(f"learning_rate must be a positive number, got {learning_rate!r}")
    if local_search is None:
        size = N * N * model.n_states  # the linear system's order; a solve costs ~ size^3
        local_search = (
            2000 if size <= 128 else 1000 if size <= 400 else 300 if size <= 800 else 100
        )
    return _Settings(
        n_nodes=N,
        restarts=_count("restarts", restarts, 1),
        iterations=_count("iterations", iterations, 0),
        learning_rate=learning_rate,
        local_search=_count("local_search", local_search, 0),
    )




@dataclass(frozen=True, eq=False)
class ControllerResult:
    """The best stochastic controllers found, their value and their finite-horizon score.

    Attributes
    ----------
    value : float
        Infinite-horizon discounted value from ``b0`` (exact linear solve).
    n_nodes : int
        Nodes per agent ``N``.
    psi : tuple of (N, |A^k|) float64
        Action distribution of each node.
    eta : tuple of (N, |Z^k|, N) float64
        Node transition distribution for each node and observation.
    iota : tuple of (N,) float64
        Start node distribution.
    discount : float
    restarts : int
        Random starts run (one that a budget interrupted included).
    restart_values : list of float
        Final value of each start (for an interrupted one: its best so far).
    seconds : float
    budget : str or None
        ``"work"``, ``"time"`` or ``"memory"`` when that budget stopped the search early
        (the controllers are then the best found before it), ``None`` otherwise.
    work : int
        Evaluations spent (:data:`WORK_UNIT`).
    work_unit : str
    """

    value: float
    n_nodes: int
    psi: tuple[np.ndarray, ...]
    eta: tuple[np.ndarray, ...]
    iota: tuple[np.ndarray, ...]
    discount: float
    restarts: int
    restart_values: list[float]
    seconds: float
    _model: DecPOMDP = field(repr=False)
    budget: str | None = None
    work: int = 0
    work_unit: str = WORK_UNIT

    @blas_single_threaded
    def score(self, horizon: int = 50) -> float:
        """Exact ``E[sum_{t<horizon} gamma^t r_t]`` from ``b0`` under the controllers."""
        r, M, _, _ = controller_system(self._model, self.psi, self.eta, self.discount)
        start = np.outer(np.outer(self.iota[0], self.iota[1]).ravel(), self._model.b0).ravel()
        x, total = start, 0.0
        rr = r.ravel()
        for t in range(int(horizon)):
            total += self.discount**t * float(x @ rr)
            x = x @ M
        return float(total)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready arrays (``psi[k][q][a]``, ``eta[k][q][z][q']``, ``iota[k][q]``)."""
        return {
            "n_nodes": self.n_nodes,
            "psi": [p.tolist() for p in self.psi],
            "eta": [e.tolist() for e in self.eta],
            "iota": [i.tolist() for i in self.iota],
        }


@blas_single_threaded
def optimize_controllers(
    model: DecPOMDP,
    n_nodes: int,
    *,
    discount: float | None = None,
    restarts: int = 8,
    iterations: int = 150,
    seed: RngLike = 0,
    time_limit: float | None = None,
    learning_rate: float = 0.2,
    local_search: int | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    memory_limit: int | str | None = None,
    budget: Budget | None = None,
    work_limit: int | None = None,
) -> ControllerResult:
    """Best ``n_nodes``-node stochastic controllers per agent, from random restarts.

    Restarts ``0 (mod 3)`` (i) draw random deterministic controllers (the same
    for both agents where their sizes allow), (ii) improve them by iterated local
    search over deterministic controllers (:func:`_local_search`), and (iii)
    polish the result, softened to logits ``1.5 * one_hot``, by Adam ascent on
    the exact gradient of the value (module docstring). The other restarts run
    the gradient ascent alone, from logits drawn from ``N(0, 0.1^2)`` (``1 mod 3``)
    or ``N(0, 1)`` (``2 mod 3``). Where an evaluation is cheap (``N^2 |S| <= 128``,
    Dec-Tiger up to 8 nodes) every restart is of the first kind, alternately with
    identical and independent initial controllers. Local search is what escapes Dec-Tiger's
    always-listen optimum; gradient steps from stochastic controllers are what
    cross the grid's plateaus (deterministic robots that never meet their goals).
    The best controllers over all restarts are kept.

    Parameters
    ----------
    model : flat (or TI, flattened here) two-agent Dec-POMDP.
    n_nodes : nodes per agent ``N >= 1``.
    discount : ``gamma`` in ``[0, 1)`` (default: the model's).
    restarts : random starts (>= 1), seeded by ``seed``.
    iterations : Adam steps per start (>= 0; 0: deterministic controllers only).
    seed : an int >= 0, a SeedSequence or a Generator.
    time_limit : seconds, a safety stop: the search ends after the first evaluation past it.
    memory_limit : bytes of resident memory (or a size such as ``"4G"``; default: half of
        the machine's), checked before the linear systems are first built and every 16
        evaluations.
    work_limit : evaluations (:data:`WORK_UNIT`, >= 1; default: none). Without one the
        search is still finite and deterministic: at most ``restarts * (2 * local_search
        + iterations + 2)`` evaluations.
    budget : a ready :class:`~decpomdp.budget.Budget` (instead of the three limits).
        When a budget ends the search, the best controllers so far are returned and
        ``budget`` names it (``BudgetExceeded`` only if not one was evaluated).
    learning_rate : Adam step size on the logits (> 0).
    local_search : trial evaluations allowed to the iterated local search of each restart
        (default: 2000, 1000, 300 or 100 for systems of order ``N^2 |S|`` up to 128, 400,
        800, or more).
    progress : called with ``{"building", "bytes"}`` before the linear system is first
        built, then after each start with ``{"done", "restarts", "best", "work"}``.

    Raises
    ------
    ConfigError
        Not two agents, a discount outside ``[0, 1)``, or a bad setting.
    """
    model, _, gamma = _problem(model, None, discount)
    settings = _settings(model, n_nodes, restarts, iterations, learning_rate, local_search)
    gen, _ = resolve_seed(seed)
    budget = resolve_budget(budget, time_limit, memory_limit, work_limit)
    return _search(model, gamma, settings, gen, budget, progress)


def _search(model, gamma, settings, gen, budget, progress) -> ControllerResult:
    """:func:`optimize_controllers` after its arguments are checked."""
    start_time = time.perf_counter()
    work_before = budget.work
    N = settings.n_nodes
    order = N * N * model.n_states
    # the chain's matrix, I - gamma M, the solves' LU copies and the gradient's products
    nbytes = 6 * array_bytes((order, order)) + 4 * array_bytes(_to_shape(model))
    what = f"the {N}-node controllers' linear system (order {order})"
    if progress is not None:
        progress({"building": what, "bytes": nbytes})
    budget.reserve(nbytes, what)
    meter = Meter(budget, every=16)  # one tick after each evaluation (work: _spend)
    ended: str | None = None
    state: dict[str, Any] = {"best": (-np.inf, None), "run": (-np.inf, None), "values": []}
    try:
        with guarded(_DOING):
            _restarts(model, gamma, settings, gen, meter, progress, state)
    except BudgetExceeded as error:
        ended = error.budget
        run = state["run"]
        if run[1] is not None:  # the interrupted restart: its best so far counts
            state["values"].append(float(run[0]))
            if run[0] > state["best"][0]:
                state["best"] = run
        if state["best"][1] is None:  # (only a memory stop before the first evaluation)
            raise
    probs = state["best"][1]
    psi, eta, iota = (probs[0], probs[1]), (probs[2], probs[3]), (probs[4], probs[5])
    value, _ = _evaluate(model, psi, eta, iota, gamma, grad=False)  # outside the budget
    return ControllerResult(
        value=float(value),
        n_nodes=N,
        psi=psi,
        eta=eta,
        iota=iota,
        discount=gamma,
        restarts=len(state["values"]),
        restart_values=state["values"],
        seconds=time.perf_counter() - start_time,
        _model=model,
        budget=ended,
        work=int(budget.work - work_before),
    )


def _checked(model: Any, horizon: Any, discount: Any, budget: Budget,
             progress: Any) -> tuple[DecPOMDP, int | None, float]:
    """:func:`_problem` as the harness's problem check."""
    return _problem(model, horizon, discount)


@planner("controllers", WORK_UNIT, allow_infinite=True, max_discount=_BELOW_ONE,
         problem=_checked)
def controllers(
    run: Run,
    *,
    n_nodes: int = 2,
    restarts: int = 8,
    iterations: int = 150,
    learning_rate: float = 0.2,
    local_search: int | None = None,
) -> Outcome:
    """Stochastic ``n_nodes``-node finite-state controllers, in the planner vocabulary.

    The search is :func:`optimize_controllers`'s: it maximises the controllers'
    *infinite-horizon* discounted value (whatever ``horizon`` is), from ``restarts``
    random starts; ``horizon`` only chooses what :attr:`PlanResult.value` reports. The
    vocabulary's arguments are the harness's (:func:`~decpomdp.planning.harness.planner`):
    ``model`` a two-agent DecPOMDP (or TIDecPOMDP); ``horizon`` ``H >= 1`` (``value`` is
    the controllers' exact ``H``-step discounted score ``sum_{t<H} gamma^t E[r_t]``) or
    ``None`` (their infinite-horizon value); ``discount`` in ``[0, 1)`` (default: the
    model's); ``seed`` seeds the restarts; work is counted in evaluations
    (:data:`WORK_UNIT`), and without a work limit the search is still finite and
    deterministic (``restarts`` and ``iterations`` bound it); ``progress`` as for
    :func:`optimize_controllers`.

    Parameters
    ----------
    n_nodes, restarts, iterations, learning_rate, local_search : as for
        :func:`optimize_controllers`.

    Returns
    -------
    PlanResult
        ``policy``: a :class:`~decpomdp.planning.policies.acting.ControllerPolicy`; ``upper``:
        nan (no bound); ``optimal``: False; ``settings``: ``n_nodes``, ``restarts`` (run),
        ``seed``, ``infinite_horizon_value`` and ``score50`` (the exact 50-step score);
        ``stats``: the restarts' values and the options as run; ``extra``: the
        optimiser's :class:`ControllerResult` (arrays, infinite-horizon value,
        :meth:`ControllerResult.score`).

    Raises
    ------
    ConfigError
        Not two agents, a discount outside ``[0, 1)``, a bad horizon or setting.
    """
    settings = _settings(run.model, n_nodes, restarts, iterations, learning_rate, local_search)
    found = _search(run.model, run.discount, settings, run.rng, run.budget, run.progress)
    H = run.horizon
    score50 = found.score(50)
    value = found.value if H is None else score50 if H == 50 else found.score(H)
    stats = {
        "budget": found.budget,
        "restarts": found.restarts,
        "restarts_requested": settings.restarts,
        "restart_values": list(found.restart_values),
        "iterations": settings.iterations,
        "learning_rate": float(settings.learning_rate),
        "local_search": settings.local_search,
        "work_limit": run.budget.work_limit,
    }
    return Outcome(
        ControllerPolicy.from_result(found),
        float(value),
        budget=found.budget,
        stats=stats,
        settings={"n_nodes": found.n_nodes, "restarts": found.restarts, "seed": run.seed,
                  "infinite_horizon_value": float(found.value), "score50": float(score50)},
        extra=found,
    )
