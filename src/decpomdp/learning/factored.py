"""The factored learner (SPEC 9): locality of interaction, each agent's cost independent of ``n``.

F. S. Melo, "Exploiting locality of interactions using a policy-gradient
approach in multiagent learning", ECAI 2008, sections 3.2 and 5 (issue 12).
For TI models whose reward is a sum of local terms ``r_k(x^k, a^k, y^k)`` and
pairwise terms ``r_kj(y^k, y^j)`` (:class:`~decpomdp.problems.RobotGrid`).
Agent ``k`` keeps its own marginal ``b^k`` and the marginals ``b^j`` of the
robots it may ever meet, its candidates ``C_k`` (robots whose tiles share a
cell with its own: at most 5, whatever ``n``; the others can enter neither its
observation nor its reward, so it never tracks them). At each step ``t``:

1. ``N_k(b) = {j in C_k : reach(b^k) ∩ reach(b^j) ≠ ∅}`` (the robots whose marginals can
   meet ``k``'s within the next step; ``reach(b)``: the cells one move can lead to
   from ``supp b``); ``u_k(c) = Σ_x b^k(x) θ_k[x, c] + Σ_{j ∈ N_k} Σ_{x, x'} b^k(x)
   b^j(x') θ_kj[x, x', c]``; ``π_k(b, .) = softmax(u_k)``; sample ``a^k_t``        (SPEC 9)
2. the environment moves each robot with its local model and returns the shared
   reward ``r_t = Σ_k r_k + Σ_{k<j} r_kj`` and each robot its own observation
3. belief update (SPEC 5, independent tracking): predict ``b^k`` with ``P^k[a^k_t]``
   and each candidate with ``P^j[a_hat^j]``, ``a_hat^j = argmax_c Σ_x b^j(x) Q*_j[x, c]``
   (the others act optimally for their own single-agent MDP; option: uniform), apply
   the observation to their product and project back onto the marginals, in closed
   form (:func:`observe`): ``O(|C_k| · 9)`` work, never a joint state
4. compatible features ``φ = ∂ log π_k(b, a^k_t) / ∂θ``: ``b^k ⊗ (e_a - π)`` for ``θ_k``,
   ``b^k ⊗ b^j ⊗ (e_a - π)`` for ``θ_kj``, ``j ∈ N_k(b)``, 0 for the other pairs  (eq. 7)
5. critic on ``ξ(b) = (b^k, b^k ⊗ b^j for j ∈ N_k(b))``: ``δ = r_t + γ ξ(b')·v - ξ(b)·v``;
   ``v += β δ ξ(b)``; ``w += β (δ - φ·w) φ``                                       (3.4)
6. WoLF: ``A_hat(b, c) = φ_c · w = ω(c) - Σ_c' π(c') ω(c')`` with ``ω`` the scores of
   ``w``; winning iff ``Σ_c (π - π_bar)(c) A_hat(b, c) > 0``                          (3.3)
7. ``θ += α w`` (natural gradient); ``θ_bar += (θ - θ_bar) / (t + 1)``

Initialisation: ``θ_k = Q*_k / τ`` from robot ``k``'s single-agent MDP on its local
rewards ("a fully observable, single agent model", the abstract); ``θ_kj[x, x', c] =
E[r_kj(y, y')] / τ`` for ``y ~ P^k[c, x]``, ``y' ~ P^j[π*_j(x'), x']`` (the expected
interaction reward of ``c`` against the other's single-agent policy), or 0
(``pair_init="zero"``); ``v = w = 0``; marginals at ``b0``.

Per agent and step the work is ``O(|C_k| · 9^2 · 4)`` for tracking and the
parameters of the candidates, independent of ``n``.

Randomness (as the joint learner's, docs/learner.md): trial ``i`` has
``SeedSequence(seed, spawn_key=(i,))``, child 0 learns, child 1 tests. A
stream gives ``n`` uniforms for the start (each robot's start from its ``b0``
marginal), then ``2n`` per step: the agents' actions in agent order, then each
robot's next local state (observations are deterministic). Both engines read
the same uniforms.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from decpomdp._kernels.inputs import (
    Estimate,
    FactoredModel,
    FactoredParams,
    FactoredTrialArrays,
    RobotObservation,
    StepRule,
)
from decpomdp._version import __version__
from decpomdp.beliefs import belief_combination, sequential_sum
from decpomdp.errors import ConfigError
from decpomdp.learning.config import (
    SWEEP_NOTE,
    check_choices,
    check_selection,
    selection_budget,
    selection_field,
    selection_seed,
)
from decpomdp.learning.learner import block_steps, raise_first_failure, trial_streams
from decpomdp.learning.result import NonFiniteError
from decpomdp.statistics import Summary

__all__ = [
    "FactoredConfig",
    "FactoredArrays",
    "FactoredResult",
    "prepare_factored",
    "learn_factored",
    "evaluate_factored",
    "run_scores",
    "neighbour_mask",
    "scores",
    "predict",
    "observe",
    "new_trial",
    "learning_step",
    "upper_bound",
]

# the joint learner's codes (decpomdp.learning.arrays), of which the factored learner has a subset
_ESTIMATES = {"optimistic": Estimate.OPTIMISTIC, "uniform": Estimate.UNIFORM}
_RULES = {"wolf": StepRule.WOLF, "win": StepRule.WIN, "lose": StepRule.LOSE}


@dataclass(frozen=True)
class FactoredConfig:
    """Options of the factored learner (SPEC 9); step sizes as :class:`LearnerConfig`'s."""

    beta: float = field(default=0.05, metadata={"doc": "critic step size beta; " + SWEEP_NOTE})
    alpha_win: float = field(default=0.001, metadata={"doc": "actor step when winning"})
    alpha_lose: float = field(default=0.002, metadata={"doc": "actor step when losing"})
    tau: float = field(default=1.0, metadata={"doc": "temperature: theta_k = Q*_k / tau"})
    init: Literal["optimistic", "zero"] = field(
        default="optimistic",
        metadata={"doc": "initial theta: single-agent Q*/tau and interaction rewards, or 0"},
    )
    interactions: bool = field(
        default=True,
        metadata={"doc": "pairwise terms theta_kj (False: independent learners)"},
    )
    pair_init: Literal["reward", "zero"] = field(
        default="reward",
        metadata={"doc": "initial theta_kj: expected interaction reward / tau, or 0"},
    )
    action_estimate: Literal["optimistic", "uniform"] = field(
        default="optimistic",
        metadata={"doc": "others' actions in tracking: their single-agent greedy, or uniform"},
    )
    step_rule: Literal["wolf", "win", "lose"] = field(
        default="wolf", metadata={"doc": "WoLF step size, or always alpha_win / alpha_lose"}
    )
    reward_signal: Literal["shared", "own", "difference"] = field(
        default="shared",
        metadata={"doc": "reward in each agent's TD error: the shared team reward (the paper), "
                  "its own share r_k + 1/2 Σ_j r_kj, or its difference reward "
                  "r - r_{-k} = r_k + Σ_j r_kj (beyond the paper)"},
    )
    candidates: int = selection_field("candidates")
    selection_runs: int = selection_field("selection_runs")
    selection_steps: int = selection_field("selection_steps")
    discount: float | None = field(
        default=None, metadata={"doc": "discount gamma in [0, 1) (default: the model's)"}
    )

    def __post_init__(self) -> None:
        for name in ("beta", "alpha_win", "alpha_lose", "tau"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and value > 0
            ):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        if not self.alpha_lose > self.alpha_win:
            raise ConfigError(
                f"alpha_lose ({self.alpha_lose}) must be greater than alpha_win ({self.alpha_win})"
            )
        check_choices(self)
        if not isinstance(self.interactions, bool):
            raise ConfigError(f"interactions must be True or False, got {self.interactions!r}")
        if self.discount is not None and not 0.0 <= float(self.discount) < 1.0:
            raise ConfigError(f"discount must lie in [0, 1), got {self.discount!r}")
        check_selection(self)

    def replace(self, **changes) -> FactoredConfig:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as a plain dict (JSON-ready)."""
        return dataclasses.asdict(self)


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


def _check_model(model) -> None:
    if not all(hasattr(model, a) for a in ("cells", "local_R", "neighbours", "single_agent_Q")):
        raise ConfigError(
            f"the factored learner needs a model of local and pairwise pieces (robot-grid); "
            f"{getattr(model, 'name', model)!r} is not one (use the joint learner)"
        )


def prepare_factored(model, config: FactoredConfig) -> FactoredArrays:
    """Precompute the arrays both engines read from a :class:`RobotGrid` and a config."""
    _check_model(model)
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
        estimate=_ESTIMATES[config.action_estimate],
        step_rule=_RULES[config.step_rule],
        interactions=bool(config.interactions),
        own_reward=config.reward_signal != "shared",
        pair_share=1.0 if config.reward_signal == "difference" else 0.5,
    )


# -- the reference engine: one trial, one step at a time ----------------------------


@dataclass
class FactoredAgent:
    """What agent ``k`` keeps: marginals (slot 0 its own, slot ``1 + m`` candidate ``m``),
    local and pairwise parameters, critic weights and counters."""

    marg: np.ndarray  # (M + 1, X)
    theta_loc: np.ndarray  # (X, A)
    theta_pair: np.ndarray  # (M, X, X, A)
    bar_loc: np.ndarray
    bar_pair: np.ndarray
    w_loc: np.ndarray
    w_pair: np.ndarray
    v_loc: np.ndarray  # (X,)
    v_pair: np.ndarray  # (M, X, X)
    wins: int = 0
    losses: int = 0
    impossible: int = 0


@dataclass
class FactoredTrial:
    """One trial: each robot's local state and every agent's state."""

    x: np.ndarray  # (n,)
    agents: list[FactoredAgent]
    t: int = 0
    rewards: list[float] = field(default_factory=list)


def start_marginals(fa: FactoredArrays, k: int) -> np.ndarray:
    """Agent ``k``'s marginals at ``b0``: its own, then its candidates' (zeros in unused slots)."""
    marg = np.zeros((fa.slots + 1, fa.n_local))
    marg[0] = fa.b0[k]
    for m in range(fa.n_cand[k]):
        marg[1 + m] = fa.b0[fa.cand[k, m]]
    return marg


def new_trial(fa: FactoredArrays, u_start: np.ndarray) -> FactoredTrial:
    """A trial at its initialisation; ``u_start`` (n,) draws each robot's start from ``b0``."""
    agents = []
    for k in range(fa.n_agents):
        M, X, A = fa.slots, fa.n_local, fa.n_act
        agents.append(FactoredAgent(
            marg=start_marginals(fa, k),
            theta_loc=fa.theta_loc0[k].copy(), theta_pair=fa.theta_pair0[k].copy(),
            bar_loc=fa.theta_loc0[k].copy(), bar_pair=fa.theta_pair0[k].copy(),
            w_loc=np.zeros((X, A)), w_pair=np.zeros((M, X, X, A)),
            v_loc=np.zeros(X), v_pair=np.zeros((M, X, X)),
        ))
    x = np.array([_sample(fa.b0[k], u_start[k]) for k in range(fa.n_agents)], dtype=np.int64)
    return FactoredTrial(x=x, agents=agents)


def _sample(p: np.ndarray, u: float) -> int:
    i = int(np.searchsorted(np.cumsum(p), u, side="right"))
    if i >= len(p):
        i = int(np.flatnonzero(p > 0.0)[-1])
    return i


def neighbour_mask(fa: FactoredArrays, k: int, marg: np.ndarray) -> np.ndarray:
    """``N_k(b)`` as a mask over the candidate slots (SPEC 9): reach sets that share a cell.

    ``reach(b^j)`` = local states one move (any action) can lead to from ``supp b^j``.
    All False without interaction terms.
    """
    mask = np.zeros(fa.slots, dtype=bool)
    if not fa.interactions:
        return mask
    mine = fa.reach[k][marg[0] > 0.0].any(axis=0)  # (X,) k's reachable local states
    for m in range(fa.n_cand[k]):
        j = fa.cand[k, m]
        theirs = fa.reach[j][marg[1 + m] > 0.0].any(axis=0)
        where = fa.match[k, m]
        both = mine & (where >= 0)
        mask[m] = bool(theirs[where[both]].any())
    return mask


def scores(
    fa: FactoredArrays, marg: np.ndarray, loc: np.ndarray, pair: np.ndarray, mask: np.ndarray
) -> np.ndarray:
    """``Σ_x b^k(x) loc[x, c] + Σ_{m ∈ N} Σ_{x, x'} b^k(x) b^m(x') pair[m, x, x', c]`` (A,).

    With ``θ`` the policy's scores ``u_k`` (SPEC 9), with ``w`` the ``ω`` of A_hat.
    """
    out = belief_combination(marg[0], loc)
    for m in np.flatnonzero(mask):
        out = out + np.einsum("x,y,xyc->c", marg[0], marg[1 + m], pair[m])
    return out


def softmax(u: np.ndarray) -> np.ndarray:
    """``exp(u - max u) / Σ``."""
    e = np.exp(u - u.max())
    return e / e.sum()


def value(fa: FactoredArrays, marg: np.ndarray, v_loc: np.ndarray, v_pair: np.ndarray,
          mask: np.ndarray) -> float:
    """``ξ(b) · v = Σ_x b^k(x) v_loc[x] + Σ_{m ∈ N} b^k · v_pair[m] · b^m`` (the critic)."""
    out = float(marg[0] @ v_loc)
    for m in np.flatnonzero(mask):
        out += float(marg[0] @ v_pair[m] @ marg[1 + m])
    return out


def other_action(fa: FactoredArrays, j: int, b: np.ndarray) -> int:
    """``a_hat^j = argmax_c Σ_x b^j(x) Q*_j[x, c]`` (first on ties), the optimistic estimate."""
    return int(np.argmax(belief_combination(b, fa.Q[j])))


def predict(fa: FactoredArrays, k: int, marg: np.ndarray, own: int) -> np.ndarray:
    """Predict every marginal one step: ``b^k P^k[a^k]``, ``b^j P^j[a_hat^j]`` (SPEC 5)."""
    pred = np.zeros_like(marg)
    pred[0] = belief_combination(marg[0], fa.P[k, own])
    for m in range(fa.n_cand[k]):
        j = fa.cand[k, m]
        if fa.estimate == Estimate.OPTIMISTIC:
            pred[1 + m] = belief_combination(marg[1 + m], fa.P[j, other_action(fa, j, marg[1 + m])])
        else:  # uniform: the mixture over the other's actions
            pred[1 + m] = belief_combination(marg[1 + m], fa.P_mix[j])
    return pred


def observe(fa: FactoredArrays, k: int, pred: np.ndarray, z: int) -> tuple[np.ndarray, bool]:
    """Condition the product of the predicted marginals on ``z^k`` and project back (SPEC 5).

    With ``q_m(y)`` = candidate ``m``'s probability of being in the cell of ``k``'s ``y`` and
    ``E_{-m}(y) = Π_{i ≠ m} (1 - q_i(y))`` (no one but ``m`` there):

    - ``Null``/``Goal``: likelihood ``g(y) Π_i 1[y^i not in y's cell]``, ``g`` = the goal test;
      ``b'^k(y) ∝ p^k(y) g(y) E(y)``, ``b'^m(y') ∝ p^m(y') (Σ_y p^k g E_{-m} - [p^k g E_{-m}](y*))``
    - ``Crash``: likelihood ``1 - Π_i (1 - 1[same cell])``; ``b'^k(y) ∝ p^k(y) (1 - E(y))``,
      ``b'^m(y') ∝ p^m(y') (Σ_y p^k (1 - E_{-m}) + [p^k E_{-m}](y*))``

    where ``y*`` is ``k``'s local state in the cell of ``m``'s ``y'``. Exactly the marginals
    of the Bayes posterior of the product (tested against brute force). If the
    observation is impossible under the prediction, the prediction is kept.
    """
    nc, X = int(fa.n_cand[k]), fa.n_local
    q = np.zeros((nc, X))
    for m in range(nc):
        hit = fa.match[k, m] >= 0
        q[m, hit] = pred[1 + m, fa.match[k, m, hit]]
    free = 1.0 - q  # (nc, X)
    E = np.prod(free, axis=0) if nc else np.ones(X)
    if z == RobotObservation.CRASH:
        like = 1.0 - E
    else:
        g = ((np.arange(X) == fa.goals[k]) if z == RobotObservation.GOAL
             else (np.arange(X) != fa.goals[k]))
        like = g * E
    own = pred[0] * like
    total = sequential_sum(own)
    if not total > 0.0:
        return pred.copy(), True
    out = pred.copy()
    out[0] = own / total
    for m in range(nc):
        E_m = np.prod(np.delete(free, m, axis=0), axis=0) if nc > 1 else np.ones(X)
        star = fa.inv[k, m]  # (X',) k's local state in the cell of m's y', -1 if none
        at = np.where(star >= 0, star, 0)
        if z == RobotObservation.CRASH:
            base = sequential_sum(pred[0] * (1.0 - E_m))
            extra = np.where(star >= 0, pred[0, at] * E_m[at], 0.0)
            f = pred[1 + m] * (base + extra)
        else:
            h = pred[0] * g * E_m
            f = pred[1 + m] * (sequential_sum(h) - np.where(star >= 0, h[at], 0.0))
        f = np.maximum(f, 0.0)
        s = sequential_sum(f)
        out[1 + m] = f / s if s > 0.0 else pred[1 + m]
    return out, False


def environment(fa: FactoredArrays, x: np.ndarray, a: np.ndarray, u: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """Local moves ``y^k ~ P^k[a^k, x^k]``; observations; ``r = Σ_k r_k + Σ_{k<j} r_kj``.

    Also returns each robot's own signal ``r_k + s Σ_j r_kj`` (``(n,)``) with ``s =
    fa.pair_share``: ``1/2``, its share (the shares sum to ``r``), or ``1``, its difference
    reward ``r - r_{-k}`` (``r_{-k}``: the reward without robot ``k``'s terms, Wolpert and
    Tumer's difference reward with robot ``k`` removed).
    """
    n = fa.n_agents
    y = np.array([_sample(fa.P[k, a[k], x[k]], u[k]) for k in range(n)], dtype=np.int64)
    r = 0.0
    own = np.array([fa.Rl[k, a[k], x[k], y[k]] for k in range(n)])
    for k in range(n):
        r += own[k]
    where = fa.cells[np.arange(n), y]
    count = np.bincount(where, minlength=fa.n_cells)
    for k in range(n):  # each pair once: robot k against the earlier robots in its cell
        r += fa.collision * float(np.sum(where[:k] == where[k]))
    own += fa.pair_share * fa.collision * (count[where] - 1)
    z = np.where(count[where] > 1, RobotObservation.CRASH,
                 np.where(y == fa.goals, RobotObservation.GOAL, RobotObservation.NULL)
                 ).astype(np.int64)
    return y, z, float(r), own


def learning_step(fa: FactoredArrays, trial: FactoredTrial, U: np.ndarray) -> None:
    """One step of every agent (SPEC 9 items 1-7), consuming ``U = (u_1..u_n, u'_1..u'_n)``."""
    n, t = fa.n_agents, trial.t
    # 1. policy (SPEC 9) on each agent's own marginals and its interacting candidates
    masks = [neighbour_mask(fa, k, trial.agents[k].marg) for k in range(n)]
    pis = []
    for k, ag in enumerate(trial.agents):
        u = scores(fa, ag.marg, ag.theta_loc, ag.theta_pair, masks[k])
        if not np.isfinite(u).all():
            raise NonFiniteError("theta", t, k)
        pis.append(softmax(u))
    acts = np.array([_sample(pis[k], U[k]) for k in range(n)], dtype=np.int64)

    # 2. environment: local moves, shared reward, own observations
    y, z, r, shares = environment(fa, trial.x, acts, U[n:])

    for k, ag in enumerate(trial.agents):
        pi, mask, c = pis[k], masks[k], int(acts[k])
        # 3. belief update (SPEC 5): predict, condition on z^k, project
        new, impossible = observe(fa, k, predict(fa, k, ag.marg, c), int(z[k]))
        ag.impossible += int(impossible)
        mask_next = neighbour_mask(fa, k, new)

        # 4. compatible features: phi . w = omega(a) - pi . omega
        d = -pi
        d[c] += 1.0  # e_a - pi
        omega = scores(fa, ag.marg, ag.w_loc, ag.w_pair, mask)
        phi_w = float(omega[c] - pi @ omega)

        # 5. critic (paper 3.4) on xi(b) = (b^k, b^k ⊗ b^j for j in N_k(b))
        r_k = float(shares[k]) if fa.own_reward else r
        delta = (r_k + fa.gamma * value(fa, new, ag.v_loc, ag.v_pair, mask_next)
                 - value(fa, ag.marg, ag.v_loc, ag.v_pair, mask))
        if not np.isfinite(delta):
            raise NonFiniteError("v", t, k)
        if not np.isfinite(phi_w):
            raise NonFiniteError("w", t, k)
        ag.v_loc = ag.v_loc + fa.beta * delta * ag.marg[0]
        kappa = fa.beta * (delta - phi_w)
        ag.w_loc = ag.w_loc + kappa * np.outer(ag.marg[0], d)
        for m in np.flatnonzero(mask):
            outer = np.outer(ag.marg[0], ag.marg[1 + m])
            ag.v_pair[m] = ag.v_pair[m] + fa.beta * delta * outer
            ag.w_pair[m] = ag.w_pair[m] + kappa * outer[:, :, None] * d[None, None, :]

        # 6. WoLF (paper 3.3): A_hat(b, c) = phi_c . w with the updated w
        omega = scores(fa, ag.marg, ag.w_loc, ag.w_pair, mask)
        A_hat = omega - pi @ omega
        pi_bar = softmax(scores(fa, ag.marg, ag.bar_loc, ag.bar_pair, mask))
        win = float(np.sum((pi - pi_bar) * A_hat)) > 0.0
        ag.wins += int(win)
        ag.losses += int(not win)
        if fa.step_rule == StepRule.WOLF:
            alpha = fa.alpha_win if win else fa.alpha_lose
        else:
            alpha = fa.alpha_win if fa.step_rule == StepRule.WIN else fa.alpha_lose

        # 7. actor: natural gradient theta += alpha w; running mean theta_bar
        ag.theta_loc = ag.theta_loc + alpha * ag.w_loc
        ag.theta_pair = ag.theta_pair + alpha * ag.w_pair
        ag.bar_loc = ag.bar_loc + (ag.theta_loc - ag.bar_loc) / (t + 1)
        ag.bar_pair = ag.bar_pair + (ag.theta_pair - ag.bar_pair) / (t + 1)
        ag.marg = new

    trial.x = y
    trial.t += 1
    trial.rewards.append(r)


def test_run(fa: FactoredArrays, theta_loc: np.ndarray, theta_pair: np.ndarray,
             U: np.ndarray) -> float:
    """One test run (SPEC 6) of frozen parameters ``(n, X, A)``, ``(n, M, X, X, A)``.

    ``U``: ``n`` uniforms for the start, then ``2n`` per step. Beliefs start at
    ``b0`` and are still updated; actions are sampled. Returns ``Σ_t gamma^t r_t``.
    """
    n = fa.n_agents
    steps = (len(U) - n) // (2 * n)
    x = np.array([_sample(fa.b0[k], U[k]) for k in range(n)], dtype=np.int64)
    margs = [start_marginals(fa, k) for k in range(n)]
    score, disc = 0.0, 1.0
    for t in range(steps):
        row = U[n + 2 * n * t : n + 2 * n * (t + 1)]
        acts = np.empty(n, dtype=np.int64)
        for k in range(n):
            mask = neighbour_mask(fa, k, margs[k])
            acts[k] = _sample(softmax(scores(fa, margs[k], theta_loc[k], theta_pair[k], mask)),
                              row[k])
        y, z, r, _ = environment(fa, x, acts, row[n:])
        score += disc * r
        disc *= fa.gamma
        for k in range(n):
            margs[k], _ = observe(fa, k, predict(fa, k, margs[k], int(acts[k])), int(z[k]))
        x = y
    return score


# -- results and the driver ------------------------------------------------------------


@dataclass(eq=False)
class FactoredResult:
    """Learned parameters of ``trials`` (``K``) trials of ``n`` agents, and their test scores.

    Attributes
    ----------
    theta_loc, theta_bar_loc, w_loc : (K, n, X, A).
    theta_pair, theta_bar_pair, w_pair : (K, n, M, X, X, A).
    v_loc : (K, n, X).
    v_pair : (K, n, M, X, X).
    scores : (K,) the 50-step (``test_steps``) discounted score of one test run per trial.
    wins, losses, impossible : (K, n) int64.
    rewards : (K, steps) float32 or None (with selection: the chosen candidates' ``n_c``).
    seconds : wall time of learning (and of the selection runs).
    test_seconds : wall time of the test runs.
    selection : with ``candidates > 1``, how each trial's candidate was chosen: ``candidates``,
        ``runs``, ``run_steps``, ``candidate_steps``, ``seed`` of the candidates' streams,
        ``chosen (K,)`` and ``scores (K, candidates)`` (the selection runs' means); else None.
    """

    config: FactoredConfig
    steps: int
    seed: int
    first_trial: int
    trials: int
    engine: str
    model_name: str
    model_hash: str
    discount: float
    test_steps: int
    theta_loc: np.ndarray
    theta_pair: np.ndarray
    theta_bar_loc: np.ndarray
    theta_bar_pair: np.ndarray
    w_loc: np.ndarray
    w_pair: np.ndarray
    v_loc: np.ndarray
    v_pair: np.ndarray
    scores: np.ndarray
    wins: np.ndarray
    losses: np.ndarray
    impossible: np.ndarray
    rewards: np.ndarray | None
    seconds: float
    test_seconds: float
    version: str = __version__
    selection: dict | None = None

    @property
    def n_agents(self) -> int:
        return int(self.theta_loc.shape[1])

    def summary(self) -> Summary:
        """Mean, standard error and 95% CI of the per-trial scores."""
        return Summary.of(self.scores)


def _check_arguments(steps, trials, seed, first_trial, engine, test_steps) -> None:
    for name, v, low in (("steps", steps, 0), ("trials", trials, 1), ("seed", seed, 0),
                         ("first_trial", first_trial, 0), ("test_steps", test_steps, 0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise ConfigError(f"{name} must be an integer >= {low}, got {v!r}")
    if engine not in ("compiled", "reference"):
        raise ConfigError(f"engine must be compiled or reference, got {engine!r}")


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
        (:func:`_learn_selected`).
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
    _check_arguments(steps, trials, seed, first_trial, engine, test_steps)
    fa = prepare_factored(model, config)
    if config.candidates > 1 and steps > 0:
        state, seconds, rewards, selection = _learn_selected(
            fa, config, steps, trials, seed, first_trial, engine, record_rewards)
    else:
        rewards = np.zeros((trials, steps), dtype=np.float32) if record_rewards else None
        state, seconds = _learn_state(fa, steps, trials, seed, first_trial, engine, rewards)
        selection = None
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


def _learn_selected(fa: FactoredArrays, config: FactoredConfig, steps: int, trials: int,
                    seed: int, first_trial: int, engine: str, record_rewards: bool
                    ) -> tuple[dict, float, np.ndarray | None, dict]:
    """Each trial the best of ``K = config.candidates`` learners (issue 23), as the joint
    learner's :func:`decpomdp.evaluation.selection.learn_selected`.

    A trial's budget ``N = steps`` pays for ``K`` learners of ``n_c = floor((N - K M H_s) / K)``
    steps (:func:`~decpomdp.learning.config.selection_budget`) and ``M`` selection runs of
    ``H_s`` steps each. Candidate ``c`` of trial ``i`` is trial ``K i + c`` of
    :func:`~decpomdp.learning.config.selection_seed` ``(seed)``: its learning stream learns,
    its testing stream gives the selection runs; the highest mean wins (the first on ties).
    The trial's own testing stream is left for the reported test run. Returns the chosen
    candidates' state, the seconds of learning and selection, the chosen candidates'
    learning rewards (``record_rewards``) and the selection's record.
    """
    K, M, H = config.candidates, config.selection_runs, config.selection_steps
    each = selection_budget(steps, K, M, H)
    sub = selection_seed(seed)
    pool_rewards = np.zeros((K * trials, each), dtype=np.float32) if record_rewards else None
    state, seconds = _learn_state(fa, each, K * trials, sub, K * first_trial, engine,
                                  pool_rewards)
    tick = time.perf_counter()
    runs = run_scores(fa, state["theta_loc"], state["theta_pair"], sub, K * first_trial, M, H,
                     engine)
    means = runs.mean(axis=1).reshape(trials, K)
    chosen = means.argmax(axis=1)  # the first candidate on ties
    rows = np.arange(trials) * K + chosen
    picked = {a: np.ascontiguousarray(np.asarray(v)[rows]) for a, v in state.items()}
    selection = {"candidates": K, "runs": M, "run_steps": H, "candidate_steps": each,
                 "seed": sub, "chosen": chosen.tolist(), "scores": means.tolist()}
    rewards = None if pool_rewards is None else np.ascontiguousarray(pool_rewards[rows])
    return picked, seconds + (time.perf_counter() - tick), rewards, selection


def _learn_reference(fa: FactoredArrays, gens: list, u_start: np.ndarray, steps: int,
                     first_trial: int, rewards: np.ndarray | None) -> dict:
    """The reference engine's learning: every trial in turn, step by step (``learning_step``).

    ``gens`` are the trials' learning streams, ``u_start (K, n)`` their start draws. Returns
    the learned state by name (``theta_loc`` .. ``impossible``, as :class:`FactoredResult`'s
    but ``bar_loc``, ``bar_pair`` for theta_bar); fills ``rewards (K, steps)`` if given.
    """
    done = []
    for i, g in enumerate(gens):
        trial = new_trial(fa, u_start[i])
        B = block_steps(1, fa.draws_per_step)
        for t0 in range(0, steps, B):
            for row in g.random((min(B, steps - t0), fa.draws_per_step)):
                try:
                    learning_step(fa, trial, row)
                except NonFiniteError as error:
                    raise NonFiniteError(error.quantity, error.step, error.agent,
                                         first_trial + i) from None
        done.append(trial)
        if rewards is not None:
            rewards[i] = trial.rewards
    get = lambda a: np.array([[getattr(ag, a) for ag in tr.agents] for tr in done])  # noqa: E731
    return {a: get(a) for a in ("theta_loc", "theta_pair", "bar_loc", "bar_pair", "w_loc",
                                "w_pair", "v_loc", "v_pair", "wins", "losses", "impossible")}


def _start_state(fa: FactoredArrays, u_start: np.ndarray) -> FactoredTrialArrays:
    """The compiled engine's trials at their initialisation (``u_start (K, n)``: the starts)."""
    K, n, X, A, M = len(u_start), fa.n_agents, fa.n_local, fa.n_act, fa.slots
    theta_loc = np.broadcast_to(fa.theta_loc0, (K, n, X, A)).copy()
    theta_pair = np.broadcast_to(fa.theta_pair0, (K, n, M, X, X, A)).copy()
    return FactoredTrialArrays(
        x=np.array([[_sample(fa.b0[k], u_start[i, k]) for k in range(n)] for i in range(K)],
                   dtype=np.int64),
        marg=np.stack([np.stack([start_marginals(fa, k) for k in range(n)])] * K),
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
    K, m = len(gens), fa.draws_per_step
    B = block_steps(K, m)
    buf = np.zeros((K, B))
    for t0 in range(0, steps, B):
        Bc = min(B, steps - t0)
        U = np.empty((K, Bc, m))
        for i, g in enumerate(gens):
            g.random(out=U[i])
        learn_block(t0, U, trial, buf, model, params)
        raise_first_failure(trial.status, CODES, first_trial)
        if rewards is not None:
            rewards[:, t0 : t0 + Bc] = buf[:, :Bc]
    finish_lazy(steps, trial)
    return trial._asdict()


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
        return np.array([[test_run(fa, theta_loc[i], theta_pair[i], U[i, m])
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
    _check_model(model)
    if model.collision_reward > 0:
        raise ConfigError("the single-agent bound needs a non-positive collision reward")
    return float(sum(model.single_agent_value(k, horizon, discount)
                     for k in range(model.n_agents)))
