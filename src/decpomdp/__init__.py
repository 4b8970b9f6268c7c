"""decpomdp: cooperative multi-agent decision making under partial observability.

Load a model, learn with the natural actor-critic of Melo (ECAI 2008), plan,
evaluate and compare. ``decpomdp.load("paper-grid")`` and ``decpomdp.load("dectiger")``
give the paper's two problems; :func:`available` lists the rest.

The verbs, all importable from the package itself:

- models: :func:`load`, :func:`available`, :class:`DecPOMDP`, :class:`TIDecPOMDP`;
- learn: :func:`learn` with a :class:`LearnerConfig` (the joint learner, SPEC 4-5),
  :func:`learn_factored` with a :class:`FactoredConfig` (the factored learner, SPEC 9);
- plan: :func:`plan` runs any planner by its method name (:data:`PLANNERS`); the
  planners themselves are :func:`gmaa_ice`, :func:`brute_force`, :func:`jesp`,
  :func:`mbdp`, :func:`optimize_controllers`, the relaxations :func:`pomdp_bound` and
  :func:`finite_horizon_mmdp`, and :func:`solve_mmdp` (the infinite-horizon MMDP);
  each returns a :class:`PlanResult` under an optional :class:`Budget` (SPEC 10);
- evaluate: :func:`evaluate` scores a learned result or any :class:`Policy`
  (SPEC 6) with the one simulator;
- errors: :class:`DecPOMDPError` and its kinds :class:`ModelError`, :class:`ParseError`,
  :class:`ProblemNotFound`, :class:`ConfigError`.

>>> import decpomdp
>>> model = decpomdp.load("dectiger")
>>> result = decpomdp.plan(model, 2, "exact")  # GMAA*-ICE, two steps
>>> result.value, result.optimal
(-4.0, True)
>>> isinstance(result.policy, decpomdp.Policy)
True

Only the models, the problems and the errors are imported with the package; the
learner, the planners and the evaluation (which bring numba and scipy) are imported
on first use of one of their names (PEP 562), so that ``import decpomdp`` stays fast.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from decpomdp._version import __version__
from decpomdp.errors import ConfigError, DecPOMDPError, ModelError, ParseError, ProblemNotFound
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.problems import available, load

if TYPE_CHECKING:  # what the lazy names are, for type checkers and editors
    from decpomdp.budget import Budget
    from decpomdp.evaluation.policies import evaluate
    from decpomdp.learning.config import LearnerConfig
    from decpomdp.learning.factored import FactoredConfig, learn_factored
    from decpomdp.learning.learner import learn
    from decpomdp.planning.controllers.planner import optimize_controllers
    from decpomdp.planning.exact.bruteforce import brute_force
    from decpomdp.planning.exact.gmaa import gmaa_ice
    from decpomdp.planning.local.jesp import jesp
    from decpomdp.planning.mbdp.planner import mbdp
    from decpomdp.planning.registry import PLANNERS, plan
    from decpomdp.planning.relaxations.mmdp import finite_horizon_mmdp, solve_mmdp
    from decpomdp.planning.relaxations.pomdp import pomdp_bound
    from decpomdp.planning.result import PlanResult
    from decpomdp.policy import Policy

#: name -> the module that defines it, imported on first access (PEP 562). The home
#: modules are named rather than the subpackages so that ``decpomdp.learn`` is the very
#: object ``decpomdp.learning.learner.learn`` (tests/test_public_api.py checks it).
_LAZY = {
    # learn
    "learn": "decpomdp.learning.learner",
    "LearnerConfig": "decpomdp.learning.config",
    "learn_factored": "decpomdp.learning.factored",
    "FactoredConfig": "decpomdp.learning.factored",
    # evaluate
    "evaluate": "decpomdp.evaluation.policies",
    "Policy": "decpomdp.policy",
    # plan
    "plan": "decpomdp.planning.registry",
    "PLANNERS": "decpomdp.planning.registry",
    "PlanResult": "decpomdp.planning.result",
    "Budget": "decpomdp.budget",
    "gmaa_ice": "decpomdp.planning.exact.gmaa",
    "jesp": "decpomdp.planning.local.jesp",
    "brute_force": "decpomdp.planning.exact.bruteforce",
    "mbdp": "decpomdp.planning.mbdp.planner",
    "pomdp_bound": "decpomdp.planning.relaxations.pomdp",
    "finite_horizon_mmdp": "decpomdp.planning.relaxations.mmdp",
    "optimize_controllers": "decpomdp.planning.controllers.planner",
    "solve_mmdp": "decpomdp.planning.relaxations.mmdp",
}

__all__ = [
    "__version__",
    # models
    "DecPOMDP",
    "TIDecPOMDP",
    "load",
    "available",
    # learn
    "learn",
    "LearnerConfig",
    "learn_factored",
    "FactoredConfig",
    # plan
    "plan",
    "PLANNERS",
    "PlanResult",
    "Budget",
    "gmaa_ice",
    "jesp",
    "brute_force",
    "mbdp",
    "optimize_controllers",
    "pomdp_bound",
    "finite_horizon_mmdp",
    "solve_mmdp",
    # evaluate
    "evaluate",
    "Policy",
    # errors
    "DecPOMDPError",
    "ModelError",
    "ParseError",
    "ProblemNotFound",
    "ConfigError",
]


def __getattr__(name: str) -> Any:
    """Import a lazy name's home module on first access and keep the name (PEP 562)."""
    home = _LAZY.get(name)
    if home is None:
        # AttributeError (not another error) keeps ``from decpomdp import simulate``
        # working: the import system then imports the submodule of that name.
        raise AttributeError(f"module 'decpomdp' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value  # later accesses skip this function
    return value


def __dir__() -> list[str]:
    """The module's names and the lazy ones, so that completion in a shell offers them."""
    return sorted(set(globals()) | set(__all__))
