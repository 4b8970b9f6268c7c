"""Relaxations: centralized problems whose optimal values bound decentralized play from
above, and which the decentralized planners use as heuristics.

- :mod:`~decpomdp.planning.relaxations.mmdp`: the fully observable MMDP (``Q_MDP``);
- :mod:`~decpomdp.planning.relaxations.pomdp`: the centralized POMDP's upper and lower
  bounds (point-based, HSVI-style), and its centralized policy.
"""

from decpomdp.planning.relaxations.mmdp import (
    FiniteHorizonMMDP,
    MMDPPolicy,
    MMDPSolution,
    finite_horizon_mmdp,
    solve_mmdp,
    solve_mmdp_finite,
)
from decpomdp.planning.relaxations.pomdp import CentralizedBound, CentralizedPolicy, pomdp_bound

__all__ = [
    "finite_horizon_mmdp",
    "solve_mmdp",
    "solve_mmdp_finite",
    "FiniteHorizonMMDP",
    "MMDPPolicy",
    "MMDPSolution",
    "pomdp_bound",
    "CentralizedBound",
    "CentralizedPolicy",
]
