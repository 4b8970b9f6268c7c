"""Evaluation of learned policies (SPEC 6): test runs from ``b0`` with frozen parameters.

A test run restarts every agent's belief at ``b0`` (still updated, with the
learner's tracker settings), draws the start state from ``b0``, and lets each
agent act from its frozen ``theta`` (not ``theta_bar``): sampled from
``pi_k(b, .)``, or its ``argmax`` with ``greedy``. The score is the discounted
sum ``Σ_{t < test_steps} gamma^t r_t`` with the config's ``gamma``.

Randomness: the testing stream of trial ``i`` (child 1 of its seed, see
:mod:`decpomdp.learning.learner`) gives, per episode in order, one uniform for
the start state and then ``n + 2`` per step (the agents' actions, the next
state, the joint observation), as in learning. Greedy runs draw the same
uniforms and ignore the action ones.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from decpomdp import simulate
from decpomdp._rng import RngLike, resolve_rng
from decpomdp.errors import ConfigError
from decpomdp.learning import reference
from decpomdp.learning.arrays import LearnerArrays, prepare
from decpomdp.learning.learner import ENGINES, trial_streams
from decpomdp.learning.result import LearnResult
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.policy import Policy

__all__ = [
    "evaluate",
    "evaluate_learned",
    "evaluate_reference",
    "LearnedPolicy",
    "test_draws",
]

_CHUNK_DRAWS = 2**22


test_draws = simulate.test_draws


def evaluate_reference(
    arr: LearnerArrays, theta: np.ndarray, U: np.ndarray, greedy: bool
) -> np.ndarray:
    """Scores of test runs in plain NumPy (twin of ``_kernels.learner.evaluate_block``).

    Parameters
    ----------
    theta : (K, n, S, A) frozen parameters.
    U : (K, E, test_draws) uniforms.

    Returns
    -------
    scores : (K, E) ``Σ_t gamma^t r_t``.
    """
    K, E = U.shape[0], U.shape[1]
    scores = np.zeros((K, E))
    for i in range(K):
        policy = LearnedPolicy.from_arrays(arr, theta[i], greedy)
        for e in range(E):
            scores[i, e] = simulate.run_episode(
                arr.env_T, arr.env_O, arr.reward, arr.b0, arr.n_actions, arr.n_observations,
                policy, U[i, e], arr.gamma,
            )
    return scores


def evaluate(
    model: DecPOMDP | TIDecPOMDP,
    policy: LearnResult | Policy,
    *,
    test_steps: int = 50,
    episodes: int = 1,
    greedy: bool = False,
    seed: RngLike = None,
    engine: Literal["compiled", "reference"] = "compiled",
    discount: float | None = None,
) -> np.ndarray:
    """Discounted scores of test runs of ``policy`` on ``model`` (SPEC 6).

    ``policy`` is a :class:`LearnResult` (every trial's learned policies, on the
    compiled kernels; see :func:`evaluate_learned`) or any :class:`decpomdp.policy.Policy`
    (policy trees, controllers, MBDP policies, hand-written ones; see
    :func:`decpomdp.simulate.run_episodes`).

    Returns
    -------
    scores : (trials, episodes) for a ``LearnResult``, (1, episodes) for any other policy:
        ``Σ_{t < test_steps} gamma^t r_t`` with ``gamma`` = ``discount``, else the learner's
        discount (learned policies) or the model's.
    """
    if isinstance(policy, LearnResult):
        return evaluate_learned(model, policy, test_steps=test_steps, episodes=episodes,
                                greedy=greedy, seed=seed, engine=engine, discount=discount)
    if not isinstance(policy, Policy):
        raise ConfigError(
            f"policy must be a LearnResult or implement decpomdp.policy.Policy (n_agents, "
            f"reset, act, observe); got {type(policy).__name__}"
        )
    gamma = model.discount if discount is None else float(discount)
    rng = resolve_rng(0 if seed is None else seed)
    return simulate.run_episodes(model, policy, test_steps=test_steps, episodes=episodes,
                                 discount=gamma, rng=rng)[None, :]


class LearnedPolicy:
    """One trial's frozen learned policies as a :class:`decpomdp.policy.Policy` (SPEC 6).

    Agent ``k`` acts on its own belief (restarted at ``b0`` by :meth:`reset`,
    updated by :meth:`observe` with its own action and observation, and the
    shared reward where the learner conditions on it), from ``theta`` of the
    trial, sampling ``pi_k(b, .)`` with its uniform or, with ``greedy``, its argmax.
    It reads like the reference engine (:mod:`decpomdp.learning.reference`).
    """

    def __init__(self, model: DecPOMDP | TIDecPOMDP, result: LearnResult, trial: int = 0,
                 greedy: bool = False):
        result.check_model(model)
        if not 0 <= trial < result.trials:
            raise ConfigError(f"trial must be in 0 .. {result.trials - 1}, got {trial}")
        self._set(prepare(model, result.config), np.asarray(result.theta[trial]), greedy)

    @classmethod
    def from_arrays(cls, arr: LearnerArrays, theta: np.ndarray, greedy: bool = False
                    ) -> LearnedPolicy:
        """From prepared arrays and ``theta (n, S, A)`` (the reference engine's test runs)."""
        self = cls.__new__(cls)
        self._set(arr, theta, greedy)
        return self

    def _set(self, arr: LearnerArrays, theta: np.ndarray, greedy: bool) -> None:
        self.arr, self.theta, self.greedy = arr, theta, bool(greedy)
        self.discount = arr.gamma
        self.reset()

    @property
    def n_agents(self) -> int:
        return self.arr.n_agents

    def reset(self, rng: np.random.Generator | None = None) -> None:
        self._agents = []
        for k in range(self.n_agents):
            b, marg = reference.start_belief(self.arr)
            self._agents.append(
                reference.AgentState(self.theta[k], self.theta[k], None, None, b, marg)
            )

    def act(self, u: np.ndarray) -> np.ndarray:
        acts = np.empty(self.n_agents, dtype=np.int64)
        for k, st in enumerate(self._agents):
            pi = reference.policy(self.arr, k, st.b, st.theta).pi
            acts[k] = int(np.argmax(pi)) if self.greedy else simulate.sample_index(pi, u[k])
        return acts

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        for k, st in enumerate(self._agents):
            st.b, st.marginals, _ = reference.track(
                self.arr, k, st, int(actions[k]), int(observations[k]), float(reward)
            )


def evaluate_learned(
    model: DecPOMDP | TIDecPOMDP,
    result: LearnResult,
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
    result : from :func:`~decpomdp.learning.learn` or :meth:`LearnResult.load`.
    test_steps : steps per test run.
    episodes : test runs per trial.
    greedy : act by ``argmax_c pi_k(b, c)`` instead of sampling.
    seed : ``None`` uses each trial's own testing stream; an integer ``s`` uses the
        testing streams that ``learn(..., seed=s)`` would give the same trials.
    engine : ``"compiled"`` or ``"reference"`` (equal to 1e-9).
    discount : the score's ``gamma`` (default: the learner's discount).

    Returns
    -------
    scores : (trials, episodes) float64, ``Σ_{t < test_steps} gamma^t r_t``.
    """
    result.check_model(model)
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    for name, value, low in (("test_steps", test_steps, 0), ("episodes", episodes, 1)):
        if not isinstance(value, (int, np.integer)) or value < low:
            raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    arr = prepare(model, result.config)
    if discount is not None:
        arr = dataclasses.replace(arr, gamma=float(discount))
    K = result.trials
    gens = trial_streams(result.seed if seed is None else int(seed), K, result.first_trial, 1)
    draws = test_draws(test_steps, arr.n_agents)
    scores = np.empty((K, episodes))
    chunk = max(1, _CHUNK_DRAWS // (episodes * draws))
    b_start, marg_start = reference.start_belief(arr)
    if marg_start is None:
        marg_start = np.zeros((arr.n_agents, 1))
    model_arrays, params = arr.model_arrays(), arr.params()
    b0 = np.array(arr.b0, dtype=np.float64)  # writeable: one compiled specialisation
    for lo in range(0, K, chunk):
        hi = min(K, lo + chunk)
        U = np.stack([g.random((episodes, draws)) for g in gens[lo:hi]])
        theta = np.ascontiguousarray(result.theta[lo:hi])
        if engine == "reference":
            scores[lo:hi] = evaluate_reference(arr, theta, U, greedy)
        else:
            from decpomdp._kernels.learner import evaluate_block

            evaluate_block(U, theta, b_start, marg_start, b0, bool(greedy), scores[lo:hi],
                           model_arrays, params)
    return scores
