"""The factored learner's driver (SPEC 9): :func:`learn_factored`, on either engine."""

from __future__ import annotations

import time
from typing import Literal

import numpy as np

from decpomdp._kernels.inputs import FactoredTrialArrays
from decpomdp.errors import ConfigError
from decpomdp.learning.engines import (
    check_arguments,
    raise_first_failure,
    run_reference,
    trial_streams,
    uniform_blocks,
)
from decpomdp.learning.factored import reference
from decpomdp.learning.factored.arrays import FactoredArrays, prepare_factored
from decpomdp.learning.factored.config import FactoredConfig
from decpomdp.learning.factored.result import FactoredResult
from decpomdp.learning.factored.scoring import evaluate_factored, run_scores
from decpomdp.learning.selection import select_candidates

__all__ = ["learn_factored"]


def learn_factored(
    model,
    config: FactoredConfig | None = None,
    *,
    steps: int = 10_000,
    trials: int = 1,
    seed: int = 0,
    first_trial: int = 0,
    engine: Literal["compiled", "reference"] = "compiled",
    test_steps: int = 50,
    record_rewards: bool = False,
) -> FactoredResult:
    """Learn ``trials`` trials of ``steps`` steps with the factored learner, then test each once.

    Parameters
    ----------
    model : a :class:`~decpomdp.problems.RobotGrid` (local and pairwise pieces).
    config : the options (default ``FactoredConfig()``).
    steps : each trial's environment steps (0: the initialisation is tested); with
        ``config.candidates > 1`` the whole budget, selection runs included
        (:mod:`decpomdp.learning.selection`).
    trials, seed, first_trial : trials ``first_trial ..`` of ``seed`` (SeedSequence children,
        so a trial gives the same numbers alone or in a batch).
    engine : ``"compiled"`` (Numba, parallel over trials) or ``"reference"`` (NumPy).
    test_steps : steps of the test run (SPEC 6: 50, discounted with the config's gamma).
    record_rewards : keep the shared reward of every learning step.

    Returns
    -------
    FactoredResult with the parameters and ``scores (trials,)``.
    """
    config = FactoredConfig() if config is None else config
    if not isinstance(config, FactoredConfig):
        raise ConfigError(f"config must be a FactoredConfig, got {type(config).__name__}")
    check_arguments(engine, steps=steps, trials=trials, seed=seed, first_trial=first_trial,
                    test_steps=test_steps)
    fa = prepare_factored(model, config)
    selection = None

    def learn_pool(steps: int, trials: int, seed: int, first_trial: int) -> tuple:
        rewards = np.zeros((trials, steps), dtype=np.float32) if record_rewards else None
        return (*_learn_state(fa, steps, trials, seed, first_trial, engine, rewards), rewards)

    if config.candidates > 1 and steps > 0:
        chosen = select_candidates(
            config, steps, trials, seed, first_trial, learn_pool,
            lambda pool, seed, first, runs, run_steps: run_scores(
                fa, pool[0]["theta_loc"], pool[0]["theta_pair"], seed, first, runs, run_steps,
                engine))
        pool_state, pool_seconds, pool_rewards = chosen.pool
        state = {a: np.ascontiguousarray(v[chosen.rows]) for a, v in pool_state.items()}
        rewards = None if pool_rewards is None else np.ascontiguousarray(pool_rewards[chosen.rows])
        seconds, selection = pool_seconds + chosen.seconds, chosen.record
    else:
        state, seconds, rewards = learn_pool(steps, trials, seed, first_trial)
    tick = time.perf_counter()
    test = evaluate_factored(fa, state["theta_loc"], state["theta_pair"], seed, first_trial,
                             test_steps, engine)
    return FactoredResult(
        config=config, steps=int(steps), seed=int(seed), first_trial=int(first_trial),
        trials=int(trials), engine=engine, model_name=model.name,
        model_hash=model.content_hash(), discount=fa.gamma, test_steps=int(test_steps),
        theta_loc=state["theta_loc"], theta_pair=state["theta_pair"],
        theta_bar_loc=state["bar_loc"], theta_bar_pair=state["bar_pair"],
        w_loc=state["w_loc"], w_pair=state["w_pair"], v_loc=state["v_loc"],
        v_pair=state["v_pair"], scores=test,
        wins=np.asarray(state["wins"], dtype=np.int64),
        losses=np.asarray(state["losses"], dtype=np.int64),
        impossible=np.asarray(state["impossible"], dtype=np.int64),
        rewards=rewards, seconds=seconds, test_seconds=time.perf_counter() - tick,
        selection=selection,
    )


_STATE = ("theta_loc", "theta_pair", "bar_loc", "bar_pair", "w_loc", "w_pair", "v_loc",
          "v_pair", "wins", "losses", "impossible")


def _learn_state(fa: FactoredArrays, steps: int, trials: int, seed: int, first_trial: int,
                 engine: str, rewards: np.ndarray | None) -> tuple[dict, float]:
    """Trials ``first_trial ..`` of ``seed`` learned ``steps`` steps: their state by name
    (:data:`_STATE`) and the seconds it took; fills ``rewards (trials, steps)`` if given."""
    gens = trial_streams(seed, trials, first_trial, child=0)
    u_start = np.array([g.random(fa.n_agents) for g in gens])
    start = time.perf_counter()
    learn = _learn_reference if engine == "reference" else _learn_compiled
    state = learn(fa, gens, u_start, steps, first_trial, rewards)
    return {a: state[a] for a in _STATE}, time.perf_counter() - start


def _learn_reference(fa: FactoredArrays, gens: list, u_start: np.ndarray, steps: int,
                     first_trial: int, rewards: np.ndarray | None) -> dict:
    """The reference engine's learning: every trial in turn, step by step (``learning_step``).

    ``gens`` are the trials' learning streams, ``u_start (K, n)`` their start draws. Returns
    the learned state by name (:data:`_STATE`: as :class:`FactoredResult`'s but ``bar_loc``,
    ``bar_pair`` for theta_bar); fills ``rewards (K, steps)`` if given.
    """
    done = run_reference(gens, u_start, steps, fa.draws_per_step, first_trial, rewards,
                         lambda u: reference.new_trial(fa, u),
                         lambda trial, row: reference.learning_step(fa, trial, row))
    return {a: np.array([[getattr(ag, a) for ag in tr.agents] for tr in done]) for a in _STATE}


def _start_state(fa: FactoredArrays, u_start: np.ndarray) -> FactoredTrialArrays:
    """The compiled engine's trials at their initialisation (``u_start (K, n)``: the starts)."""
    K, n, X, A, M = len(u_start), fa.n_agents, fa.n_local, fa.n_act, fa.slots
    theta_loc = np.broadcast_to(fa.theta_loc0, (K, n, X, A)).copy()
    theta_pair = np.broadcast_to(fa.theta_pair0, (K, n, M, X, X, A)).copy()
    return FactoredTrialArrays(
        x=np.array([[reference.sample(fa.b0[k], u_start[i, k]) for k in range(n)]
                    for i in range(K)], dtype=np.int64),
        marg=np.stack([np.stack([reference.start_marginals(fa, k) for k in range(n)])] * K),
        theta_loc=theta_loc,
        theta_pair=theta_pair,
        bar_loc=theta_loc.copy(),
        bar_pair=theta_pair.copy(),
        w_loc=np.zeros((K, n, X, A)),
        w_pair=np.zeros((K, n, M, X, X, A)),
        v_loc=np.zeros((K, n, X)),
        v_pair=np.zeros((K, n, M, X, X)),
        last=np.zeros((K, n, M), dtype=np.int64),
        cl=np.zeros((K, n, M)),
        dl=np.zeros((K, n, M)),
        cacc=np.zeros((K, n)),
        dacc=np.zeros((K, n)),
        wins=np.zeros((K, n), dtype=np.int64),
        losses=np.zeros((K, n), dtype=np.int64),
        impossible=np.zeros((K, n), dtype=np.int64),
        status=np.full((K, 3), -1, dtype=np.int64),
    )


def _learn_compiled(fa: FactoredArrays, gens: list, u_start: np.ndarray, steps: int,
                    first_trial: int, rewards: np.ndarray | None) -> dict:
    """The compiled engine's learning: all trials, a block of steps per kernel call.

    Arguments and result as :func:`_learn_reference`'s.
    """
    from decpomdp._kernels.factored import CODES, finish_lazy, learn_block

    trial = _start_state(fa, u_start)
    model, params = fa.model_arrays(), fa.params()
    for t0, U, buf in uniform_blocks(gens, steps, fa.draws_per_step):
        learn_block(t0, U, trial, buf, model, params)
        raise_first_failure(trial.status, CODES, first_trial)
        if rewards is not None:
            rewards[:, t0 : t0 + U.shape[1]] = buf[:, : U.shape[1]]
    finish_lazy(steps, trial)
    return trial._asdict()
