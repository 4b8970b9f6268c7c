"""Planners: the MMDP bound, exact finite-horizon planners, JESP, controllers."""

from decpomdp.planning.mmdp import MMDPSolution, solve_mmdp

__all__ = ["MMDPSolution", "solve_mmdp"]
