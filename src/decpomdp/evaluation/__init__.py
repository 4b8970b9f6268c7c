"""Evaluation of learned policies (SPEC 6); the paper's Table 1 protocol lives in ``protocol``."""

from decpomdp.evaluation.policies import evaluate, evaluate_learned
from decpomdp.simulate import run_episodes

__all__ = ["evaluate", "evaluate_learned", "run_episodes"]
