"""Evaluation of learned policies (SPEC 6); Table 1's records and their writing in ``report``."""

from decpomdp.evaluation.policies import evaluate, evaluate_learned
from decpomdp.simulate import run_episodes

__all__ = ["evaluate", "evaluate_learned", "run_episodes"]
