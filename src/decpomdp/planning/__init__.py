"""Planners (SPEC 10): one vocabulary, ``planner(model, horizon, *, discount=None, seed=0,
budget=None, **options) -> PlanResult``, and a registry that runs any of them by name.

- exact: :func:`gmaa_ice` (GMAA*-ICE), :func:`fbhsvi` (heuristic search over occupancy
  states), :func:`brute_force`;
- approximate: :func:`jesp`, :func:`mbdp` (and IMBDP), finite-state controllers
  (:func:`decpomdp.planning.controllers.planner.controllers`, method ``"controllers"``);
- relaxations (upper bounds on decentralized play): :func:`pomdp_bound` (the
  centralized POMDP), :func:`finite_horizon_mmdp` (the fully observable MMDP);
- :func:`plan` runs any of them by its method name (:data:`PLANNERS`).

Every result's ``.policy`` is a :class:`decpomdp.policy.Policy`, which
:func:`decpomdp.evaluation.evaluate` scores.
"""

from decpomdp.planning.policies.acting import (
    ControllerPolicy,
    CountingPolicy,
    TreePolicy,
    load_policy_file,
    save_policy_file,
)
from decpomdp.planning.policies.best_response import best_response
from decpomdp.planning.exact.bruteforce import brute_force
from decpomdp.planning.controllers.planner import (
    ControllerResult,
    monte_carlo_controllers,
    optimize_controllers,
)
from decpomdp.planning.policies.evaluate import MonteCarloResult, evaluate_policy, monte_carlo_policy
from decpomdp.planning.exact.gmaa import gmaa_ice
from decpomdp.planning.local.jesp import jesp
from decpomdp.planning.mbdp.planner import MBDPPolicy, MBDPResult, evaluate_mbdp, mbdp, monte_carlo_mbdp
from decpomdp.planning.relaxations.mmdp import (
    FiniteHorizonMMDP,
    MMDPPolicy,
    MMDPSolution,
    finite_horizon_mmdp,
    solve_mmdp,
    solve_mmdp_finite,
)
from decpomdp.planning.occupancy.search import fbhsvi
from decpomdp.planning.policies.trees import JointPolicy, PolicyGraph, load_policy, save_policy
from decpomdp.planning.relaxations.pomdp import CentralizedPolicy, PomdpBound, pomdp_bound
from decpomdp.planning.registry import PLANNERS, Planner, get_planner, plan
from decpomdp.planning.result import PlanResult

__all__ = [
    "plan",
    "PLANNERS",
    "Planner",
    "get_planner",
    "PlanResult",
    "gmaa_ice",
    "fbhsvi",
    "brute_force",
    "jesp",
    "mbdp",
    "pomdp_bound",
    "finite_horizon_mmdp",
    "best_response",
    "MMDPSolution",
    "solve_mmdp",
    "FiniteHorizonMMDP",
    "solve_mmdp_finite",
    "MMDPPolicy",
    "JointPolicy",
    "PolicyGraph",
    "TreePolicy",
    "ControllerPolicy",
    "CountingPolicy",
    "MBDPPolicy",
    "MBDPResult",
    "PomdpBound",
    "CentralizedPolicy",
    "ControllerResult",
    "optimize_controllers",
    "evaluate_policy",
    "evaluate_mbdp",
    "save_policy_file",
    "load_policy_file",
    "save_policy",
    "load_policy",
    # deprecated (one release): decpomdp.evaluation.evaluate is the one Monte Carlo path
    "monte_carlo_policy",
    "MonteCarloResult",
    "monte_carlo_controllers",
    "monte_carlo_mbdp",
]
