"""What both engines of the ``ctde`` learner read: :class:`CtdeArrays` (:func:`prepare_ctde`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from decpomdp.errors import ConfigError
from decpomdp.learning.ctde.config import MAX_CRITIC_ENTRIES, CtdeConfig
from decpomdp.models.joint import component_table, n_joint
from decpomdp.simulate import realized_reward_table

__all__ = ["CtdeArrays", "prepare_ctde", "window_of", "window_transitions"]


def support_of(T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``T``'s positive entries row by row, in state order: ``(index, value, count)``,
    ``(A, S, W)``, ``(A, S, W)``, ``(A, S)`` with ``W`` the most in a row. An inverse-CDF draw
    over a row's positive entries is the draw over the whole row (adding a zero leaves the
    running sum as it is), so the kernels draw the next state from these in ``O(W)``."""
    positive = T > 0.0
    count = positive.sum(axis=2)
    width = max(1, int(count.max()))
    index = np.zeros((*T.shape[:2], width), dtype=np.int64)
    value = np.zeros((*T.shape[:2], width))
    a, s, y = np.nonzero(positive)  # row-major: y ascending within each (a, s)
    slot = np.arange(len(y)) - np.repeat(np.cumsum(count.ravel()) - count.ravel(),
                                         count.ravel())
    index[a, s, slot] = y
    value[a, s, slot] = T[a, s, y]
    return index, value, count.astype(np.int64)


def window_of(n_states: int, tokens: int, window: int, per: int = 1) -> int:
    """``K_k``: the largest ``k <= window`` with ``n_states · tokens^k · per <= 2^22``, at
    least 1 (``per``: 1, or the agent's actions for the counterfactual critic)."""
    k = 1
    while k < window and n_states * tokens ** (k + 1) * per <= MAX_CRITIC_ENTRIES:
        k += 1
    return k


def window_transitions(tokens: np.ndarray, memories: np.ndarray, n_actions: np.ndarray,
                       n_observations: np.ndarray) -> np.ndarray:
    """The windows as a memory table: ``next[k, m, a |Z_k| + z] = (m B_k + 1 + a |Z_k| + z)
    mod M_k`` (``M_k = B_k^{K_k}``: the last ``K_k`` tokens, the newest least significant),
    ``(n, max M_k, max |A_k| |Z_k|)`` int64, 0 where an agent has fewer memories or pairs."""
    n = len(tokens)
    M, L = int(memories.max()), int((n_actions * n_observations).max())
    table = np.zeros((n, M, L), dtype=np.int64)
    for k in range(n):
        pairs = int(n_actions[k] * n_observations[k])
        m = np.arange(int(memories[k]))[:, None]
        table[k, : int(memories[k]), :pairs] = (m * int(tokens[k]) + 1 + np.arange(pairs)) % int(
            memories[k])
    return table


@dataclass(frozen=True)
class CtdeArrays:
    """The flat model's arrays and each agent's memory layout.

    Attributes
    ----------
    T, O, reward, b0 : the model's (``reward`` as :func:`~decpomdp.simulate.realized_reward_table`).
    n_actions, n_observations : ``(n,)`` int64 per agent.
    strides : ``(n,)`` joint action ``= Σ_k a_k strides[k]``.
    obs_table : ``(Z, n)`` each agent's component of a joint observation.
    tokens : ``(n,)`` ``B_k = |A_k| |Z_k| + 1``.
    windows : ``(n,)`` ``K_k``, the window after the cap (0 with the belief memory or a
        planner's).
    memories : ``(n,)`` ``M_k = B_k^{K_k}`` (the belief memory or a planner's: its nodes).
    transitions : ``(n, M, L)`` int64: agent ``k``'s memory after acting ``a`` and observing
        ``z`` in memory ``m`` is ``transitions[k, m, a |Z_k| + z]`` (memory 0 at ``b0``);
        for windows, :func:`window_transitions`.
    act_table : ``(A, n)`` each agent's component of a joint action.
    T_support : the kernels' sparse ``T``, :func:`support_of`.
    gamma, alpha, beta : scalars; episode : steps per learning episode.
    scale : the learner's rewards are ``r / scale`` (1, or the model's reward range).
    counterfactual : the critic is ``Q(s, m, a)`` (``config.critic``).
    q0_start : ``(S, A_joint)`` the counterfactual critic's start ``q0`` (``Q* / scale`` with
        ``critic_init="mmdp"``), or None (zeros).
    theta_start : ``(n, M, A)`` the actors' start (``init``: the planner's actions,
        :mod:`~decpomdp.learning.ctde.planner_init`), or None (zeros).
    """

    T: np.ndarray
    O: np.ndarray
    reward: np.ndarray
    b0: np.ndarray
    n_actions: np.ndarray
    n_observations: np.ndarray
    strides: np.ndarray
    obs_table: np.ndarray
    tokens: np.ndarray
    windows: np.ndarray
    memories: np.ndarray
    act_table: np.ndarray
    transitions: np.ndarray
    gamma: float
    alpha: float
    beta: float
    episode: int
    scale: float
    counterfactual: bool
    q0_start: np.ndarray | None = None
    entropy: float = 0.0
    T_support: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    theta_start: np.ndarray | None = None

    @property
    def n_agents(self) -> int:
        return len(self.n_actions)

    @property
    def n_states(self) -> int:
        return self.T.shape[1]

    @property
    def draws_per_episode(self) -> int:
        """One uniform for the start state, then ``n + 2`` per step."""
        return 1 + self.episode * (self.n_agents + 2)

    def bytes_per_trial(self) -> int:
        """float64 ``θ`` ``(n, M, A)`` and the critic: ``w`` ``(n, M, A)``, ``(S,)`` and ``(n, S,
        M)`` for the state critic, ``(S, A_joint)`` and ``(n, S, M, A)`` for the
        counterfactual one (which has no ``w``)."""
        n, M, A, S = self.n_agents, int(self.memories.max()), int(self.n_actions.max()), \
            self.n_states
        if self.counterfactual:
            return 8 * (n * M * A + S * len(self.act_table) + n * S * M * A)
        return 8 * (2 * n * M * A + S + n * S * M)


def prepare_ctde(model, config: CtdeConfig) -> CtdeArrays:
    """The arrays of ``model`` (flat or TI; flattened) for ``config``."""
    if not isinstance(config, CtdeConfig):
        raise ConfigError(f"config must be a CtdeConfig, got {type(config).__name__}")
    flat = model.flatten()
    n_actions = np.asarray(flat.n_actions, dtype=np.int64)
    n_obs = np.asarray(flat.n_observations, dtype=np.int64)
    n = len(n_actions)
    S = flat.n_states
    gamma = float(flat.discount if config.discount is None else config.discount)
    if not 0.0 < gamma <= 1.0:
        raise ConfigError(f"discount must be in (0, 1], got {gamma!r} (the model's)")
    tokens = n_actions * n_obs + 1
    counterfactual = config.critic == "counterfactual"
    per = int(n_actions.max()) if counterfactual else 1  # critic entries per (state, memory)
    theta_start = None
    if config.planner_init != "off":
        from decpomdp.learning.ctde.planner_init import planner_memory

        transitions, memories, theta_start = planner_memory(flat, config, gamma)
        windows = np.zeros(n, dtype=np.int64)
        if S * int(memories.max()) * per > MAX_CRITIC_ENTRIES:
            raise ConfigError(f"planner_init={config.planner_init!r}: the planner's "
                              f"{memories.tolist()} nodes times {S} states"
                              f"{' times the actions' if per > 1 else ''} are over the "
                              f"critic's cap {MAX_CRITIC_ENTRIES:,} (lower planner_size)")
    elif config.memory == "belief":
        from decpomdp.learning.ctde.memory import belief_transitions

        nodes = max(1, min(config.nodes, MAX_CRITIC_ENTRIES // (S * per)))
        transitions, memories, _ = belief_transitions(flat, nodes, config.belief_partner)
        windows = np.zeros(n, dtype=np.int64)
    else:
        windows = np.array([window_of(S, int(b), config.window, int(a) if counterfactual else 1)
                            for b, a in zip(tokens, n_actions)], dtype=np.int64)
        memories = np.array([int(b) ** int(k) for b, k in zip(tokens, windows)], dtype=np.int64)
        transitions = window_transitions(tokens, memories, n_actions, n_obs)
    reward = np.ascontiguousarray(realized_reward_table(flat), dtype=np.float64)
    spread = float(reward.max() - reward.min())
    scale = spread if config.reward_scale == "range" and spread > 0 else 1.0
    q0_start = None
    if config.critic_init == "mmdp":
        if gamma >= 1.0:
            raise ConfigError("critic_init='mmdp': the MMDP's Q* needs a discount below 1, "
                              f"got {gamma!r}")
        from decpomdp.planning.relaxations.mmdp import solve_mmdp

        q0_start = np.ascontiguousarray(solve_mmdp(flat, discount=gamma).Q / scale)
    return CtdeArrays(
        T=np.ascontiguousarray(flat.T, dtype=np.float64),
        O=np.ascontiguousarray(flat.O, dtype=np.float64),
        reward=reward,
        b0=np.ascontiguousarray(flat.b0, dtype=np.float64),
        n_actions=n_actions,
        n_observations=n_obs,
        strides=np.array([n_joint(tuple(int(x) for x in n_actions[k + 1:])) for k in range(n)],
                         dtype=np.int64),
        obs_table=np.ascontiguousarray(component_table(tuple(int(z) for z in n_obs)),
                                       dtype=np.int64),
        tokens=tokens,
        windows=windows,
        memories=memories,
        act_table=np.ascontiguousarray(component_table(tuple(int(a) for a in n_actions)),
                                       dtype=np.int64),
        transitions=transitions,
        gamma=gamma,
        alpha=float(config.alpha),
        beta=float(config.beta),
        episode=int(config.episode),
        scale=scale,
        counterfactual=counterfactual,
        q0_start=q0_start,
        entropy=float(config.entropy),
        T_support=support_of(np.asarray(flat.T, dtype=np.float64)),
        theta_start=theta_start,
    )
