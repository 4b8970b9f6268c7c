"""What :func:`~decpomdp.learning.factored.learn_factored` returns: :class:`FactoredResult`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from decpomdp._version import __version__
from decpomdp.learning.factored.config import FactoredConfig
from decpomdp.learning.result import LearnedOn
from decpomdp.statistics import Summary

__all__ = ["FactoredResult"]


@dataclass(eq=False)
class FactoredResult(LearnedOn):
    """Learned parameters of ``trials`` (``K``) trials of ``n`` agents, and their test scores.

    The run and its model are :class:`~decpomdp.learning.result.LearnedOn`'s fields.

    Attributes
    ----------
    discount : the discount the learner used (``config.discount`` or the model's).
    test_steps : steps of each trial's test run.
    theta_loc, theta_bar_loc, w_loc : (K, n, X, A).
    theta_pair, theta_bar_pair, w_pair : (K, n, M, X, X, A).
    v_loc : (K, n, X).
    v_pair : (K, n, M, X, X).
    scores : (K,) the 50-step (``test_steps``) discounted score of one test run per trial.
    wins, losses, impossible : (K, n) int64.
    rewards : (K, steps) float32 or None (with selection: the chosen candidates' ``n_c``).
    seconds : wall time of learning (and of the selection runs).
    test_seconds : wall time of the test runs.
    selection : with ``candidates > 1``, how each trial's candidate was chosen: ``candidates``,
        ``runs``, ``run_steps``, ``candidate_steps``, ``seed`` of the candidates' streams,
        ``chosen (K,)`` and ``scores (K, candidates)`` (the selection runs' means); else None.
    """

    config: FactoredConfig
    discount: float
    test_steps: int
    theta_loc: np.ndarray
    theta_pair: np.ndarray
    theta_bar_loc: np.ndarray
    theta_bar_pair: np.ndarray
    w_loc: np.ndarray
    w_pair: np.ndarray
    v_loc: np.ndarray
    v_pair: np.ndarray
    scores: np.ndarray
    wins: np.ndarray
    losses: np.ndarray
    impossible: np.ndarray
    rewards: np.ndarray | None
    seconds: float
    test_seconds: float
    version: str = __version__
    selection: dict | None = None

    @property
    def n_agents(self) -> int:
        return int(self.theta_loc.shape[1])

    def summary(self) -> Summary:
        """Mean, standard error and 95% CI of the per-trial scores."""
        return Summary.of(self.scores)
