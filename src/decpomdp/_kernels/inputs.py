"""The learner's inputs as typed records, shared by the belief trackers, both engines and kernels.

:class:`LearnerArrays` is what :func:`decpomdp.learning.arrays.prepare` makes of
a model and a config. The compiled kernels take two parts of it as
NamedTuples (Numba passes them as typed tuples, fields by name):
:class:`ModelArrays`, the model's arrays, and :class:`LearnerParams`, the
config's scalars, with the discrete options as :class:`~enum.IntEnum` codes
(:class:`Estimate`, :class:`Actor`, :class:`StepRule`). Fields are read by
name everywhere, so two swapped step sizes cannot go unnoticed as two swapped
positional arguments would.

The factored learner's kernels (:mod:`decpomdp._kernels.factored`) take
records of the same kind: :class:`FactoredModel` (the robots' local and
pairwise pieces), :class:`FactoredParams` (the config's scalars, with the
joint learner's :class:`Estimate` and :class:`StepRule` codes) and
:class:`FactoredTrialArrays` (the trials' state); a robot's observation is a
:class:`RobotObservation` code.

This module sits below :mod:`decpomdp.beliefs` and :mod:`decpomdp.learning`
(it imports neither), so both can use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np

__all__ = [
    "Estimate",
    "Actor",
    "StepRule",
    "ValueFeatures",
    "ModelArrays",
    "LearnerParams",
    "LearnerArrays",
    "TrialArrays",
    "RobotObservation",
    "FactoredModel",
    "FactoredParams",
    "FactoredTrialArrays",
]


class Estimate(IntEnum):
    """The estimate of the other agents' actions in the belief update (SPEC 5)."""

    OPTIMISTIC = 0
    PAPER_LITERAL = 1
    UNIFORM = 2


class Actor(IntEnum):
    """The actor's update (SPEC 4.7): natural gradient, or the vanilla ``alpha delta phi``."""

    NATURAL = 0
    VANILLA = 1


class StepRule(IntEnum):
    """The actor's step size (SPEC 4.6): WoLF, or always ``alpha_win`` / ``alpha_lose``."""

    WOLF = 0
    WIN = 1
    LOSE = 2


class ValueFeatures(IntEnum):
    """The critic's features ``xi(b)`` (SPEC 4.5, SPEC 8; docs/learner.md has the vectors)."""

    BELIEF = 0
    BELIEF_CONST = 1
    QUADRATIC = 2
    HAT = 3


class ModelArrays(NamedTuple):
    """The model's arrays as the kernels read them (shapes: see :class:`LearnerArrays`).

    ``O_kT[k, a, z, y] = O_k[k, a, y, z]`` (contiguous over next states),
    ``lstr[j]``, agent ``j``'s stride in the joint state index, and the non-zero entries of
    ``env_T``'s rows (``T_nnz``, ``T_next``, ``T_prob``: :func:`sparse_rows`) exist only here.
    Every array is C-contiguous and writeable, so that one compiled
    specialisation of each kernel serves every model.
    """

    act_table: np.ndarray
    members: np.ndarray
    obs_table: np.ndarray
    n_actions: np.ndarray
    strides: np.ndarray
    Q: np.ndarray
    env_T: np.ndarray
    env_O: np.ndarray
    reward: np.ndarray
    O_k: np.ndarray
    n_local: np.ndarray
    local_T: np.ndarray
    state_table: np.ndarray
    exc_states: np.ndarray
    exc_T: np.ndarray
    O_kT: np.ndarray
    lstr: np.ndarray
    T_nnz: np.ndarray
    T_next: np.ndarray
    T_prob: np.ndarray


def sparse_rows(T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The non-zero entries of each row ``T[a, s, :]``, next states in increasing order.

    Returns ``nnz (A, S)``, ``next (A, S, width)`` and ``prob (A, S, width)`` with
    ``T[a, s, next[a, s, e]] == prob[a, s, e]`` for ``e < nnz[a, s]`` (padding: state 0,
    probability 0). A loop over them visits exactly the ``y`` with ``T[a, s, y] != 0`` of a
    loop over all ``y``, in the same order, so it computes the same sums.
    """
    nonzero = T != 0.0
    nnz = nonzero.sum(axis=2).astype(np.int64)
    width = max(1, int(nnz.max(initial=0)))
    nxt = np.zeros(T.shape[:2] + (width,), dtype=np.int64)
    prob = np.zeros(T.shape[:2] + (width,), dtype=np.float64)
    a_idx, s_idx, y_idx = np.nonzero(nonzero)  # row-major: y increasing within each (a, s)
    start = np.concatenate(([0], np.cumsum(nnz.ravel())[:-1]))
    pos = np.arange(a_idx.size) - np.repeat(start, nnz.ravel())
    nxt[a_idx, s_idx, pos] = y_idx
    prob[a_idx, s_idx, pos] = T[a_idx, s_idx, y_idx]
    return nnz, nxt, prob


class LearnerParams(NamedTuple):
    """The learner's scalar settings (SPEC 4-5), as the kernels read them."""

    gamma: float
    independent: bool
    estimate: Estimate
    reward_beliefs: bool
    actor: Actor
    step_rule: StepRule
    decaying: bool
    const_feature: bool
    beta: float
    alpha_win: float
    alpha_lose: float
    schedule_scale: float
    schedule_power: float
    # appended with defaults, so that a caller that does not know them keeps SPEC's ``xi(b) = b``
    value_features: ValueFeatures = ValueFeatures.BELIEF
    hat_knots: int = 5
    n_extra: int = 0
    entropy_bonus: float = 0.0


def _kernel_array(x: np.ndarray, dtype: type) -> np.ndarray:
    """``x`` as a C-contiguous, writeable array of ``dtype`` (a copy if it is read-only)."""
    out = np.ascontiguousarray(x, dtype=dtype)
    return out if out.flags.writeable else out.copy()


@dataclass(frozen=True, eq=False)
class LearnerArrays:
    """A model and a config as arrays (``n`` agents, ``S`` joint states, ``A`` joint actions).

    Attributes
    ----------
    n_actions, n_observations : (n,) int64
    strides : (n,) int64
        ``joint_index(a^1..a^n) = strides @ (a^1..a^n)`` (from :mod:`decpomdp.models.joint`).
    act_table : (A, n) int64
        Components of every joint action.
    members : (n, max_k |A^k|, A / |A^k|) int64
        ``members[k, c, :A // |A^k|]``: the joint actions whose component ``k`` is
        ``c``, in order (zero padded where agents have different action counts).
    obs_table : (Z, n) int64
        Components of every joint observation.
    gamma : float
        The discount the learner uses.
    Q : (S, A) float64
        ``Q*`` of the underlying MMDP at ``gamma``.
    theta0 : (S, A) float64
        Initial ``theta``: ``Q*/tau`` (optimistic) or zeros.
    b0 : (S,) float64
    env_T : (A, S, S) float64
        Flat transition model (the environment and joint tracking).
    env_O : (A, S, Z) float64
        Flat joint observation model.
    reward : (A, S, S, Zr) float64
        Realized reward of ``(a, s, y, z)``; ``Zr = 1`` (index 0) when it does not
        depend on the observation.
    O_k : (n, A, S, Zmax) float64
        Agent ``k``'s marginal of the joint observation model, zero padded.
    independent : bool
        Independent ("vector of beliefs") tracking, else joint tracking.
    n_local : (n,) int64, local_T : (n, Amax, Xmax, Xmax) float64
        Local models (independent tracking; zero padded).
    state_table : (S, n) int64
        Components of every joint state (independent tracking).
    b0_marginals : (n, Xmax) float64
    exc_states : (E,) int64, exc_T : (E, A, S) float64
        Transition rows that replace the product (the grid's reset).
    estimate : Estimate, actor : Actor, step_rule : StepRule
        The discrete options (IntEnum codes, equal to the ints 0, 1, 2).
    reward_beliefs, decaying, const_feature : bool
    beta, alpha_win, alpha_lose, schedule_scale, schedule_power : float
    n_features : int
        ``F``, the length of ``xi(b)``: ``S``, ``S + 1`` (``belief+const``) or ``S`` plus the
        quadratic or hat features (``value_features``; docs/learner.md).
    value_features : ValueFeatures
        The critic's features.
    hat_knots : int
        ``G``, the knots of the hat features.
    entropy_bonus : float
        ``eta``: the TD error sees ``r_t + eta H(pi_k(b_t, .))`` (0: SPEC's ``r_t``).
    """

    n_actions: np.ndarray
    n_observations: np.ndarray
    strides: np.ndarray
    act_table: np.ndarray
    members: np.ndarray
    obs_table: np.ndarray
    gamma: float
    Q: np.ndarray
    theta0: np.ndarray
    b0: np.ndarray
    env_T: np.ndarray
    env_O: np.ndarray
    reward: np.ndarray
    O_k: np.ndarray
    independent: bool
    n_local: np.ndarray
    local_T: np.ndarray
    state_table: np.ndarray
    b0_marginals: np.ndarray
    exc_states: np.ndarray
    exc_T: np.ndarray
    estimate: Estimate
    actor: Actor
    step_rule: StepRule
    reward_beliefs: bool
    decaying: bool
    const_feature: bool
    beta: float
    alpha_win: float
    alpha_lose: float
    schedule_scale: float
    schedule_power: float
    n_features: int
    value_features: ValueFeatures = ValueFeatures.BELIEF
    hat_knots: int = 5
    entropy_bonus: float = 0.0

    @property
    def n_agents(self) -> int:
        return int(len(self.n_actions))

    @property
    def n_states(self) -> int:
        return int(self.Q.shape[0])

    @property
    def n_joint_actions(self) -> int:
        return int(self.Q.shape[1])

    @property
    def draws_per_step(self) -> int:
        """Uniforms per step: one per agent (its action), one for ``s'``, one for ``z``."""
        return self.n_agents + 2

    def model_arrays(self) -> ModelArrays:
        """The kernels' :class:`ModelArrays` (every array C-contiguous and writeable)."""
        n_local = self.n_local
        lstr = np.array(
            [int(np.prod(n_local[j + 1 :], dtype=np.int64)) for j in range(len(n_local))],
            dtype=np.int64,
        )
        i8, f8 = np.int64, np.float64
        T_nnz, T_next, T_prob = sparse_rows(self.env_T)
        return ModelArrays(
            act_table=_kernel_array(self.act_table, i8),
            members=_kernel_array(self.members, i8),
            obs_table=_kernel_array(self.obs_table, i8),
            n_actions=_kernel_array(self.n_actions, i8),
            strides=_kernel_array(self.strides, i8),
            Q=_kernel_array(self.Q, f8),
            env_T=_kernel_array(self.env_T, f8),
            env_O=_kernel_array(self.env_O, f8),
            reward=_kernel_array(self.reward, f8),
            O_k=_kernel_array(self.O_k, f8),
            n_local=_kernel_array(n_local, i8),
            local_T=_kernel_array(self.local_T, f8),
            state_table=_kernel_array(self.state_table, i8),
            exc_states=_kernel_array(self.exc_states, i8),
            exc_T=_kernel_array(self.exc_T, f8),
            O_kT=np.ascontiguousarray(self.O_k.transpose(0, 1, 3, 2), dtype=f8),
            lstr=lstr,
            T_nnz=T_nnz,
            T_next=T_next,
            T_prob=T_prob,
        )

    def params(self) -> LearnerParams:
        """The kernels' :class:`LearnerParams`."""
        return LearnerParams(
            gamma=float(self.gamma),
            independent=bool(self.independent),
            estimate=Estimate(self.estimate),
            reward_beliefs=bool(self.reward_beliefs),
            actor=Actor(self.actor),
            step_rule=StepRule(self.step_rule),
            decaying=bool(self.decaying),
            const_feature=bool(self.const_feature),
            beta=float(self.beta),
            alpha_win=float(self.alpha_win),
            alpha_lose=float(self.alpha_lose),
            schedule_scale=float(self.schedule_scale),
            schedule_power=float(self.schedule_power),
            value_features=ValueFeatures(self.value_features),
            hat_knots=int(self.hat_knots),
            n_extra=int(self.n_features - self.n_states - self.const_feature),
            entropy_bonus=float(self.entropy_bonus),
        )


class TrialArrays(NamedTuple):
    """The state of ``K`` learning trials, updated in place by ``learn_block``.

    ``state (K,)`` int64 environment states; ``theta``, ``tbar`` (theta_bar),
    ``w (K, n, S, A)``; ``v (K, n, F)``; ``b (K, n, S)`` beliefs;
    ``marg (K, n, n, Xmax)`` independent marginals; the lazy actor's ``last``,
    ``cl``, ``dl (K, n, S)`` and ``cacc``, ``dacc (K, n)``; counters ``wins``,
    ``losses``, ``impossible (K, n)`` int64; ``status (K, 3)`` int64 (``step,
    agent, code`` of a non-finite quantity, ``step = -1`` while healthy);
    ``nonfinite (K,)`` bool.
    """

    state: np.ndarray
    theta: np.ndarray
    tbar: np.ndarray
    last: np.ndarray
    cl: np.ndarray
    dl: np.ndarray
    cacc: np.ndarray
    dacc: np.ndarray
    v: np.ndarray
    w: np.ndarray
    b: np.ndarray
    marg: np.ndarray
    wins: np.ndarray
    losses: np.ndarray
    impossible: np.ndarray
    status: np.ndarray
    nonfinite: np.ndarray


# -- the factored learner (SPEC 9) ---------------------------------------------------


class RobotObservation(IntEnum):
    """A robot's observation of its new state (SPEC 3): the codes of ``problems.robot_grid``."""

    NULL = 0
    GOAL = 1
    CRASH = 2


class FactoredModel(NamedTuple):
    """A factored model as the factored kernels read it (``n`` robots, ``X`` local states,
    ``A`` actions, ``M`` candidate slots).

    ``P``, ``Rl (n, A, X, X)`` local transitions and rewards ``[a, x, y]``; ``P_mix (n, X, X)``
    the prediction under the uniform estimate; ``cells (n, X)`` the global cell of each local
    state; ``goals (n,)``; ``b0 (n, X)`` start marginals; ``cand (n, M)`` the candidates
    ``C_k`` (``-1`` pads) and ``n_cand (n,)``; ``match``, ``inv (n, M, X)`` a candidate's local
    state in the cell of ``k``'s and back (``-1``: none); ``reach_bits (n, X)`` int64 bit sets
    of the local states one move can reach; ``Q (n, X, A)`` single-agent ``Q*``;
    ``collision`` the pairwise reward of two robots in one cell; ``n_cells`` the map's cells.
    (:class:`decpomdp.learning.factored.arrays.FactoredArrays` documents them at length.)
    """

    P: np.ndarray
    P_mix: np.ndarray
    Rl: np.ndarray
    cells: np.ndarray
    goals: np.ndarray
    b0: np.ndarray
    cand: np.ndarray
    n_cand: np.ndarray
    match: np.ndarray
    inv: np.ndarray
    reach_bits: np.ndarray
    Q: np.ndarray
    collision: float
    n_cells: int


class FactoredParams(NamedTuple):
    """The factored learner's scalar settings (SPEC 9), as its kernels read them.

    ``estimate`` is :attr:`Estimate.OPTIMISTIC` or :attr:`Estimate.UNIFORM` (the factored
    learner has no paper-literal estimate); ``interactions``: pairwise terms ``theta_kj``;
    ``own_reward``: each agent's TD error sees its own signal ``r_k + pair_share Σ_j r_kj``,
    not the shared reward (``pair_share``: 1/2, its share; 1, its difference reward).
    """

    gamma: float
    beta: float
    alpha_win: float
    alpha_lose: float
    estimate: Estimate
    step_rule: StepRule
    interactions: bool
    own_reward: bool
    pair_share: float


class FactoredTrialArrays(NamedTuple):
    """The state of ``K`` factored learning trials, updated in place by their ``learn_block``.

    ``x (K, n)`` int64 local states; ``marg (K, n, M + 1, X)`` each agent's marginals (slot 0
    its own, slot ``1 + m`` candidate ``m``); ``theta_loc``, ``bar_loc`` (theta_bar),
    ``w_loc (K, n, X, A)`` and ``theta_pair``, ``bar_pair``, ``w_pair (K, n, M, X, X, A)``;
    ``v_loc (K, n, X)``, ``v_pair (K, n, M, X, X)``; the lazy actor's ``last`` (int64),
    ``cl``, ``dl (K, n, M)`` and ``cacc``, ``dacc (K, n)``; counters ``wins``, ``losses``,
    ``impossible (K, n)`` int64; ``status (K, 3)`` int64 (``step, agent, code`` of a
    non-finite quantity, ``step = -1`` while healthy).
    """

    x: np.ndarray
    marg: np.ndarray
    theta_loc: np.ndarray
    theta_pair: np.ndarray
    bar_loc: np.ndarray
    bar_pair: np.ndarray
    w_loc: np.ndarray
    w_pair: np.ndarray
    v_loc: np.ndarray
    v_pair: np.ndarray
    last: np.ndarray
    cl: np.ndarray
    dl: np.ndarray
    cacc: np.ndarray
    dacc: np.ndarray
    wins: np.ndarray
    losses: np.ndarray
    impossible: np.ndarray
    status: np.ndarray
