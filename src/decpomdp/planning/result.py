"""The planner vocabulary (SPEC 10): the one result every planner returns, and the checks
every planner shares.

Every planner is ``planner(model, horizon, *, discount=None, seed=0, budget=None,
**its own options)`` (with ``work_limit``, ``time_limit`` and ``memory_limit`` as the
parts of a budget, :func:`decpomdp.budget.resolve_budget`) and returns a
:class:`PlanResult`; :mod:`decpomdp.planning.harness` gives every planner that signature.
:func:`check_problem` validates the shared arguments and :func:`resolve_seed` the seed
(recorded by the one rule of :func:`seed_record`) the same way in every planner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from decpomdp._rng import resolve_rng
from decpomdp.budget import is_complete
from decpomdp.errors import ConfigError
from decpomdp.policy import Policy

__all__ = ["PlanResult", "check_problem", "resolve_seed", "seed_record"]


@dataclass(frozen=True)
class PlanResult:
    """A policy found by a planner, with its exact value and what is known about optimality.

    Attributes
    ----------
    policy : Policy
        The best policy found, a :class:`decpomdp.policy.Policy` that
        :func:`decpomdp.evaluation.evaluate` scores: a
        :class:`~decpomdp.planning.policies.trees.JointPolicy` (action tables) or
        :class:`~decpomdp.planning.policies.trees.PolicyGraph` (shared subtrees), an MBDP
        policy, finite-state controllers; for the relaxations (``mmdp``, ``bound``) a
        *centralized* policy, which no team of agents that see only their own
        observations can run.
    value : float
        The exact value of ``policy`` from ``b0``, ``sum_{t<H} gamma^t E[r_t]``.
    upper : float
        An upper bound on the optimal value: equal to ``value`` when ``optimal``; the
        best remaining heuristic bound when a budget stopped an exact search; ``nan``
        where the method has none (JESP, MBDP, controllers).
    horizon : int or None
        ``H`` (``None``: the infinite-horizon discounted criterion of controllers).
    discount : float
    method : str
        The registry's name of the method (:data:`decpomdp.planning.PLANNERS`).
    optimal : bool
        True when ``value`` is proven optimal (for a relaxation: optimal for it).
    seconds : float
        Wall-clock time of the search (reported, never part of a result's identity).
    stats : dict
        Method-specific counters (nodes expanded, restarts, ...); ``stats["budget"]``
        repeats ``budget``.
    budget : str or None
        ``"work"``, ``"time"`` or ``"memory"`` when that budget ended the run (then
        ``optimal`` is False and ``policy`` is the best found so far), ``None`` when
        none ran out. A result that ``"time"`` or ``"memory"`` ended depends on the
        machine (:attr:`complete` is False) and is never cached as complete.
    work : int
        Units of work spent (``work_unit``: expansions, evaluations, backups, ...).
    work_unit : str
    settings : dict
        The method's own options as run (trees, restarts, ...) and ``seed``
        (:func:`seed_record`): keys of its JSON.
    extra : object or None
        The family's typed extra, for callers that need more than the policy: the
        centralized bound's :class:`~decpomdp.planning.relaxations.pomdp.CentralizedBound`
        (its point sets and counters), the controllers'
        :class:`~decpomdp.planning.controllers.planner.ControllerResult` (their arrays);
        ``None`` for the other methods. An extra with a ``plan_record(result, keys)``
        method writes the result's JSON record from the plan keys (:meth:`to_dict`).
    """

    policy: Policy
    value: float
    upper: float
    horizon: int | None
    discount: float
    method: str
    optimal: bool
    seconds: float
    stats: dict[str, Any] = field(default_factory=dict)
    budget: str | None = None
    work: int = 0
    work_unit: str = ""
    settings: dict[str, Any] = field(default_factory=dict)
    extra: Any = field(default=None, repr=False, compare=False)

    @property
    def gap(self) -> float:
        """``(upper - value) / |upper|`` (``upper - value`` when ``upper`` is 0; ``nan``
        without an upper bound)."""
        return (self.upper - self.value) / abs(self.upper) if self.upper != 0.0 else (
            self.upper - self.value)

    @property
    def complete(self) -> bool:
        """Whether the result is a function of the model, the settings and the seed only
        (no time or memory stop ended it)."""
        return is_complete(self.budget)

    def to_dict(self) -> dict[str, Any]:
        """The plan keys of ``decpomdp plan --json`` (the policy itself excluded), as the
        :attr:`extra` writes them where it has a ``plan_record`` (the bound's record)."""
        keys = {
            "method": self.method,
            "horizon": self.horizon,
            "discount": self.discount,
            "value": self.value,
            "optimal": self.optimal,
            "upper_bound": self.upper,
            "upper": self.upper,
            "seconds": self.seconds,
            "budget": self.budget,
            "complete": self.complete,
            "work": self.work,
            "work_unit": self.work_unit,
            **self.settings,
        }
        record = getattr(self.extra, "plan_record", None)
        return keys if record is None else record(self, keys)


def check_problem(
    model: Any,
    horizon: Any,
    discount: float | None,
    *,
    max_discount: float = 1.0,
    allow_infinite: bool = False,
) -> tuple[Any, int | None, float]:
    """The flat model, ``H`` and ``gamma`` of a planner call, or a :class:`ConfigError`.

    ``horizon`` must be an integer >= 1 (``None`` too when ``allow_infinite``);
    ``discount`` (default: the model's) must lie in ``[0, max_discount]`` (``max_discount``
    below 1 means the half-open ``[0, 1)`` of infinite-horizon criteria).
    """
    if not hasattr(model, "flatten"):
        raise ConfigError(f"model must be a DecPOMDP or TIDecPOMDP, got {type(model).__name__}")
    if horizon is None and allow_infinite:
        H = None
    elif (
        isinstance(horizon, bool)
        or not isinstance(horizon, int | np.integer)
        or int(horizon) < 1
    ):
        raise ConfigError(f"horizon must be an integer >= 1, got {horizon!r}")
    else:
        H = int(horizon)
    gamma = float(model.discount if discount is None else discount)
    high_ok = gamma <= max_discount if max_discount >= 1.0 else gamma < 1.0
    if not (math.isfinite(gamma) and gamma >= 0.0 and high_ok):
        interval = "[0, 1]" if max_discount >= 1.0 else "[0, 1)"
        raise ConfigError(f"discount must lie in {interval}, got {gamma}")
    return model.flatten(), H, gamma


def seed_record(seed: Any) -> Any:
    """``seed`` as a planner's ``settings["seed"]`` records it (the one rule): the int, a
    SeedSequence's entropy (with its spawn key, if any, after it), ``None`` for a Generator
    (whose state a record cannot name; the caller holds it)."""
    if isinstance(seed, int | np.integer):
        return int(seed)
    if isinstance(seed, np.random.SeedSequence):
        return [seed.entropy, *seed.spawn_key] if seed.spawn_key else seed.entropy
    return None


def resolve_seed(seed: Any) -> tuple[np.random.Generator, Any]:
    """The Generator of a planner's ``seed`` and the value its ``settings`` record.

    Returns
    -------
    (Generator, record)
        A Generator comes back as it is (nothing is drawn); the record is
        :func:`seed_record`'s.

    Raises
    ------
    ConfigError
        ``seed`` is not an int >= 0, a SeedSequence or a Generator (``None`` and ``bool``
        included: a planner's result must be repeatable from its seed).
    """
    if isinstance(seed, bool) or seed is None:
        raise ConfigError(f"seed must be an int >= 0, a SeedSequence or a Generator, got {seed!r}")
    is_int = isinstance(seed, int | np.integer)
    try:
        gen = resolve_rng(int(seed) if is_int else seed)
    except (TypeError, ValueError) as error:
        raise ConfigError(
            f"seed must be an int >= 0, a SeedSequence or a Generator ({error})"
        ) from None
    return gen, seed_record(seed)

