"""Evaluation of learned and planned policies (SPEC 6): :func:`evaluate`.

Learned policies are scored by test runs from ``b0`` with frozen parameters, on the
learners' own test runs (:mod:`decpomdp.learning.scoring` for the joint learner,
:mod:`decpomdp.learning.factored.scoring` for the factored one, whose module docstrings
give the randomness); any other :class:`decpomdp.policy.Policy` by
:func:`decpomdp.simulate.run_episodes`.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from decpomdp import simulate
from decpomdp._rng import RngLike, resolve_rng
from decpomdp.errors import ConfigError
from decpomdp.learning.arrays import prepare
from decpomdp.learning.engines import check_arguments
from decpomdp.learning.factored import FactoredResult, prepare_factored
from decpomdp.learning.factored import run_scores as factored_run_scores
from decpomdp.learning.result import LearnResult
from decpomdp.learning.scoring import run_scores
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.policy import Policy

__all__ = ["evaluate", "evaluate_learned"]


def evaluate(
    model: DecPOMDP | TIDecPOMDP,
    policy: LearnResult | FactoredResult | Policy,
    *,
    test_steps: int = 50,
    episodes: int = 1,
    greedy: bool = False,
    seed: RngLike = None,
    engine: Literal["compiled", "reference"] = "compiled",
    discount: float | None = None,
) -> np.ndarray:
    """Discounted scores of test runs of ``policy`` on ``model`` (SPEC 6).

    ``policy`` is a :class:`~decpomdp.learning.LearnResult` or a
    :class:`~decpomdp.learning.FactoredResult` (every trial's learned policies; see
    :func:`evaluate_learned`) or any :class:`decpomdp.policy.Policy`
    (policy trees, controllers, MBDP policies, hand-written ones; see
    :func:`decpomdp.simulate.run_episodes`).

    Returns
    -------
    scores : (trials, episodes) for a learner's result, (1, episodes) for any other policy:
        ``Σ_{t < test_steps} gamma^t r_t`` with ``gamma`` = ``discount``, else the learner's
        discount (learned policies) or the model's.
    """
    if isinstance(policy, (LearnResult, FactoredResult)):
        return evaluate_learned(model, policy, test_steps=test_steps, episodes=episodes,
                                greedy=greedy, seed=seed, engine=engine, discount=discount)
    if not isinstance(policy, Policy):
        raise ConfigError(
            f"policy must be a LearnResult, a FactoredResult or implement "
            f"decpomdp.policy.Policy (n_agents, reset, act, observe); "
            f"got {type(policy).__name__}"
        )
    gamma = model.discount if discount is None else float(discount)
    rng = resolve_rng(0 if seed is None else seed)
    return simulate.run_episodes(model, policy, test_steps=test_steps, episodes=episodes,
                                 discount=gamma, rng=rng)[None, :]


def evaluate_learned(
    model: DecPOMDP | TIDecPOMDP,
    result: LearnResult | FactoredResult,
    *,
    test_steps: int = 50,
    episodes: int = 1,
    greedy: bool = False,
    seed: int | None = None,
    engine: Literal["compiled", "reference"] = "compiled",
    discount: float | None = None,
) -> np.ndarray:
    """Discounted score of test runs of every trial's learned policies (SPEC 6).

    Parameters
    ----------
    model : the model the policies were learned on (checked by content hash).
    result : from :func:`~decpomdp.learning.learn` or :meth:`LearnResult.load`, or from
        :func:`~decpomdp.learning.factored.learn_factored` (whose test runs sample: no
        ``greedy``; episode 0 with ``seed=None`` is the result's own ``scores``).
    test_steps : steps per test run.
    episodes : test runs per trial.
    greedy : act by ``argmax_c pi_k(b, c)`` instead of sampling.
    seed : ``None`` uses each trial's own testing stream; an integer ``s`` uses the
        testing streams that ``learn(..., seed=s)`` (or ``learn_factored``) would give the
        same trials.
    engine : ``"compiled"`` or ``"reference"`` (equal to 1e-9).
    discount : the score's ``gamma`` (default: the learner's discount).

    Returns
    -------
    scores : (trials, episodes) float64, ``Σ_{t < test_steps} gamma^t r_t``.
    """
    result.check_model(model)
    check_arguments(engine, test_steps=test_steps, episodes=episodes)
    seed = result.seed if seed is None else int(seed)
    if isinstance(result, FactoredResult):
        if greedy:
            raise ConfigError("greedy: the factored learner's test runs sample their actions "
                              "(SPEC 6); evaluate it without greedy")
        fa = prepare_factored(model, result.config)
        if discount is not None:
            fa = dataclasses.replace(fa, gamma=float(discount))
        return factored_run_scores(fa, result.theta_loc, result.theta_pair, seed,
                                   result.first_trial, episodes, test_steps, engine)
    arr = prepare(model, result.config)
    if discount is not None:
        arr = dataclasses.replace(arr, gamma=float(discount))
    return run_scores(arr, result.theta, seed, result.first_trial, episodes, test_steps, engine,
                      greedy)
