"""Policies and their exact evaluation, shared by every planner family.

- :mod:`~decpomdp.planning.policies.trees`: policy trees (:class:`JointPolicy`) and policy
  graphs (:class:`PolicyGraph`) indexed by observation histories;
- :mod:`~decpomdp.planning.policies.evaluate`: the exact value of a tree policy;
- :mod:`~decpomdp.planning.policies.best_response`: an agent's exact best response to the
  others' fixed trees (JESP's step, brute force's shortcut);
- :mod:`~decpomdp.planning.policies.acting`: the acting policies (controllers, the counting
  baseline) and policy files; each family registers the kinds of file it writes.
"""

from decpomdp.planning.policies.acting import (
    ControllerPolicy,
    CountingPolicy,
    load_policy_file,
    save_policy_file,
)
from decpomdp.planning.policies.best_response import best_response
from decpomdp.planning.policies.evaluate import evaluate_policy
from decpomdp.planning.policies.trees import JointPolicy, PolicyGraph, load_policy, save_policy

__all__ = [
    "JointPolicy",
    "PolicyGraph",
    "ControllerPolicy",
    "CountingPolicy",
    "evaluate_policy",
    "best_response",
    "save_policy",
    "load_policy",
    "save_policy_file",
    "load_policy_file",
]
