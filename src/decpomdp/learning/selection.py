"""Selection among candidate learners, every step counted (beyond the paper).

Both learners have the options ``candidates = K``, ``selection_runs = M`` and
``selection_steps = H_s`` (:func:`~decpomdp.learning.config.selection_field`). With
``K > 1`` a trial with a budget of ``N`` environment steps runs ``K`` independent learners of

    n_c = floor((N - K M H_s) / K)

steps each (:func:`candidate_steps`), scores each candidate's frozen policy by ``M`` test
runs of ``H_s`` steps (SPEC 6's test run: beliefs restarted at ``b0``, sampled actions, the
learner's discount), and keeps the candidate with the highest mean (the first on ties). The
selection runs are experience: ``K n_c + K M H_s <= N``, and the result's ``steps`` is
``N``, so a selected learner is compared with a plain one at equal experience.

Randomness: candidate ``c`` of trial ``i`` is trial ``K i + c`` of the *selection seed*
:func:`selection_seed` ``(seed)``: its learning stream (child 0) learns, its testing stream
(child 1) gives the selection runs. The trial's own testing stream (child 1 of trial ``i``
of ``seed``) is never touched, so the test run that the protocol reports
(:func:`decpomdp.evaluation.evaluate` of the result) is held out from the selection.
Trial ``i`` gives the same result alone, in a batch or on any number of workers, because
every candidate does.

:func:`select_candidates` is the one procedure; each learner
(:func:`decpomdp.learning.learn`, :func:`decpomdp.learning.factored.learn_factored`) hands
it how to learn a pool of trials and how to score them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from decpomdp.errors import ConfigError

__all__ = ["Selection", "select_candidates", "candidate_steps", "selection_seed"]

#: Mixed into the seed to give the candidates' streams of a selection ("sel").
_SELECTION_SALT = 0x73656C


def selection_seed(seed: int) -> int:
    """The seed whose trials ``K i .. K i + K - 1`` are trial ``i``'s candidates."""
    return int(np.random.SeedSequence([int(seed), _SELECTION_SALT]).generate_state(
        1, dtype=np.uint32)[0])


def candidate_steps(config: Any, steps: int) -> int:
    """``n_c = floor((N - K M H_s) / K)``: each candidate's learning steps, every selection
    step counted against the trial's ``N = steps`` (``config``: either learner's config).

    Raises :class:`ConfigError` when the selection runs leave no step to learn.
    """
    K, M, H = config.candidates, config.selection_runs, config.selection_steps
    left = steps - K * M * H
    if left < K:
        raise ConfigError(
            f"steps={steps} cannot pay for candidates={K} x selection_runs={M} x "
            f"selection_steps={H} = {K * M * H} selection steps and leave each candidate a "
            f"learning step; raise steps or lower candidates, selection_runs or "
            f"selection_steps"
        )
    return left // K


class Selection(NamedTuple):
    """What :func:`select_candidates` did.

    ``pool``: the candidates' learning, as the learner's ``learn_pool`` returned it;
    ``rows (trials,)``: the chosen candidate's row of the pool for each trial;
    ``record``: the result's ``selection`` dict (``candidates``, ``runs``, ``run_steps``,
    ``candidate_steps``, ``seed`` of the candidates' streams, ``chosen (K,)`` and
    ``scores (K, candidates)``, the selection runs' means); ``seconds``: the selection runs.
    """

    pool: Any
    rows: np.ndarray
    record: dict
    seconds: float


def select_candidates(
    config: Any,
    steps: int,
    trials: int,
    seed: int,
    first_trial: int,
    learn_pool: Callable[[int, int, int, int], Any],
    score_pool: Callable[[Any, int, int, int, int], np.ndarray],
) -> Selection:
    """Learn ``config.candidates`` candidates per trial and choose one (module docstring).

    ``learn_pool(steps, trials, seed, first_trial)`` learns trials ``first_trial ..`` of
    ``seed``; ``score_pool(pool, seed, first_trial, runs, run_steps)`` returns the
    ``(pool trials, runs)`` scores of test runs of ``run_steps`` steps on the pool's testing
    streams (those of ``seed``, from ``first_trial``).
    """
    K, M, H = config.candidates, config.selection_runs, config.selection_steps
    each = candidate_steps(config, int(steps))
    sub = selection_seed(seed)
    pool = learn_pool(each, K * trials, sub, K * first_trial)
    tick = time.perf_counter()
    runs = score_pool(pool, sub, K * first_trial, M, H)
    means = runs.mean(axis=1).reshape(trials, K)
    chosen = means.argmax(axis=1)  # the first candidate on ties
    rows = np.arange(trials) * K + chosen
    record = {"candidates": K, "runs": M, "run_steps": H, "candidate_steps": each,
              "seed": sub, "chosen": chosen.tolist(), "scores": means.tolist()}
    return Selection(pool, rows, record, time.perf_counter() - tick)
