"""Local search over joint policy trees: JESP (:mod:`~decpomdp.planning.local.jesp`),
alternating exact best responses from random restarts, and periodic JESP
(:mod:`~decpomdp.planning.local.periodic`), JESP policies of a few steps run one after
another on the shared clock."""

from decpomdp.planning.local.jesp import jesp, random_policy
from decpomdp.planning.local.periodic import periodic

__all__ = ["jesp", "random_policy", "periodic"]
