"""The ``ctde`` learner's driver: :func:`learn_ctde`, :class:`CtdeResult`, :class:`MemoryPolicy`.

Randomness (as every learner's, docs/learner.md): trial ``i`` of ``seed`` has
``SeedSequence(seed, spawn_key=(i,))``; child 0 is its learning stream, child 1 its
testing stream. The learning stream gives each episode ``1 + H (n + 2)`` uniforms, episode
after episode (the last, shorter episode of a budget that ``H`` does not divide still
takes a full row); the test run is :func:`decpomdp.simulate.run_episodes` of the trial's
:class:`MemoryPolicy` on the testing stream (:func:`~decpomdp.simulate.run_episode` on
the draws :func:`~decpomdp.simulate.run_episodes` takes), so :func:`decpomdp.evaluation.evaluate` of
that policy with the same Generator gives the same score.

Memory: each trial holds ``θ``, ``w`` and the critic (:meth:`CtdeArrays.bytes_per_trial`);
trials run in chunks that fit ``memory_limit`` (the estimate is made before anything is
allocated), and only the policies (``θ``) are kept, when they fit ``keep_limit``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from decpomdp._version import __version__
from decpomdp.budget import BudgetExceeded, parse_memory
from decpomdp.errors import ConfigError
from decpomdp.learning.ctde import reference
from decpomdp.learning.ctde.arrays import CtdeArrays, prepare_ctde
from decpomdp.learning.ctde.config import CtdeConfig
from decpomdp.learning.engines import check_arguments, trial_streams
from decpomdp.simulate import run_episode, sample_index, test_draws
from decpomdp.statistics import Summary

__all__ = ["learn_ctde", "CtdeResult", "MemoryPolicy"]

#: Uniforms per block of episodes (all trials of a chunk together), about 16 MB.
_BLOCK_DRAWS = 2**21


class MemoryPolicy:
    """A trial's frozen policies: agent ``k`` acts from ``softmax θ_k[m_k]`` of its own memory
    (a window or a belief node, updated by the memory table ``arr.transitions``).

    Implements :class:`decpomdp.policy.Policy`; ``theta`` is ``(n, M, A)`` (padded), ``arr``
    the learner's arrays (memory layout, action counts).
    """

    def __init__(self, arr: CtdeArrays, theta: np.ndarray) -> None:
        self._arr = arr
        self._theta = np.asarray(theta, dtype=np.float64)
        self._mem = [0] * arr.n_agents

    @property
    def n_agents(self) -> int:
        return self._arr.n_agents

    def reset(self, rng: np.random.Generator | None = None) -> None:
        self._mem = [0] * self.n_agents

    def probabilities(self, k: int) -> np.ndarray:
        """``π_k(· | m_k)`` at agent ``k``'s current memory."""
        return reference.policy_row(self._theta[k, self._mem[k], : self._arr.n_actions[k]])

    def act(self, u: np.ndarray) -> np.ndarray:
        return np.array([sample_index(self.probabilities(k), float(u[k]))
                         for k in range(self.n_agents)], dtype=np.int64)

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        self._mem = [reference.next_memory(self._arr, k, self._mem[k], int(actions[k]),
                                           int(observations[k])) for k in range(self.n_agents)]


@dataclass(eq=False)
class CtdeResult:
    """What :func:`learn_ctde` returns.

    Attributes
    ----------
    config, steps, trials, seed, first_trial, engine : the run.
    model_name, model_hash : the model learned on.
    discount : the discount learned at (and of the test scores).
    windows, memories : ``(n,)`` each agent's window ``K_k`` and its number of memories.
    scores : ``(K,)`` each trial's one test run (``test_steps`` steps from ``b0``).
    returns : ``(K, episodes)`` undiscounted reward of each learning episode.
    theta : ``(K, n, M, A)`` the frozen policies, or None where they did not fit
        ``keep_limit``.
    seconds, test_seconds : wall time of learning and of the test runs.
    """

    config: CtdeConfig
    steps: int
    trials: int
    seed: int
    first_trial: int
    engine: str
    model_name: str
    model_hash: str
    discount: float
    test_steps: int
    windows: np.ndarray
    memories: np.ndarray
    scores: np.ndarray
    returns: np.ndarray
    theta: np.ndarray | None
    seconds: float
    test_seconds: float
    version: str = __version__
    arrays: CtdeArrays | None = field(default=None, repr=False)

    @property
    def n_agents(self) -> int:
        return len(self.windows)

    def summary(self) -> Summary:
        """Mean, standard error and 95% CI of the per-trial scores."""
        return Summary.of(self.scores)

    def policy(self, trial: int = 0) -> MemoryPolicy:
        """Trial ``trial``'s frozen policies (index into this result's trials)."""
        if self.theta is None or self.arrays is None:
            raise ConfigError("this result kept no policies (they did not fit keep_limit)")
        if not 0 <= trial < self.trials:
            raise ConfigError(f"trial must be in [0, {self.trials}), got {trial!r}")
        return MemoryPolicy(self.arrays, self.theta[trial])


def _learn_chunk(arr: CtdeArrays, gens: list, steps: int, engine: str, bar) -> tuple:
    """Learn the trials of ``gens`` (one chunk): ``(theta, returns)``."""
    K, n, H = len(gens), arr.n_agents, arr.episode
    M, A, S = int(arr.memories.max()), int(arr.n_actions.max()), arr.n_states
    E = math.ceil(steps / H)
    lengths = np.array([min(H, steps - e * H) for e in range(E)], dtype=np.int64)
    L = arr.draws_per_episode
    returns = np.zeros((K, E))
    if engine == "reference":
        thetas = []
        for i, g in enumerate(gens):
            trial = reference.new_trial(arr)
            for e in range(E):
                returns[i, e] = reference.episode(arr, trial, g.random(L), int(lengths[e]))
                if bar is not None:
                    bar.update(int(lengths[e]))
            thetas.append(trial.theta)
        return np.array(thetas).reshape(K, n, M, A), returns
    from decpomdp._kernels.ctde import learn_episodes, learn_episodes_cf
    from decpomdp._kernels.threads import run_chunks

    theta = np.zeros((K, n, M, A))
    if arr.theta_start is not None:
        theta[:] = arr.theta_start
    if arr.counterfactual:
        q0 = np.zeros((K, S, len(arr.act_table)))
        if arr.q0_start is not None:
            q0[:] = arr.q0_start
        critic = (q0, np.zeros((K, n, S, M, A)))
    else:
        critic = (np.zeros((K, n, M, A)), np.zeros((K, S)), np.zeros((K, n, S, M)))
    model = (*arr.T_support, arr.O, arr.reward, arr.b0, arr.n_actions, arr.n_observations,
             arr.strides, arr.obs_table, arr.transitions)
    Eb = int(max(1, min(E, _BLOCK_DRAWS // max(1, K * L))))
    for e0 in range(0, E, Eb):
        e1 = min(E, e0 + Eb)
        U = np.empty((K, e1 - e0, L))
        for i, g in enumerate(gens):
            g.random(out=U[i])
        block = np.zeros((K, e1 - e0))
        if arr.counterfactual:
            run_chunks(learn_episodes_cf, K, U, lengths[e0:e1], theta, *critic, block, *model,
                       arr.act_table, arr.gamma, arr.alpha, arr.beta, arr.scale, arr.entropy)
        else:
            run_chunks(learn_episodes, K, U, lengths[e0:e1], theta, *critic, block, *model,
                       arr.gamma, arr.alpha, arr.beta, arr.scale)
        returns[:, e0:e1] = block
        if bar is not None:
            bar.update(int(lengths[e0:e1].sum()) * K)
    if not np.isfinite(theta).all():
        raise ConfigError("the ctde learner's theta became non-finite (lower alpha or beta)")
    return theta, returns


def learn_ctde(model, config: CtdeConfig | None = None, *, steps: int = 10_000,
               trials: int = 1, seed: int = 0, first_trial: int = 0, test_steps: int = 50,
               engine: Literal["compiled", "reference"] = "compiled",
               memory_limit: int | str = "2G", keep_limit: int | str = "256M",
               progress: bool = False) -> CtdeResult:
    """Learn ``trials`` trials of ``steps`` steps each, then test each once (docs/ctde.md).

    Parameters
    ----------
    model : a flat or transition-independent Dec-POMDP (flattened).
    config : the options (default ``CtdeConfig()``).
    steps : learning steps per trial, in episodes of ``config.episode`` steps from ``b0``.
    trials, seed, first_trial : trials ``first_trial .. first_trial + trials - 1`` of ``seed``.
    test_steps : steps of each trial's test run (50: SPEC 6).
    engine : ``"compiled"`` (Numba, trials shared among threads) or ``"reference"`` (NumPy).
    memory_limit : the most that one chunk of trials may hold (``θ``, ``w``, critic).
    keep_limit : the policies of all trials are kept when they fit this, else dropped
        (0: never kept).
    progress : a progress bar over learning steps.

    Raises
    ------
    ConfigError on bad arguments; BudgetExceeded if one trial alone needs more than
    ``memory_limit``.
    """
    config = CtdeConfig() if config is None else config
    check_arguments(engine, steps=steps, trials=trials, seed=seed, first_trial=first_trial,
                    test_steps=test_steps)
    arr = prepare_ctde(model, config)
    per_trial = arr.bytes_per_trial()
    limit = parse_memory(memory_limit)
    if per_trial > limit:
        raise BudgetExceeded("memory", f"one ctde trial on {model.name!r} needs "
                             f"{per_trial / 2**20:.0f} MiB (windows {arr.windows.tolist()}, "
                             f"memories {arr.memories.tolist()}); memory_limit is "
                             f"{limit / 2**20:.0f} MiB")
    chunk = max(1, min(trials, limit // per_trial))
    n, M, A = arr.n_agents, int(arr.memories.max()), int(arr.n_actions.max())
    keep = keep_limit != 0 and trials * n * M * A * 8 <= parse_memory(keep_limit)
    from tqdm import tqdm

    bar = tqdm(total=steps * trials, unit="step", unit_scale=True, disable=not progress,
               desc=f"ctde {model.name}", leave=False)
    gens = trial_streams(seed, trials, first_trial, child=0)
    tests = trial_streams(seed, trials, first_trial, child=1)
    scores = np.zeros(trials)
    returns = np.zeros((trials, math.ceil(steps / arr.episode)))
    theta_all = np.zeros((trials, n, M, A)) if keep else None
    seconds = test_seconds = 0.0
    for lo in range(0, trials, chunk):
        hi = min(trials, lo + chunk)
        start = time.perf_counter()
        theta, returns[lo:hi] = _learn_chunk(arr, gens[lo:hi], steps, engine, bar)
        seconds += time.perf_counter() - start
        start = time.perf_counter()
        for i in range(lo, hi):
            u = tests[i].random((1, test_draws(test_steps, n)))[0]  # run_episodes' layout
            scores[i] = run_episode(arr.T, arr.O, arr.reward, arr.b0, arr.n_actions,
                                    arr.n_observations, MemoryPolicy(arr, theta[i - lo]), u,
                                    arr.gamma)
        test_seconds += time.perf_counter() - start
        if keep:
            theta_all[lo:hi] = theta
    bar.close()
    return CtdeResult(config=config, steps=int(steps), trials=int(trials), seed=int(seed),
                      first_trial=int(first_trial), engine=engine, model_name=model.name,
                      model_hash=model.content_hash(), discount=arr.gamma,
                      test_steps=int(test_steps), windows=arr.windows, memories=arr.memories,
                      scores=scores, returns=returns, theta=theta_all, seconds=seconds,
                      test_seconds=test_seconds, arrays=arr)
