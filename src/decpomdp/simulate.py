"""The one place where a step of a model is sampled (SPEC 1, SPEC 4.2).

Every draw is an inverse-CDF lookup of a given uniform ``u`` in ``[0, 1)``
(:func:`sample_index`): the first index ``i`` with ``u < p[0] + ... + p[i]``;
when rounding leaves the cumulative sum below ``u`` the last index of positive
probability is taken, so a zero-probability outcome is never drawn.

A step from state ``s`` under joint action ``a`` consumes two uniforms:
``u_y`` for the next state ``y ~ T[a, s, .]`` and ``u_z`` for the joint
observation ``z ~ O[a, y, .]``; the agents receive the realized reward
``reward[a, s, y, z]`` of that outcome (``reward`` as built by
:func:`realized_reward_table`). The learner, the evaluation of every policy
kind, the environments and the planners' Monte Carlo checks call this module,
so that a seeded environment replays a learning trial.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from decpomdp._rng import RngLike, resolve_rng
from decpomdp.errors import ConfigError
from decpomdp.models.joint import component_table, n_joint
from decpomdp.policy import Policy

__all__ = [
    "sample_index",
    "sample_rows",
    "sample_start",
    "step",
    "step_rows",
    "realized_reward_table",
    "run_episodes",
    "run_episode",
    "run_state_policy",
    "test_draws",
]


def sample_index(p: np.ndarray, u: float) -> int:
    """Inverse CDF of ``p`` at ``u``: first ``i`` with ``u < cumsum(p)[i]``, else the last p > 0."""
    i = int(np.searchsorted(np.cumsum(p), u, side="right"))
    if i >= len(p):
        i = int(np.flatnonzero(p > 0.0)[-1])
    return i


def sample_rows(P: np.ndarray, u: np.ndarray) -> np.ndarray:
    """:func:`sample_index` of each row ``P[r]`` at ``u[r]``: ``(R, n)``, ``(R,)`` -> ``(R,)``."""
    c = np.cumsum(P, axis=1)
    i = (u[:, None] >= c).sum(axis=1)  # first i with u < c[i] (the cumsum is non-decreasing)
    over = np.flatnonzero(i >= P.shape[1])
    for r in over:  # rounding left the sum below u: the last outcome of positive probability
        i[r] = np.flatnonzero(P[r] > 0.0)[-1]
    return i.astype(np.int64)


def test_draws(test_steps: int, n_agents: int) -> int:
    """Uniforms per test run: the start state, then ``n + 2`` per step."""
    return 1 + test_steps * (n_agents + 2)


def sample_start(b0: np.ndarray, u: float) -> int:
    """A start state ``s ~ b0`` from the uniform ``u``."""
    return sample_index(b0, u)


def step_rows(
    T: np.ndarray,
    O: np.ndarray,
    reward: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    u_y: np.ndarray,
    u_z: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`step` for many runs side by side: ``(R,)`` states, joint actions and uniforms.

    Returns ``(y, z, r)``, each ``(R,)``; row ``i`` is ``step(T, O, reward, s[i], a[i], u_y[i],
    u_z[i])`` exactly (the same inverse-CDF rule, :func:`sample_rows`).
    """
    y = sample_rows(T[a, s], u_y)
    z = sample_rows(O[a, y], u_z)
    r = reward[a, s, y, z if reward.shape[3] > 1 else 0]
    return y, z, r


def realized_reward_table(model) -> np.ndarray:
    """The reward of each outcome, ``(A, S, S, Z or 1)``: ``R_obs``, else ``R_next``, else ``R``.

    The last axis has length 1 when the reward does not depend on the
    observation; a model without outcome rewards repeats ``R[a, s]``.
    """
    flat = model.flatten() if hasattr(model, "flatten") else model
    if getattr(flat, "R_obs", None) is not None:
        return np.asarray(flat.R_obs)
    return np.asarray(flat.realized_reward())[:, :, :, None]


def step(
    T: np.ndarray, O: np.ndarray, reward: np.ndarray, s: int, a: int, u_y: float, u_z: float
) -> tuple[int, int, float]:
    """One step: ``y ~ T[a, s, .]``, ``z ~ O[a, y, .]``, the realized reward ``r``.

    Parameters
    ----------
    T : (A, S, S) transitions.
    O : (A, S, Z) joint observations given the new state.
    reward : (A, S, S, Z or 1) realized rewards (:func:`realized_reward_table`).
    s, a : state and joint action.
    u_y, u_z : the step's two uniforms.

    Returns
    -------
    (y, z, r) : next state, joint observation index, realized shared reward.
    """
    y = sample_index(T[a, s], u_y)
    z = sample_index(O[a, y], u_z)
    r = float(reward[a, s, y, z if reward.shape[3] > 1 else 0])
    return y, z, r


def run_episodes(
    model: Any,
    policy: Policy,
    *,
    test_steps: int,
    episodes: int,
    discount: float,
    rng: RngLike,
) -> np.ndarray:
    """Scores ``(episodes,)`` of ``policy`` in ``episodes`` runs of ``test_steps`` steps.

    Each run draws ``1 + test_steps (n + 2)`` uniforms (:func:`test_draws`): the
    start state ``s ~ b0``, then per step one per agent (handed to
    :meth:`Policy.act`), the next state and the joint observation, through the
    one simulator :func:`decpomdp.simulate.step`. The draws of all runs come as
    one ``(episodes, draws)`` block of ``rng``, as a learned trial's testing
    stream gives them, so a learned trial wrapped as
    :class:`~decpomdp.learning.LearnedPolicy` scores exactly what
    :func:`~decpomdp.evaluation.evaluate_learned` gives it. Policies with random
    internal transitions draw them from a second Generator spawned from ``rng``.
    """
    for name, value, low in (("test_steps", test_steps, 0), ("episodes", episodes, 1)):
        if not isinstance(value, int | np.integer) or value < low:
            raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    flat = model.flatten()
    if policy.n_agents != flat.n_agents:
        raise ConfigError(
            f"policy has {policy.n_agents} agents, model {model.name!r} has {flat.n_agents}"
        )
    rng = resolve_rng(rng)
    reward = realized_reward_table(flat)
    U = rng.random((episodes, test_draws(test_steps, flat.n_agents)))
    internal = rng.spawn(1)[0]
    scores = np.zeros(episodes)
    for e in range(episodes):
        scores[e] = run_episode(flat.T, flat.O, reward, flat.b0, flat.n_actions,
                                flat.n_observations, policy, U[e], discount, internal)
    return scores


def run_episode(
    T: np.ndarray,
    O: np.ndarray,
    reward: np.ndarray,
    b0: np.ndarray,
    n_actions: Any,
    n_observations: Any,
    policy: Policy,
    U: np.ndarray,
    discount: float,
    rng: np.random.Generator | None = None,
) -> float:
    """The discounted score ``Σ_t discount^t r_t`` of one run of ``policy`` from given uniforms.

    Parameters
    ----------
    T, O, reward : the flat model's arrays, as :func:`step` takes them.
    b0 : (S,) start distribution.
    n_actions, n_observations : the agents' individual sizes.
    policy : any :class:`~decpomdp.policy.Policy`.
    U : (1 + steps (n + 2),) uniforms: the start state, then per step one per agent
        (for :meth:`Policy.act`), the next state and the joint observation.
    rng : for the policy's random internal transitions (:meth:`Policy.reset`).
    """
    n = len(n_actions)
    strides = np.array([n_joint(n_actions[k + 1 :]) for k in range(n)], dtype=np.int64)
    obs_table = component_table(tuple(int(z) for z in n_observations))
    policy.reset(rng)
    sees_state = getattr(policy, "sees_state", False)  # a fully observable (MMDP) policy
    s = sample_start(b0, U[0])
    score, disc = 0.0, 1.0
    for t in range((len(U) - 1) // (n + 2)):
        row = U[1 + t * (n + 2) : 1 + (t + 1) * (n + 2)]
        if sees_state:
            policy.see_state(s)  # type: ignore[attr-defined]
        acts = np.asarray(policy.act(row[:n]), dtype=np.int64)
        y, z, r = step(T, O, reward, s, int(acts @ strides), row[n], row[n + 1])
        score += disc * r
        disc *= discount
        policy.observe(acts, obs_table[z], r)
        s = y
    return score


def run_state_policy(model: Any, table: np.ndarray, *, discount: float, runs: int,
                     rng: RngLike) -> np.ndarray:
    """Scores ``(runs,)`` of a policy that sees the state, ``table[t, s]`` the joint action
    at step ``t`` in state ``s`` (the MMDP's), over ``len(table)`` steps.

    All runs side by side: ``runs`` uniforms for the start states ``s ~ b0``, then
    ``runs`` per step for the next states (:func:`sample_rows`); no observation is drawn
    (the policy needs none), and each run collects the realized reward of its outcome.
    Table 1's ``mmdp_simulated`` row (other draws than :func:`run_episodes`, the same
    expectation).
    """
    rng = resolve_rng(rng)
    flat = model.flatten()
    reward = flat.realized_reward()
    s = sample_rows(np.broadcast_to(flat.b0, (runs, flat.n_states)), rng.random(runs))
    total = np.zeros(runs)
    for t in range(len(table)):
        a = table[t, s]
        y = sample_rows(flat.T[a, s], rng.random(runs))
        total += discount**t * reward[a, s, y]
        s = y
    return total
