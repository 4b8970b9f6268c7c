"""Test runs of the joint learner's frozen policies (SPEC 6), on either engine.

A test run restarts every agent's belief at ``b0`` (still updated, with the
learner's tracker settings), draws the start state from ``b0``, and lets each
agent act from its frozen ``theta`` (not ``theta_bar``): sampled from
``pi_k(b, .)``, or its ``argmax`` with ``greedy``. The score is the discounted
sum ``Σ_{t < test_steps} gamma^t r_t`` with the arrays' ``gamma``.

Randomness: the testing stream of trial ``i`` (child 1 of its seed, see
:mod:`decpomdp.learning.engines`) gives, per episode in order, one uniform for
the start state and then ``n + 2`` per step (the agents' actions, the next
state, the joint observation), as in learning. Greedy runs draw the same
uniforms and ignore the action ones.

The selection among candidates (:mod:`decpomdp.learning.selection`) and
:func:`decpomdp.evaluation.evaluate` both score with :func:`run_scores`.
"""

from __future__ import annotations

import numpy as np

from decpomdp import simulate
from decpomdp.errors import ConfigError
from decpomdp.learning import reference
from decpomdp.learning.arrays import LearnerArrays, prepare
from decpomdp.learning.engines import trial_streams
from decpomdp.learning.result import LearnResult
from decpomdp.models import DecPOMDP, TIDecPOMDP

__all__ = ["run_scores", "evaluate_reference", "LearnedPolicy"]

#: Uniforms drawn per chunk of trials (all episodes together), about 32 MB.
_CHUNK_DRAWS = 2**22


def run_scores(
    arr: LearnerArrays, theta: np.ndarray, seed: int, first_trial: int = 0, runs: int = 1,
    test_steps: int = 50, engine: str = "compiled", greedy: bool = False,
) -> np.ndarray:
    """``runs`` test runs of each trial's frozen ``theta (K, n, S, A)`` (SPEC 6).

    Trial ``i`` (``first_trial + i`` of ``seed``) runs on its testing stream (child 1), its
    runs one after the other. Returns ``(K, runs)`` scores ``Σ_{t < test_steps} gamma^t r_t``.
    """
    episodes = runs
    K = theta.shape[0]
    gens = trial_streams(seed, K, first_trial, 1)
    draws = simulate.test_draws(test_steps, arr.n_agents)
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
        part = np.ascontiguousarray(theta[lo:hi])
        if engine == "reference":
            scores[lo:hi] = evaluate_reference(arr, part, U, greedy)
        else:
            from decpomdp._kernels.scoring import evaluate_block

            evaluate_block(U, part, b_start, marg_start, b0, bool(greedy), scores[lo:hi],
                           model_arrays, params)
    return scores


def evaluate_reference(
    arr: LearnerArrays, theta: np.ndarray, U: np.ndarray, greedy: bool
) -> np.ndarray:
    """Scores of test runs in plain NumPy (twin of ``_kernels.scoring.evaluate_block``).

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
