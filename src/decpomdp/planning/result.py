"""The result object every finite-horizon planner returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from decpomdp.planning.policy_tree import JointPolicy, PolicyGraph

__all__ = ["PlanResult"]


@dataclass(frozen=True)
class PlanResult:
    """A joint policy found by a planner, with its exact value and what is known about optimality.

    Attributes
    ----------
    policy : JointPolicy or PolicyGraph
        The best joint policy found (horizon ``H``): action tables, or a policy graph
        where the tables would be too large (exact planner, long horizons).
    value : float
        Its exact value from ``b0``, ``sum_{t<H} gamma^t E[r_t]``.
    upper_bound : float
        An upper bound on the optimal value: equal to ``value`` when ``optimal``;
        the best remaining heuristic bound when a budget stopped an exact
        search; ``nan`` where there is none (JESP, an interrupted brute force).
    horizon : int
    discount : float
    method : str
        ``"exact"``, ``"jesp"`` or ``"bruteforce"``.
    optimal : bool
        True when ``value`` is proven optimal.
    seconds : float
        Wall-clock time of the search.
    stats : dict
        Method-specific counters (nodes expanded, restarts, ...); ``stats["budget"]``
        repeats ``budget``.
    budget : str or None
        ``"time"`` or ``"memory"`` when that budget ended the run (then ``optimal`` is
        False and ``policy`` is the best found so far), ``None`` when none ran out.
    """

    policy: JointPolicy | PolicyGraph
    value: float
    upper_bound: float
    horizon: int
    discount: float
    method: str
    optimal: bool
    seconds: float
    stats: dict[str, Any] = field(default_factory=dict)
    budget: str | None = None
