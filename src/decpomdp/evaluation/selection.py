"""Selection among candidate learners, every step counted (beyond the paper; issue 23).

With ``LearnerConfig(candidates=K, selection_runs=M, selection_steps=H_s)`` a trial with a
budget of ``N`` environment steps runs ``K`` independent learners of

    n_c = floor((N - K M H_s) / K)

steps each, scores each candidate's frozen policy by ``M`` test runs of ``H_s`` steps
(SPEC 6's test run: beliefs restarted at ``b0``, sampled actions, the learner's discount),
and keeps the candidate with the highest mean (the first on ties). The selection runs are
experience: ``K n_c + K M H_s <= N``, and the result's ``steps`` is ``N``, so a selected
learner is compared with a plain one at equal experience.

Randomness: candidate ``c`` of trial ``i`` is trial ``K i + c`` of the *selection seed*
:func:`selection_seed` ``(seed)``: its learning stream (child 0) learns, its testing stream
(child 1) gives the selection runs. The trial's own testing stream (child 1 of trial ``i``
of ``seed``) is never touched, so the test run that the protocol reports
(:func:`decpomdp.evaluation.evaluate` of the result) is held out from the selection.
Trial ``i`` gives the same result alone, in a batch or on any number of workers, because
every candidate does (:func:`decpomdp.learning.learn`).

:func:`train` is the one entry point of the protocol, ``decpomdp learn``, the sweeps and
the suite: :func:`~decpomdp.learning.learn` itself when ``candidates = 1`` (bit for bit the
same), :func:`learn_selected` otherwise.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Literal

import numpy as np

from decpomdp.errors import ConfigError
from decpomdp.evaluation.policies import evaluate_learned
from decpomdp.learning import LearnerConfig, learn
from decpomdp.learning.config import selection_budget, selection_seed
from decpomdp.learning.result import LearnResult
from decpomdp.models import DecPOMDP, TIDecPOMDP

__all__ = ["train", "learn_selected", "candidate_steps", "selection_seed"]

def candidate_steps(config: LearnerConfig, steps: int) -> int:
    """``n_c = floor((N - K M H_s) / K)``: the learning steps of each candidate
    (:func:`~decpomdp.learning.config.selection_budget` of the config's fields).

    Raises :class:`ConfigError` when the selection runs leave no step to learn.
    """
    return selection_budget(steps, config.candidates, config.selection_runs,
                            config.selection_steps)


def train(
    model: DecPOMDP | TIDecPOMDP,
    config: LearnerConfig | None = None,
    *,
    steps: int = 10_000,
    trials: int = 1,
    seed: int = 0,
    first_trial: int = 0,
    engine: Literal["compiled", "reference"] = "compiled",
    record_rewards: bool = False,
    progress: bool = False,
) -> LearnResult:
    """:func:`~decpomdp.learning.learn`, or :func:`learn_selected` when ``candidates > 1``.

    ``steps`` is each trial's whole budget of environment steps. With ``steps = 0`` (the
    untrained policy) every candidate is the initialisation, so no selection runs.
    """
    config = LearnerConfig() if config is None else config
    if not isinstance(config, LearnerConfig):
        raise ConfigError(f"config must be a LearnerConfig, got {type(config).__name__}")
    if config.candidates == 1 or steps == 0:
        return learn(model, config, steps=steps, trials=trials, seed=seed,
                     first_trial=first_trial, engine=engine, record_rewards=record_rewards,
                     progress=progress)
    return learn_selected(model, config, steps=steps, trials=trials, seed=seed,
                          first_trial=first_trial, engine=engine,
                          record_rewards=record_rewards, progress=progress)


def learn_selected(
    model: DecPOMDP | TIDecPOMDP,
    config: LearnerConfig,
    *,
    steps: int,
    trials: int = 1,
    seed: int = 0,
    first_trial: int = 0,
    engine: Literal["compiled", "reference"] = "compiled",
    record_rewards: bool = False,
    progress: bool = False,
) -> LearnResult:
    """Trials whose policy is the best of ``config.candidates`` learners (module docstring).

    Returns
    -------
    LearnResult
        Row ``i`` holds the chosen candidate's parameters and counters; ``steps`` the
        trial's budget ``N``; ``selection`` says how it was chosen
        (:class:`~decpomdp.learning.result.LearnResult`); ``rewards`` (with
        ``record_rewards``) the chosen candidate's ``n_c`` learning rewards; ``seconds``
        the learning and the selection runs.
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ConfigError(f"steps must be an integer >= 1, got {steps!r}")
    for name, value, low in (("trials", trials, 1), ("seed", seed, 0),
                             ("first_trial", first_trial, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    K = config.candidates
    each = candidate_steps(config, int(steps))
    sub = selection_seed(seed)
    plain = dataclasses.replace(config, candidates=1)
    pool = learn(model, plain, steps=each, trials=K * trials, seed=sub,
                 first_trial=K * first_trial, engine=engine, record_rewards=record_rewards,
                 progress=progress)
    tick = time.perf_counter()
    runs = evaluate_learned(model, pool, test_steps=config.selection_steps,
                            episodes=config.selection_runs, engine=engine)
    means = runs.mean(axis=1).reshape(trials, K)
    chosen = means.argmax(axis=1)  # the first candidate on ties
    rows = np.arange(trials) * K + chosen
    pick = lambda array: np.ascontiguousarray(array[rows])  # noqa: E731
    return LearnResult(
        config=config,
        steps=int(steps),
        seed=int(seed),
        first_trial=int(first_trial),
        trials=int(trials),
        engine=engine,
        model_name=pool.model_name,
        model_hash=pool.model_hash,
        model_discount=pool.model_discount,
        discount=pool.discount,
        theta=pick(pool.theta),
        theta_bar=pick(pool.theta_bar),
        v=pick(pool.v),
        w=pick(pool.w),
        rewards=None if pool.rewards is None else pick(pool.rewards),
        wins=pick(pool.wins),
        losses=pick(pool.losses),
        impossible=pick(pool.impossible),
        seconds=pool.seconds + (time.perf_counter() - tick),
        version=pool.version,
        selection={
            "candidates": K,
            "runs": config.selection_runs,
            "run_steps": config.selection_steps,
            "candidate_steps": each,
            "seed": sub,
            "chosen": chosen.tolist(),
            "scores": means.tolist(),
        },
    )
