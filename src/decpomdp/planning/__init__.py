"""Planners: the MMDP bound, exact finite-horizon planners, JESP, controllers."""

from decpomdp.planning.mmdp import FiniteHorizonMMDP, MMDPSolution, solve_mmdp, solve_mmdp_finite

__all__ = ["MMDPSolution", "solve_mmdp", "FiniteHorizonMMDP", "solve_mmdp_finite"]
