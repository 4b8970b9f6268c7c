"""Evaluation of learned policies (SPEC 6); Table 1's records and their writing in ``report``."""

from decpomdp.evaluation.policies import (
    LearnedPolicy,
    evaluate,
    evaluate_learned,
    evaluate_reference,
)
from decpomdp.simulate import run_episodes

__all__ = ["evaluate", "evaluate_learned", "evaluate_reference", "run_episodes", "LearnedPolicy"]
