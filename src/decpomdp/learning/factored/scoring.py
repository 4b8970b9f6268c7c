"""Test runs of the factored learner's frozen parameters (SPEC 6), and the bound on them."""

from __future__ import annotations

import numpy as np

from decpomdp.errors import ConfigError
from decpomdp.learning.engines import trial_streams
from decpomdp.learning.factored import reference
from decpomdp.learning.factored.arrays import FactoredArrays, check_model

__all__ = ["evaluate_factored", "run_scores", "upper_bound"]


def evaluate_factored(
    fa: FactoredArrays, theta_loc: np.ndarray, theta_pair: np.ndarray, seed: int,
    first_trial: int = 0, test_steps: int = 50, engine: str = "compiled",
) -> np.ndarray:
    """One test run per trial of frozen ``theta (K, n, ...)`` on the testing streams (child 1).

    Returns ``(K,)`` scores ``Σ_{t < test_steps} gamma^t r_t`` (SPEC 6).
    """
    return run_scores(fa, theta_loc, theta_pair, seed, first_trial, 1, test_steps, engine)[:, 0]


def run_scores(
    fa: FactoredArrays, theta_loc: np.ndarray, theta_pair: np.ndarray, seed: int,
    first_trial: int = 0, runs: int = 1, test_steps: int = 50, engine: str = "compiled",
) -> np.ndarray:
    """``runs`` test runs per trial of frozen ``theta (K, n, ...)`` on the testing streams.

    Trial ``i``'s testing stream (child 1) gives its runs one after the other, each ``n``
    uniforms for the start and ``2n`` per step, so run 0 is :func:`evaluate_factored`'s.
    Returns ``(K, runs)`` scores ``Σ_{t < test_steps} gamma^t r_t`` (SPEC 6).
    """
    K, n = theta_loc.shape[0], fa.n_agents
    gens = trial_streams(seed, K, first_trial, child=1)
    U = np.stack([g.random((runs, n + 2 * n * test_steps)) for g in gens])  # (K, runs, L)
    if engine == "reference":
        return np.array([[reference.test_run(fa, theta_loc[i], theta_pair[i], U[i, m])
                          for m in range(runs)] for i in range(K)]).reshape(K, runs)
    from decpomdp._kernels.factored import test_block

    out = np.zeros((K, runs))
    loc, pair = np.ascontiguousarray(theta_loc), np.ascontiguousarray(theta_pair)
    model, params = fa.model_arrays(), fa.params()
    column = np.zeros(K)
    for m in range(runs):
        test_block(np.ascontiguousarray(U[:, m]), loc, pair, column, model, params)
        out[:, m] = column
    return out


def upper_bound(model, horizon: int = 50, discount: float | None = None) -> float:
    """``Σ_k`` robot ``k``'s optimal ``horizon``-step score on its local rewards alone.

    Pairwise rewards are never positive and each robot's local reward depends on
    its own moves only, so no joint policy scores more (centralized or not).
    """
    check_model(model)
    if model.collision_reward > 0:
        raise ConfigError("the single-agent bound needs a non-positive collision reward")
    return float(sum(model.single_agent_value(k, horizon, discount)
                     for k in range(model.n_agents)))
