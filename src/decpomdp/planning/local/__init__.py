"""Local search over joint policy trees: JESP (:mod:`~decpomdp.planning.local.jesp`),
alternating exact best responses from random restarts."""

from decpomdp.planning.local.jesp import jesp, random_policy

__all__ = ["jesp", "random_policy"]
