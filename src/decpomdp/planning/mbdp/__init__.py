"""Memory-bounded dynamic programming (MBDP and IMBDP).

- :mod:`~decpomdp.planning.mbdp.planner`: the planner, a bottom-up pass that keeps
  ``max_trees`` trees per agent and stage;
- :mod:`~decpomdp.planning.mbdp.beliefs`: the heuristic beliefs that pick the kept trees;
- :mod:`~decpomdp.planning.mbdp.backup`: the exhaustive backup of a stage's trees at a belief;
- :mod:`~decpomdp.planning.mbdp.improve`: the best-response sweeps that improve a pass;
- :mod:`~decpomdp.planning.mbdp.policy`: the policy (one tree per agent, chosen among the
  kept ones), its exact value and its file.
"""

from decpomdp.planning.mbdp.planner import mbdp
from decpomdp.planning.mbdp.policy import MBDPPolicy, evaluate_mbdp

__all__ = ["mbdp", "MBDPPolicy", "evaluate_mbdp"]
