"""Planners (SPEC 10): one vocabulary, ``planner(model, horizon, *, discount=None, seed=0,
budget=None, **options) -> PlanResult``, and a registry that runs any of them by name.

- exact: :func:`gmaa_ice` (GMAA*-ICE), :func:`fbhsvi` (heuristic search over occupancy
  states), :func:`brute_force`;
- approximate: :func:`jesp`, :func:`mbdp` (and IMBDP), finite-state controllers
  (:func:`decpomdp.planning.controllers.planner.controllers`, method ``"controllers"``);
- relaxations (upper bounds on decentralized play): :func:`pomdp_bound` (the
  centralized POMDP), :func:`finite_horizon_mmdp` (the fully observable MMDP);
- :func:`plan` runs any of them by its method name (:data:`PLANNERS`), and
  :func:`register_planner` adds one's own (docs/extending.md);
  :mod:`decpomdp.planning.harness` gives each of them the one signature and result;
- :func:`clear_caches` drops what they keep between calls.

Every result's ``.policy`` is a :class:`decpomdp.policy.Policy`, which
:func:`decpomdp.evaluation.evaluate` scores.
"""

from decpomdp.planning.controllers.planner import ControllerResult, optimize_controllers
from decpomdp.planning.exact.bruteforce import brute_force
from decpomdp.planning.exact.gmaa import gmaa_ice
from decpomdp.planning.local.jesp import jesp
from decpomdp.planning.mbdp.planner import MBDPPolicy, evaluate_mbdp, mbdp
from decpomdp.planning.occupancy.search import fbhsvi
from decpomdp.planning.policies.acting import (
    ControllerPolicy,
    CountingPolicy,
    load_policy_file,
    save_policy_file,
)
from decpomdp.planning.policies.best_response import best_response
from decpomdp.planning.policies.evaluate import evaluate_policy
from decpomdp.planning.policies.trees import JointPolicy, PolicyGraph, load_policy, save_policy
from decpomdp.planning.registry import (
    PLANNERS,
    Option,
    Planner,
    get_planner,
    plan,
    register_planner,
    unregister_planner,
)
from decpomdp.planning.relaxations.mmdp import (
    FiniteHorizonMMDP,
    MMDPPolicy,
    MMDPSolution,
    finite_horizon_mmdp,
    solve_mmdp,
    solve_mmdp_finite,
)
from decpomdp.planning.relaxations.pomdp import CentralizedBound, CentralizedPolicy, pomdp_bound
from decpomdp.planning.result import PlanResult


def clear_caches() -> None:
    """Drop what the planners keep between calls (the MMDP's memoised solutions, the
    controllers' ``T O`` products): a process that is done with its models frees them."""
    from decpomdp.planning.controllers._system import _TO_CACHE
    from decpomdp.planning.relaxations.mmdp import _solve_mmdp

    _solve_mmdp.cache_clear()
    _TO_CACHE.clear()


__all__ = [
    "plan",
    "PLANNERS",
    "Planner",
    "get_planner",
    "register_planner",
    "unregister_planner",
    "Option",
    "PlanResult",
    "clear_caches",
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
    "ControllerPolicy",
    "CountingPolicy",
    "MBDPPolicy",
    "CentralizedBound",
    "CentralizedPolicy",
    "ControllerResult",
    "optimize_controllers",
    "evaluate_policy",
    "evaluate_mbdp",
    "save_policy_file",
    "load_policy_file",
    "save_policy",
    "load_policy",
]
