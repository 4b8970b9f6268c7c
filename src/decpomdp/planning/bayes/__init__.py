"""Bayesian games, their stages and their heuristics, shared by the exact planners.

- :mod:`~decpomdp.planning.bayes.game`: a collaborative Bayesian game's solutions in
  decreasing order of value (:class:`BGEnumerator`);
- :mod:`~decpomdp.planning.bayes.types`: lossless clustering of a stage's types;
- :mod:`~decpomdp.planning.bayes.stages`: a stage's distribution over (types, state), its
  successor under a decision rule, its payoffs and the policy graph over its types;
- :mod:`~decpomdp.planning.bayes.heuristics`: the admissible Q heuristics (Q_MDP, Q_POMDP,
  Q_BG) that give a Bayesian game its payoffs.
"""

from decpomdp.planning.bayes.game import BGEnumerator
from decpomdp.planning.bayes.heuristics import HEURISTICS, Heuristic, choose_heuristic
from decpomdp.planning.bayes.types import cluster_types

__all__ = ["BGEnumerator", "Heuristic", "HEURISTICS", "choose_heuristic", "cluster_types"]
