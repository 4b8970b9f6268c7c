"""A factored model and a config as the arrays both engines read (SPEC 9)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from decpomdp._kernels.inputs import Estimate, FactoredModel, FactoredParams, StepRule
from decpomdp.errors import ConfigError
from decpomdp.learning.arrays import ESTIMATES, RULES
from decpomdp.learning.factored.config import FactoredConfig

__all__ = ["FactoredArrays", "prepare_factored", "check_model"]


@dataclass(frozen=True, eq=False)
class FactoredArrays:
    """A factored model and a config as arrays (``n`` robots, ``X`` local states, ``M`` slots).

    Attributes
    ----------
    P, Rl : (n, A, X, X) local transitions and local rewards ``[a, x, y]``.
    cells : (n, X) global cell of each local state.
    goals : (n,).
    b0 : (n, X) start marginals.
    collision : float, the pairwise reward of two robots in one cell.
    n_cells : int, cells of the map.
    cand : (n, M) candidates ``C_k`` (``-1`` pads).
    n_cand : (n,).
    match : (n, M, X) ``match[k, m, y]``: candidate ``cand[k, m]``'s local state in the cell of
        ``k``'s ``y`` (``-1``: none).
    inv : (n, M, X) the reverse map.
    reach : (n, X, X) 1 where one move of some action can lead from ``x`` to ``y``.
    reach_bits : (n, X) int64, the same as bit sets (bit ``y`` of ``reach_bits[j, x]``).
    P_mix : (n, X, X) ``Σ_c P^j[c] / A``, the prediction under the uniform estimate.
    Q : (n, X, A) single-agent ``Q*``.
    theta_loc0 : (n, X, A).
    theta_pair0 : (n, M, X, X, A).
    gamma, beta, alpha_win, alpha_lose : float.
    estimate : Estimate (``OPTIMISTIC`` or ``UNIFORM``).
    step_rule : StepRule.
    interactions : bool, pairwise terms.
    own_reward : bool, each agent's TD error sees its own signal, not the shared reward.
    pair_share : float, the part of each pairwise term ``r_kj`` in robot ``k``'s own signal:
        ``1/2`` (its share, summing to ``r``) or ``1`` (its difference reward ``r - r_{-k}``).
    """

    P: np.ndarray
    Rl: np.ndarray
    cells: np.ndarray
    goals: np.ndarray
    b0: np.ndarray
    collision: float
    n_cells: int
    cand: np.ndarray
    n_cand: np.ndarray
    match: np.ndarray
    inv: np.ndarray
    reach: np.ndarray
    reach_bits: np.ndarray
    P_mix: np.ndarray
    Q: np.ndarray
    theta_loc0: np.ndarray
    theta_pair0: np.ndarray
    gamma: float
    beta: float
    alpha_win: float
    alpha_lose: float
    estimate: Estimate
    step_rule: StepRule
    interactions: bool
    own_reward: bool
    pair_share: float = 0.5

    @property
    def n_agents(self) -> int:
        return int(self.P.shape[0])

    @property
    def n_local(self) -> int:
        return int(self.P.shape[2])

    @property
    def n_act(self) -> int:
        return int(self.P.shape[1])

    @property
    def slots(self) -> int:
        return int(self.cand.shape[1])

    @property
    def draws_per_step(self) -> int:
        """``2n``: one uniform per agent's action, then one per robot's move."""
        return 2 * self.n_agents

    def model_arrays(self) -> FactoredModel:
        """The kernels' :class:`~decpomdp._kernels.inputs.FactoredModel` (no copies)."""
        return FactoredModel(
            P=self.P, P_mix=self.P_mix, Rl=self.Rl, cells=self.cells, goals=self.goals,
            b0=self.b0, cand=self.cand, n_cand=self.n_cand, match=self.match, inv=self.inv,
            reach_bits=self.reach_bits, Q=self.Q, collision=float(self.collision),
            n_cells=int(self.n_cells),
        )

    def params(self) -> FactoredParams:
        """The kernels' :class:`~decpomdp._kernels.inputs.FactoredParams`."""
        return FactoredParams(
            gamma=float(self.gamma), beta=float(self.beta), alpha_win=float(self.alpha_win),
            alpha_lose=float(self.alpha_lose), estimate=Estimate(self.estimate),
            step_rule=StepRule(self.step_rule), interactions=bool(self.interactions),
            own_reward=bool(self.own_reward), pair_share=float(self.pair_share),
        )


def check_model(model) -> None:
    if not all(hasattr(model, a) for a in ("cells", "local_R", "neighbours", "single_agent_Q")):
        raise ConfigError(
            f"the factored learner needs a model of local and pairwise pieces (robot-grid); "
            f"{getattr(model, 'name', model)!r} is not one (use the joint learner)"
        )


def prepare_factored(model, config: FactoredConfig) -> FactoredArrays:
    """Precompute the arrays both engines read from a :class:`RobotGrid` and a config."""
    check_model(model)
    gamma = model.discount if config.discount is None else float(config.discount)
    if not 0.0 <= gamma < 1.0:
        raise ConfigError(
            f"discount: the factored learner needs a discount in [0, 1) for Q*_k, "
            f"{model.name!r} has {model.discount}; pass FactoredConfig(discount=0.95)"
        )
    n = model.n_agents
    P = np.ascontiguousarray(model.local_T, dtype=np.float64)
    A, X = P.shape[1], P.shape[2]
    cells = np.ascontiguousarray(model.cells, dtype=np.int64)
    M = max(1, max(len(nb) for nb in model.neighbours))
    cand = np.full((n, M), -1, dtype=np.int64)
    match = np.full((n, M, X), -1, dtype=np.int64)
    inv = np.full((n, M, X), -1, dtype=np.int64)
    for k, nb in enumerate(model.neighbours):
        for m, j in enumerate(nb):
            cand[k, m] = j
            for y in range(X):
                same = np.flatnonzero(cells[j] == cells[k, y])
                if len(same):
                    match[k, m, y] = same[0]
                    inv[k, m, same[0]] = y
    Q = np.stack([model.single_agent_Q(k, gamma) for k in range(n)])  # (n, X, A)
    loc0 = Q / config.tau if config.init == "optimistic" else np.zeros_like(Q)
    pair0 = np.zeros((n, M, X, X, A))
    if config.init == "optimistic" and config.pair_init == "reward" and config.interactions:
        for k in range(n):
            for m in range(len(model.neighbours[k])):
                j = int(cand[k, m])
                greedy = Q[j].argmax(axis=1)  # the other's single-agent policy
                Pj = P[j][greedy, np.arange(X)]  # (X', Y') its move from each x'
                meet = model.collision_reward * (cells[k][:, None] == cells[j][None, :])  # (Y, Y')
                # E[r_kj(y, y')] = Σ_y P^k[c, x, y] Σ_y' P^j[π_j(x'), x', y'] r_kj(y, y')
                pair0[k, m] = np.einsum("cxy,yv,wv->xwc", P[k], meet, Pj) / config.tau
    reach = (P > 0.0).any(axis=1).astype(np.float64)  # (n, X, Y)
    return FactoredArrays(
        P=P,
        Rl=np.ascontiguousarray(model.local_R, dtype=np.float64),
        cells=cells,
        goals=np.ascontiguousarray(model.goals, dtype=np.int64),
        b0=np.ascontiguousarray(model.b0_marginals, dtype=np.float64),
        collision=float(model.collision_reward),
        n_cells=int(model.n_cells),
        cand=cand,
        n_cand=np.array([len(nb) for nb in model.neighbours], dtype=np.int64),
        match=match,
        inv=inv,
        reach=np.ascontiguousarray(reach),
        reach_bits=(reach.astype(np.int64) << np.arange(X, dtype=np.int64)).sum(axis=2),
        P_mix=np.ascontiguousarray(P.sum(axis=1) / A),
        Q=np.ascontiguousarray(Q),
        theta_loc0=np.ascontiguousarray(loc0),
        theta_pair0=np.ascontiguousarray(pair0),
        gamma=gamma,
        beta=float(config.beta),
        alpha_win=float(config.alpha_win),
        alpha_lose=float(config.alpha_lose),
        estimate=ESTIMATES[config.action_estimate],  # the joint learner's codes
        step_rule=RULES[config.step_rule],
        interactions=bool(config.interactions),
        own_reward=config.reward_signal != "shared",
        pair_share=1.0 if config.reward_signal == "difference" else 0.5,
    )
