"""One run of the centralized POMDP bound (private to :mod:`~decpomdp.planning.relaxations.pomdp`).

The steps of :func:`~decpomdp.planning.relaxations.pomdp.pomdp_bound` between its arguments
and its result: the options checked (:func:`_options`), the flat model built once the
memory it and the bound need is reserved (:func:`_flatten`), the first bracket (the blind
plans, the MMDP and the fast informed bound: :func:`_initial_bounds`), and the batches of
trajectories and backups until the gap, a cap, a stall or a budget ends the run
(:func:`_iterate`). :class:`_Run` holds what the run reached, so that a budget stop still
gives a result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from decpomdp.budget import Budget
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.planning.relaxations._pomdp_points import LowerSets, UpperSets
from decpomdp.planning.relaxations._pomdp_solver import _Solver, bound_nbytes
from decpomdp.planning.relaxations.mmdp import solve_mmdp_finite
from decpomdp.planning.result import check_problem

#: HSVI explores toward this fraction of the target width (below 1: past the target, so that
#: the last stretch to the target is not explored by ever narrower trajectories).
_EXPLORE = 0.25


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


def _relative(lower: float, upper: float) -> float:
    """``(upper - lower) / |upper|``, or ``upper - lower`` when ``upper`` is 0."""
    return (upper - lower) / abs(upper) if upper != 0.0 else upper - lower


def _done(lower: float, upper: float, gap: float) -> bool:
    """``upper - lower <= gap |upper|``, with a rounding allowance of ``1e-9 (1 + |upper|)``."""
    return upper - lower <= gap * abs(upper) + 1e-9 * (1.0 + abs(upper))
