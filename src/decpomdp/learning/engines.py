"""What both engines of both learners share: streams, blocks of uniforms, the reference loop.

Randomness (docs/learner.md): trial ``i`` of ``seed`` has ``SeedSequence(seed,
spawn_key=(i,))`` (:func:`~decpomdp._rng.spawn_seeds`); its child 0 is the learning stream
and child 1 the testing stream (:func:`trial_streams`). Uniforms are drawn in blocks of
steps so that memory stays small (:func:`block_steps`); block boundaries do not change a
stream.
"""

from __future__ import annotations

import numpy as np

from decpomdp._rng import resolve_rng, spawn_seeds
from decpomdp.errors import ConfigError
from decpomdp.learning.result import NonFiniteError

__all__ = [
    "ENGINES",
    "trial_streams",
    "block_steps",
    "check_arguments",
    "uniform_blocks",
    "run_reference",
    "raise_first_failure",
]

ENGINES = ("compiled", "reference")
#: Uniforms drawn per block (all trials together), about 16 MB.
_BLOCK_DRAWS = 2**21


def trial_streams(
    seed: int, trials: int, first_trial: int = 0, child: int = 0
) -> list[np.random.Generator]:
    """Generators of trials ``first_trial ..``: ``child`` 0 learns, ``child`` 1 tests."""
    out = []
    for ss in spawn_seeds(seed, trials, start=first_trial):
        sub = np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, child))
        out.append(resolve_rng(sub))
    return out


def raise_first_failure(status: np.ndarray, codes: dict[int, str], first_trial: int) -> None:
    """Raise :class:`NonFiniteError` for the first trial a kernel flagged, if any.

    ``status`` : (trials, 3) int64, ``(step, agent, code)`` of a trial's first non-finite
    value, ``-1`` rows for trials that stayed finite; ``codes`` maps a code to the quantity.
    """
    failed = np.flatnonzero(status[:, 0] >= 0)
    if len(failed):
        i = int(failed[0])
        step, agent, code = (int(x) for x in status[i])
        raise NonFiniteError(codes[code], step, agent, first_trial + i)


def block_steps(trials: int, draws_per_step: int, cap: int = 1000) -> int:
    """Steps per block so that one block of uniforms for all trials stays near 16 MB."""
    return int(max(1, min(cap, _BLOCK_DRAWS // max(1, trials * draws_per_step))))


#: The least value of each integer argument the learners and their test runs check.
_LEAST = {"steps": 0, "trials": 1, "seed": 0, "first_trial": 0, "test_steps": 0, "episodes": 1}


def check_arguments(engine: str | None = None, **values: int) -> None:
    """Raise :class:`ConfigError` naming the first of ``values`` (``steps``, ``trials``,
    ``seed``, ``first_trial``, ``test_steps``, ``episodes``) that is not an integer of at
    least its :data:`_LEAST`, or ``engine`` if it is none of :data:`ENGINES`."""
    for name, value in values.items():
        low = _LEAST[name]
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    if engine is not None and engine not in ENGINES:
        raise ConfigError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")


def uniform_blocks(gens: list[np.random.Generator], steps: int, draws_per_step: int):
    """The compiled engines' uniforms: ``(t0, U, buf)`` per block of steps, ``U (K, B, m)``
    row ``i`` from ``gens[i]`` (block boundaries do not change a stream), ``buf (K, B)`` for
    the kernel's rewards; ``U`` and ``buf`` are reused from block to block."""
    K = len(gens)
    B = block_steps(K, draws_per_step)
    U = np.empty((K, B, draws_per_step))
    buf = np.empty((K, B))
    for t0 in range(0, steps, B):
        Bc = min(B, steps - t0)
        if Bc != U.shape[1]:
            U = np.empty((K, Bc, draws_per_step))
        for i, g in enumerate(gens):
            g.random(out=U[i])
        yield t0, U, buf


def run_reference(gens: list[np.random.Generator], u_start: np.ndarray, steps: int,
                  draws_per_step: int, first_trial: int, rewards: np.ndarray | None,
                  new_trial, learning_step, bar=None) -> list:
    """The reference engines' loop: trial after trial, ``steps`` rows of uniforms each.

    ``new_trial(u_start[i])`` starts trial ``i``, ``learning_step(trial, row)`` runs one step;
    a :class:`NonFiniteError` is raised again with the trial's index. Fills ``rewards (K,
    steps)`` if given (from each trial's ``rewards``), advances ``bar`` (a tqdm bar) if
    given; returns the trials.
    """
    B = block_steps(1, draws_per_step)
    done = []
    for i, g in enumerate(gens):
        trial = new_trial(u_start[i])
        for t0 in range(0, steps, B):
            U = g.random((min(B, steps - t0), draws_per_step))
            for row in U:
                try:
                    learning_step(trial, row)
                except NonFiniteError as error:
                    raise NonFiniteError(error.quantity, error.step, error.agent,
                                         first_trial + i) from None
            if bar is not None:
                bar.update(len(U))
        done.append(trial)
        if rewards is not None:
            rewards[i] = trial.rewards
    return done
