"""Planners: the MMDP bound, exact finite-horizon planners, JESP, controllers."""

from decpomdp.planning.best_response import best_response
from decpomdp.planning.bruteforce import brute_force
from decpomdp.planning.controllers import (
    ControllerResult,
    monte_carlo_controllers,
    optimize_controllers,
)
from decpomdp.planning.evaluate import MonteCarloResult, evaluate_policy, monte_carlo_policy
from decpomdp.planning.gmaa import gmaa_ice
from decpomdp.planning.jesp import jesp
from decpomdp.planning.mbdp import MBDPPolicy, MBDPResult, evaluate_mbdp, mbdp, monte_carlo_mbdp
from decpomdp.planning.mmdp import FiniteHorizonMMDP, MMDPSolution, solve_mmdp, solve_mmdp_finite
from decpomdp.planning.policy_tree import JointPolicy, PolicyGraph, load_policy, save_policy
from decpomdp.planning.pomdp import CentralizedPolicy, PomdpBound, pomdp_bound
from decpomdp.planning.result import PlanResult

__all__ = [
    "MMDPSolution",
    "solve_mmdp",
    "FiniteHorizonMMDP",
    "solve_mmdp_finite",
    "JointPolicy",
    "PolicyGraph",
    "PlanResult",
    "evaluate_policy",
    "monte_carlo_policy",
    "MonteCarloResult",
    "brute_force",
    "best_response",
    "gmaa_ice",
    "jesp",
    "optimize_controllers",
    "ControllerResult",
    "monte_carlo_controllers",
    "save_policy",
    "load_policy",
    "mbdp",
    "MBDPPolicy",
    "MBDPResult",
    "evaluate_mbdp",
    "monte_carlo_mbdp",
    "pomdp_bound", "PomdpBound", "CentralizedPolicy",
]
