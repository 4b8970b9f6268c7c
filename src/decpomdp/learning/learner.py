"""The natural actor-critic of Melo (ECAI 2008) for Dec-POMDPs: :func:`learn`.

F. S. Melo, "Exploiting locality of interactions using a policy-gradient
approach in multiagent learning", ECAI 2008, section 3; made precise by SPEC
4-5. Each agent ``k`` keeps a belief ``b`` over the joint state, policy
parameters ``theta`` (``|S| x |A|``, joint actions), their average ``theta_bar``
and critic weights ``v``, ``w``. At every step ``t``:

1. ``u = b @ theta``, ``p = softmax(u)``, ``pi_k(b, c) = Σ_{a : a_k = c} p[a]``; sample ``a^k_t``
                                                                              (eq. 6)
2. the environment returns the shared realized reward ``r_t`` and ``z^k_{t+1}``
3. ``b' ∝ O_k[a_hat, y, z^k] Σ_s b[s] T[a_hat, s, y]``                         (3.2, SPEC 5)
4. ``phi = outer(b, q - p)``, ``q`` = softmax of ``u`` over ``{a : a_k = a^k_t}``  (eq. 7)
5. ``delta = r_t + gamma xi(b').v - xi(b).v``; ``v += beta delta xi(b)``;
   ``w += beta (delta - phi.w) phi``                                         (3.4)
6. ``A_hat(b, c) = phi_c . w``; winning iff ``Σ_c pi(b,c) A_hat > Σ_c pi_bar(b,c) A_hat``;
   ``alpha = alpha_win`` if winning else ``alpha_lose``                        (3.3)
7. ``theta += alpha w`` (natural gradient); ``theta_bar += (theta - theta_bar)/(t + 1)``

with ``theta = theta_bar = Q*/tau``, ``v = w = 0``, ``b = b0`` at the start (3.2).

Randomness: trial ``i`` has ``SeedSequence(seed, spawn_key=(i,))``
(:func:`~decpomdp._rng.spawn_seeds`); its child 0 is the learning stream and
child 1 the testing stream (:mod:`decpomdp.evaluation`). The learning stream
gives first one uniform (the start state, drawn from ``b0``), then ``n + 2``
uniforms per step: one per agent (its action, in agent order), one for the
next state and one for the joint observation. Both engines read the same
uniforms, drawn in blocks of steps so memory stays small; block boundaries do
not change the stream.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Literal

import numpy as np

from decpomdp._version import __version__
from decpomdp.errors import ConfigError
from decpomdp.learning import reference
from decpomdp.learning.arrays import LearnerArrays, prepare
from decpomdp.learning.config import LearnerConfig
from decpomdp.learning.engines import (
    check_arguments,
    raise_first_failure,
    run_reference,
    trial_streams,
    uniform_blocks,
)
from decpomdp.learning.result import LearnResult, NonFiniteError
from decpomdp.learning.scoring import run_scores
from decpomdp.learning.selection import select_candidates
from decpomdp.models import DecPOMDP, TIDecPOMDP

__all__ = ["learn"]

def _check_finite(first_trial: int, step: int, **arrays: np.ndarray) -> None:
    """Raise :class:`NonFiniteError` for the first trial with a non-finite entry (end of block)."""
    for name, array in arrays.items():
        bad = ~np.isfinite(array.reshape(array.shape[0], array.shape[1], -1)).all(axis=2)
        if bad.any():
            i, k = np.argwhere(bad)[0]
            raise NonFiniteError(name, step, int(k), first_trial + int(i), end_of_block=True)


def learn(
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
    """Learn ``trials`` independent trials of ``steps`` steps each (SPEC 4-5).

    Parameters
    ----------
    model : a flat or transition-independent Dec-POMDP.
    config : the options (default ``LearnerConfig()``).
    steps : learning steps per trial (0 gives the initial parameters); with
        ``config.candidates > 1`` each trial's whole budget, selection runs included: its
        policy is the best of the candidates (:mod:`decpomdp.learning.selection`).
    trials, seed, first_trial : trials ``first_trial .. first_trial + trials - 1`` of ``seed``;
        trial ``i`` gives the same result alone, in a batch or on any number of threads.
    engine : ``"compiled"`` (Numba, parallel over trials) or ``"reference"`` (NumPy).
    record_rewards : keep the shared reward of every step, ``rewards (trials, steps)`` float32.
    progress : show a progress bar over blocks of steps.

    Returns
    -------
    LearnResult with ``theta (K, n, S, A)`` etc.; see :class:`LearnResult`.

    Raises
    ------
    ConfigError on bad arguments; NonFiniteError if a parameter becomes NaN or infinite.
    """
    config = LearnerConfig() if config is None else config
    if not isinstance(config, LearnerConfig):
        raise ConfigError(f"config must be a LearnerConfig, got {type(config).__name__}")
    check_arguments(engine, steps=steps, trials=trials, seed=seed, first_trial=first_trial)
    arr = prepare(model, config)
    if config.candidates == 1 or steps == 0:
        return _learn_prepared(model, config, arr, steps=steps, trials=trials, seed=seed,
                               first_trial=first_trial, engine=engine,
                               record_rewards=record_rewards, progress=progress)
    plain = dataclasses.replace(config, candidates=1)
    chosen = select_candidates(
        config, steps, trials, seed, first_trial,
        lambda steps, trials, seed, first: _learn_prepared(
            model, plain, arr, steps=steps, trials=trials, seed=seed, first_trial=first,
            engine=engine, record_rewards=record_rewards, progress=progress),
        lambda pool, seed, first, runs, run_steps: run_scores(
            arr, pool.theta, seed, first, runs, run_steps, engine))
    pool = chosen.pool
    pick = lambda array: None if array is None else np.ascontiguousarray(array[chosen.rows])  # noqa: E731
    return dataclasses.replace(
        pool, config=config, steps=int(steps), seed=int(seed), first_trial=int(first_trial),
        trials=int(trials), theta=pick(pool.theta), theta_bar=pick(pool.theta_bar),
        v=pick(pool.v), w=pick(pool.w), rewards=pick(pool.rewards), wins=pick(pool.wins),
        losses=pick(pool.losses), impossible=pick(pool.impossible),
        seconds=pool.seconds + chosen.seconds, selection=chosen.record)


def _learn_prepared(
    model: DecPOMDP | TIDecPOMDP,
    config: LearnerConfig,
    arr: LearnerArrays,
    *,
    steps: int,
    trials: int,
    seed: int,
    first_trial: int,
    engine: str,
    record_rewards: bool,
    progress: bool,
) -> LearnResult:
    """:func:`learn` on arrays already prepared from ``model`` and ``config``.

    The tests hand it modified arrays (a fixed policy: ``alpha_win = alpha_lose = 0`` and a
    chosen ``theta0``, to check the critic alone); :func:`learn` passes ``prepare``'s.
    """
    n, S, A, F = arr.n_agents, arr.n_states, arr.n_joint_actions, arr.n_features
    m = arr.draws_per_step
    gens = trial_streams(seed, trials, first_trial, child=0)
    u_start = np.array([g.random() for g in gens])
    rewards = np.zeros((trials, steps), dtype=np.float32) if record_rewards else None

    from tqdm import tqdm

    bar = tqdm(total=steps * trials, unit="step", unit_scale=True, disable=not progress,
               desc=f"learn {model.name}", leave=False)
    start = time.perf_counter()
    if engine == "reference":
        states = run_reference(gens, u_start, steps, m, first_trial, rewards,
                               lambda u: reference.new_trial(arr, u),
                               lambda trial, row: reference.learning_step(arr, trial, row), bar)
        get = lambda name: np.array([[getattr(ag, name) for ag in st.agents] for st in states])
        theta, theta_bar, v, w = get("theta"), get("theta_bar"), get("v"), get("w")
        wins, losses, impossible = get("wins"), get("losses"), get("impossible")
    else:
        from decpomdp._kernels.inputs import Actor, TrialArrays
        from decpomdp._kernels.learner import CODES, finish_lazy, learn_block

        b_start, marg_start = reference.start_belief(arr)
        if marg_start is None:
            marg_start = np.zeros((n, 1))
        theta = np.broadcast_to(arr.theta0, (trials, n, S, A)).copy()
        trial = TrialArrays(
            state=np.array([reference.sample_index(arr.b0, u) for u in u_start], dtype=np.int64),
            theta=theta,
            tbar=theta.copy(),
            last=np.zeros((trials, n, S), dtype=np.int64),
            cl=np.zeros((trials, n, S)),
            dl=np.zeros((trials, n, S)),
            cacc=np.zeros((trials, n)),
            dacc=np.zeros((trials, n)),
            v=np.zeros((trials, n, F)),
            w=np.zeros((trials, n, S, A)),
            b=np.broadcast_to(b_start, (trials, n, S)).copy(),
            marg=np.broadcast_to(marg_start, (trials, n, *marg_start.shape)).copy(),
            wins=np.zeros((trials, n), dtype=np.int64),
            losses=np.zeros((trials, n), dtype=np.int64),
            impossible=np.zeros((trials, n), dtype=np.int64),
            status=np.full((trials, 3), -1, dtype=np.int64),
            nonfinite=np.zeros(trials, dtype=np.bool_),
        )
        model_arrays, params = arr.model_arrays(), arr.params()
        for t0, U, buf in uniform_blocks(gens, steps, m):
            Bc = U.shape[1]
            learn_block(t0, U, trial, buf, model_arrays, params)
            raise_first_failure(trial.status, CODES, first_trial)
            if trial.nonfinite.any():  # the kernel checked every trial's theta, w, theta_bar
                _check_finite(first_trial, t0 + Bc - 1, theta=trial.theta, w=trial.w,
                              theta_bar=trial.tbar)
            if rewards is not None:
                rewards[:, t0 : t0 + Bc] = buf[:, :Bc]
            bar.update(Bc * trials)
        finish_lazy(steps, trial, arr.actor == Actor.NATURAL)
        theta, theta_bar, v, w = trial.theta, trial.tbar, trial.v, trial.w
        wins, losses, impossible = trial.wins, trial.losses, trial.impossible
    seconds = time.perf_counter() - start
    bar.close()
    _check_finite(first_trial, max(steps - 1, 0), theta=theta, theta_bar=theta_bar, v=v, w=w)
    return LearnResult(
        config=config,
        steps=int(steps),
        seed=int(seed),
        first_trial=int(first_trial),
        trials=int(trials),
        engine=engine,
        model_name=model.name,
        model_hash=model.content_hash(),
        model_discount=float(model.discount),
        discount=arr.gamma,
        theta=theta,
        theta_bar=theta_bar,
        v=v,
        w=w,
        rewards=rewards,
        wins=np.asarray(wins, dtype=np.int64),
        losses=np.asarray(losses, dtype=np.int64),
        impossible=np.asarray(impossible, dtype=np.int64),
        seconds=seconds,
        version=__version__,
    )
