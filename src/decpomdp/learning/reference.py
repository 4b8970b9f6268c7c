"""Reference engine: the learner of SPEC 4-5 in plain NumPy, one trial, one step at a time.

It reads like the paper: every line of :func:`learning_step` carries the
equation (paper) or item (SPEC) it implements. The compiled engine
(:mod:`decpomdp._kernels.learner`) is its twin and is tested equal to it.

Randomness (shared with the compiled engine, see :mod:`decpomdp.learning.learner`):
each step consumes one row ``U[t] = (u_1, ..., u_n, u_y, u_z)`` of uniforms:
``u_k`` samples agent ``k``'s action, ``u_y`` the next state, ``u_z`` the joint
observation, through the one simulator :mod:`decpomdp.simulate`.

Sums whose exact rounding decides a discrete choice (the scores ``u = b @ theta``
behind sampling and the ``argmax`` of the optimistic estimate) are accumulated
over the belief's support in state order, as the compiled twin does, so both
engines break ties the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from decpomdp import simulate
from decpomdp._kernels.inputs import Actor, LearnerArrays, StepRule, ValueFeatures
from decpomdp.beliefs import (
    belief_combination,
    estimate_actions,
    product_belief,
    update_independent,
    update_joint,
)
from decpomdp.learning.result import NonFiniteError
from decpomdp.simulate import sample_index

__all__ = [
    "Policy",
    "AgentState",
    "TrialState",
    "StepInfo",
    "sample_index",
    "policy",
    "features",
    "value_features",
    "hat_values",
    "policy_entropy",
    "step_size_factor",
    "new_trial",
    "environment_step",
    "learning_step",
]


@dataclass
class Policy:
    """Agent ``k``'s policy at a belief (paper eq. 6, SPEC 4.1 and 4.4).

    Attributes
    ----------
    u : (A,) scores ``b @ theta``.
    p : (A,) ``softmax(u)`` over joint actions.
    pi : (A^k,) ``pi_k(b, c) = Σ_{a : a_k = c} p[a]``.
    q : (A^k, A) row ``c``: the softmax of ``u`` over the joint actions with
        ``a_k = c`` (zero elsewhere), computed on the subset, never as ``p / pi``.
    """

    u: np.ndarray
    p: np.ndarray
    pi: np.ndarray
    q: np.ndarray


def policy(arr: LearnerArrays, agent: int, b: np.ndarray, theta: np.ndarray) -> Policy:
    """Evaluate agent ``agent``'s policy ``pi_theta(b, .)`` (paper eq. 6)."""
    u = belief_combination(b, theta)  # u = b @ theta, one score per joint action
    if not np.isfinite(u.max()):  # diverged: the caller reports it (NonFiniteError)
        nan = np.full_like(u, np.nan)
        n_own = int(arr.n_actions[agent])
        return Policy(u=u, p=nan, pi=np.full(n_own, np.nan), q=np.full((n_own, len(u)), np.nan))
    ex = np.exp(u - u.max())  # stable softmax: subtract the max
    p = ex / ex.sum()
    own = arr.act_table[:, agent]
    n_own = int(arr.n_actions[agent])
    pi = np.bincount(own, weights=p, minlength=n_own)  # marginal of own component
    q = np.zeros((n_own, len(u)))
    for c in range(n_own):
        sub = own == c
        e = np.exp(u[sub] - u[sub].max())  # softmax over the subset (SPEC 4.4)
        q[c, sub] = e / e.sum()
    return Policy(u=u, p=p, pi=pi, q=q)


def features(b: np.ndarray, pol: Policy, c: int) -> np.ndarray:
    """Compatible features ``phi_c = ∂ log pi_k(b, c) / ∂ theta = outer(b, q_c - p)`` (eq. 7)."""
    return np.outer(b, pol.q[c] - pol.p)


def hat_values(y: np.ndarray, knots: int) -> np.ndarray:
    """Hat functions of ``y`` on the knots ``g / (G - 1)``, ``g = 0 .. G - 1``: ``(len(y), G)``.

    ``h_g(y) = max(0, 1 - (G - 1) |y - g / (G - 1)|)``, ``y`` clipped to ``[0, 1]``: at most
    two non-zero values per entry, summing to 1 (a partition of unity), with
    ``Σ_g (g / (G - 1)) h_g(y) = y``. Computed as the compiled twin does, bit for bit.
    """
    pos = np.clip(y, 0.0, 1.0) * (knots - 1)
    g = np.minimum(np.floor(pos).astype(np.int64), knots - 2)
    frac = pos - g
    out = np.zeros((len(y), knots))
    rows = np.arange(len(y))
    out[rows, g] = 1.0 - frac
    out[rows, g + 1] = frac
    return out


def value_features(
    arr: LearnerArrays, b: np.ndarray, marginals: np.ndarray | None = None
) -> np.ndarray:
    """Critic features ``xi(b)`` (paper 3.4, SPEC 4.5 and 8): ``(F,)``.

    ``b (S,)`` the belief, ``marginals (n, Xmax)`` its marginals with independent tracking.
    ``belief``: ``b``; ``belief+const``: ``(b, 1)``; ``quadratic``: ``b``, then (joint
    tracking) ``b[i] b[j]`` for ``i <= j`` in ``np.triu_indices`` order, or (independent)
    each marginal's ``b^j(x) b^j(x')``, ``x <= x'``, agent by agent, then with three agents
    or more each pair ``j < l``'s ``b^j(x) b^l(x')`` (``x`` slower); ``hat``: ``b``, then the
    ``G`` hat values of every entry of ``b`` (joint) or of every marginal in agent order
    (independent), entry by entry. Sizes: :func:`decpomdp.learning.arrays.n_extra_features`.
    """
    kind = arr.value_features
    if kind == ValueFeatures.BELIEF:
        return b
    if kind == ValueFeatures.BELIEF_CONST:
        return np.append(b, 1.0)
    if arr.independent:
        parts = [marginals[j, : arr.n_local[j]] for j in range(arr.n_agents)]
    else:
        parts = [b]
    extra: list[np.ndarray] = []
    if kind == ValueFeatures.HAT:
        extra = [hat_values(x, arr.hat_knots).ravel() for x in parts]
    else:
        for x in parts:
            extra.append(np.outer(x, x)[np.triu_indices(len(x))])
        if arr.independent and arr.n_agents >= 3:
            for j in range(arr.n_agents):
                for m in range(j + 1, arr.n_agents):
                    extra.append(np.outer(parts[j], parts[m]).ravel())
    return np.concatenate([b, *extra])


def policy_entropy(pi: np.ndarray) -> float:
    """``H(pi) = -Σ_c pi_c log pi_c`` (``0 log 0 = 0``), in the order the compiled twin sums."""
    h = 0.0
    for x in pi:
        if x > 0.0:
            h -= x * np.log(x)
    return float(h)


def step_size_factor(arr: LearnerArrays, t: int) -> float:
    """``1`` (constant), or ``(1 + t / schedule_scale) ** -schedule_power`` (decaying)."""
    if not arr.decaying:
        return 1.0
    return (1.0 + t / arr.schedule_scale) ** (-arr.schedule_power)


@dataclass
class AgentState:
    """What agent ``k`` keeps (SPEC 4): parameters, critic, belief and counters."""

    theta: np.ndarray  # (S, A)
    theta_bar: np.ndarray  # (S, A)
    v: np.ndarray  # (F,)
    w: np.ndarray  # (S, A)
    b: np.ndarray  # (S,) joint belief (independent tracking: the product of the marginals)
    marginals: np.ndarray | None  # (n, Xmax) with independent tracking
    wins: int = 0
    losses: int = 0
    impossible: int = 0


@dataclass
class TrialState:
    """One trial: the environment's state and every agent's state."""

    s: int
    agents: list[AgentState]
    t: int = 0
    rewards: list[float] = field(default_factory=list)


@dataclass
class StepInfo:
    """What one learning step did (for tests and diagnostics)."""

    actions: np.ndarray  # (n,) individual actions
    joint_action: int
    next_state: int
    observation: int
    reward: float
    alphas: np.ndarray  # (n,) actor step size used
    winning: np.ndarray  # (n,) bool


def start_belief(arr: LearnerArrays) -> tuple[np.ndarray, np.ndarray | None]:
    """``b = b0`` (joint tracking) or the marginals of ``b0`` and their product (independent)."""
    if arr.independent:
        marg = arr.b0_marginals.copy()
        return product_belief(arr, marg), marg
    return arr.b0.copy(), None


def new_trial(arr: LearnerArrays, u_start: float) -> TrialState:
    """Initialise a trial (SPEC 4, optimistic initialisation): ``theta = theta_bar = Q*/tau``."""
    agents = []
    for _ in range(arr.n_agents):
        b, marg = start_belief(arr)
        agents.append(
            AgentState(
                theta=arr.theta0.copy(),
                theta_bar=arr.theta0.copy(),
                v=np.zeros(arr.n_features),
                w=np.zeros_like(arr.theta0),
                b=b,
                marginals=marg,
            )
        )
    return TrialState(s=sample_index(arr.b0, u_start), agents=agents)


def environment_step(
    arr: LearnerArrays, s: int, a: int, u_y: float, u_z: float
) -> tuple[int, int, float]:
    """Sample ``s' ~ T[a, s, .]``, ``z ~ O[a, s', .]``; the realized shared reward (SPEC 4.2).

    The one simulator, :func:`decpomdp.simulate.step`, on the learner's arrays.
    """
    return simulate.step(arr.env_T, arr.env_O, arr.reward, s, a, u_y, u_z)


def track(
    arr: LearnerArrays, agent: int, st: AgentState, own_action: int, z_k: int, r: float
) -> tuple[np.ndarray, np.ndarray | None, bool]:
    """Belief update of SPEC 5 under the configured estimate of the others' actions."""
    actions, weights = estimate_actions(arr, agent, own_action, st.b)
    if arr.independent:
        marg, b, impossible = update_independent(
            arr, agent, st.marginals, actions, weights, z_k, r
        )
        return b, marg, impossible
    b, impossible = update_joint(arr, agent, st.b, actions, weights, z_k, r)
    return b, None, impossible


def learning_step(arr: LearnerArrays, trial: TrialState, U: np.ndarray) -> StepInfo:
    """One step ``t`` of every agent (SPEC 4 items 1-7), consuming ``U = (u_1..u_n, u_y, u_z)``."""
    n, t = arr.n_agents, trial.t
    g = step_size_factor(arr, t)
    beta = arr.beta * g

    # 1. policy (eq. 6): each agent samples a^k ~ pi_k(b_t, .) from its own belief
    pols = [policy(arr, k, trial.agents[k].b, trial.agents[k].theta) for k in range(n)]
    for k in range(n):
        _check(pols[k].u.max(), t, k, "theta")
    acts = np.array([sample_index(pols[k].pi, U[k]) for k in range(n)], dtype=np.int64)
    a = int(acts @ arr.strides)

    # 2. environment: joint action -> s', joint observation z, shared realized reward r_t
    y, z, r = environment_step(arr, trial.s, a, U[n], U[n + 1])

    alphas = np.zeros(n)
    winning = np.zeros(n, dtype=bool)
    for k in range(n):
        st, pol = trial.agents[k], pols[k]
        z_k = int(arr.obs_table[z, k])  # agent k sees only its own component

        # 3. belief update b_t -> b_{t+1} (paper 3.2, SPEC 5)
        b_next, marg_next, impossible = track(arr, k, st, int(acts[k]), z_k, r)
        st.impossible += int(impossible)

        # 4. compatible features (eq. 7): phi = outer(b_t, q - p)
        phi = features(st.b, pol, int(acts[k]))

        # 5. critic (paper 3.4): TD error and the v, w recursions
        xi = value_features(arr, st.b, st.marginals)
        xi_next = value_features(arr, b_next, marg_next)
        delta = r + arr.gamma * (xi_next @ st.v) - xi @ st.v
        if arr.entropy_bonus != 0.0:  # beyond the paper: r_t + eta H(pi_k(b_t, .))
            delta += arr.entropy_bonus * policy_entropy(pol.pi)
        phi_w = np.sum(phi * st.w)
        _check(delta, t, k, "v")
        _check(phi_w, t, k, "w")
        st.v = st.v + beta * delta * xi
        st.w = st.w + beta * (delta - phi_w) * phi  # (I - beta phi^T phi) w + beta phi delta

        # 6. WoLF step size (paper 3.3): A_hat(b, c) = phi_c . w for every own action c
        pol_bar = policy(arr, k, st.b, st.theta_bar)
        A_hat = np.array([np.sum(features(st.b, pol, c) * st.w) for c in range(len(pol.pi))])
        # sum_c pi A > sum_c pi_bar A, as one sum so that rounding cannot decide it
        win = float(np.sum((pol.pi - pol_bar.pi) * A_hat)) > 0.0
        st.wins += int(win)
        st.losses += int(not win)
        if arr.step_rule == StepRule.WOLF:
            alpha = arr.alpha_win if win else arr.alpha_lose
        else:
            alpha = arr.alpha_win if arr.step_rule == StepRule.WIN else arr.alpha_lose
        alpha *= g

        # 7. actor: natural gradient theta += alpha w (Peters et al.), or vanilla alpha delta phi
        if arr.actor == Actor.NATURAL:
            st.theta = st.theta + alpha * st.w
        else:
            st.theta = st.theta + alpha * delta * phi
        st.theta_bar = st.theta_bar + (st.theta - st.theta_bar) / (t + 1)

        st.b, st.marginals = b_next, marg_next
        alphas[k], winning[k] = alpha, win

    trial.s = y
    trial.t += 1
    trial.rewards.append(r)
    return StepInfo(acts, a, y, z, r, alphas, winning)


def _check(value: float, t: int, agent: int, quantity: str) -> None:
    if not np.isfinite(value):
        raise NonFiniteError(quantity=quantity, step=t, agent=agent)
