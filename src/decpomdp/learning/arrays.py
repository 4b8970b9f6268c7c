"""The arrays both engines read: a model and a config turned into plain NumPy (SPEC 4-5).

:class:`~decpomdp._kernels.inputs.LearnerArrays` (re-exported here) is defined
below the belief trackers, which read it too. Everything here is computed once
per :func:`~decpomdp.learning.learn` call
(``Q*`` included) and handed unchanged to the reference engine and the Numba
kernels, so the two engines cannot disagree about the model. ``theta0`` is
``Q*/tau`` (``init="optimistic"``), 0, or the centralized POMDP's fit
``Q_fit/tau`` (``init="pomdp"``, :mod:`decpomdp.learning.init_pomdp`).
"""

from __future__ import annotations

import numpy as np

from decpomdp._kernels.inputs import Actor, Estimate, LearnerArrays, StepRule, ValueFeatures
from decpomdp.errors import ConfigError
from decpomdp.learning.config import LearnerConfig
from decpomdp.learning.init_pomdp import pomdp_theta
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.models.joint import component_table, joint_index, n_joint
from decpomdp.planning.relaxations.mmdp import solve_mmdp

__all__ = [
    "LearnerArrays",
    "prepare",
    "resolve_discount",
    "resolve_tracking",
    "n_extra_features",
    "ESTIMATES",
    "RULES",
]

#: The config's names of the estimate and of the step rule, as the kernels' codes (both
#: learners: the factored learner's names are a subset).
ESTIMATES = {
    "optimistic": Estimate.OPTIMISTIC,
    "paper-literal": Estimate.PAPER_LITERAL,
    "uniform": Estimate.UNIFORM,
}
_ACTORS = {"natural": Actor.NATURAL, "vanilla": Actor.VANILLA}
RULES = {"wolf": StepRule.WOLF, "win": StepRule.WIN, "lose": StepRule.LOSE}
_FEATURES = {
    "belief": ValueFeatures.BELIEF,
    "belief+const": ValueFeatures.BELIEF_CONST,
    "quadratic": ValueFeatures.QUADRATIC,
    "hat": ValueFeatures.HAT,
}


def n_extra_features(
    kind: str, n_states: int, local_sizes: tuple[int, ...] | None, knots: int
) -> int:
    """How many critic features follow ``b`` in ``xi(b)`` (docs/learner.md, "Critic features").

    ``local_sizes`` are the agents' local state counts ``X^j`` with independent tracking,
    ``None`` with joint tracking (the "marginal" is then ``b`` itself, over ``S`` states).

    - ``belief``: 0; ``belief+const``: 1;
    - ``quadratic``, joint: ``S (S + 1) / 2`` (the upper triangle of ``b ⊗ b``); independent:
      ``Σ_j X^j (X^j + 1) / 2`` (each marginal's own products) plus, with three agents or
      more, ``Σ_{j<l} X^j X^l`` (pairs of marginals; with two agents these are ``b`` itself);
    - ``hat``: ``G S`` (joint) or ``G Σ_j X^j`` (independent).
    """
    if kind == "belief":
        return 0
    if kind == "belief+const":
        return 1
    sizes = (n_states,) if local_sizes is None else tuple(local_sizes)
    if kind == "hat":
        return knots * sum(sizes)
    own = sum(x * (x + 1) // 2 for x in sizes)
    pairs = 0
    if len(sizes) >= 3:
        pairs = sum(x * y for j, x in enumerate(sizes) for y in sizes[j + 1 :])
    return own + pairs


def resolve_discount(model: DecPOMDP | TIDecPOMDP, config: LearnerConfig) -> float:
    """``config.discount``, else the model's; must be below 1 (``Q*`` needs it)."""
    gamma = model.discount if config.discount is None else float(config.discount)
    if not 0.0 <= gamma < 1.0:
        raise ConfigError(
            f"discount: the learner needs a discount in [0, 1) for Q*, the model {model.name!r} "
            f"has {model.discount}; pass LearnerConfig(discount=0.95) or --discount 0.95"
        )
    return gamma


def resolve_tracking(model: DecPOMDP | TIDecPOMDP, config: LearnerConfig) -> str:
    """The belief tracking ``config`` asks for on ``model``: ``"joint"`` or ``"independent"``.

    ``"auto"`` is independent tracking on transition-independent models and joint
    tracking otherwise (SPEC 5); independent tracking on a flat model is an error.
    """
    ti = bool(model.is_transition_independent)
    if config.tracking == "independent" and not ti:
        raise ConfigError(
            f"tracking: 'independent' needs a transition-independent model; {model.name!r} is flat"
        )
    if config.tracking == "auto":
        return "independent" if ti else "joint"
    return config.tracking


def prepare(model: DecPOMDP | TIDecPOMDP, config: LearnerConfig) -> LearnerArrays:
    """Precompute everything the engines need from ``model`` and ``config``."""
    gamma = resolve_discount(model, config)
    ti = bool(model.is_transition_independent)
    independent = resolve_tracking(model, config) == "independent"
    flat = model.flatten()
    n = model.n_agents
    n_actions = np.asarray(model.n_actions, dtype=np.int64)
    n_obs = np.asarray(model.n_observations, dtype=np.int64)
    A, S = flat.n_joint_actions, flat.n_states
    # joint_index(a) = strides @ a, last agent fastest (models.joint's convention)
    strides = np.array([n_joint(n_actions[k + 1 :]) for k in range(n)], dtype=np.int64)
    assert all(joint_index(c, n_actions) == c @ strides for c in component_table(n_actions)[-1:])
    act_table = component_table(n_actions)
    per = A // int(n_actions.min())
    members = np.zeros((n, int(n_actions.max()), per), dtype=np.int64)
    for k in range(n):
        for c in range(n_actions[k]):
            mine = np.flatnonzero(act_table[:, k] == c)
            members[k, c, : len(mine)] = mine
    obs_table = component_table(n_obs)

    Q = np.ascontiguousarray(solve_mmdp(model, discount=gamma).Q)
    if config.init == "optimistic":
        theta0 = Q / config.tau
    elif config.init == "pomdp":  # only theta0: Q stays the MMDP's for the action estimate
        theta0 = pomdp_theta(model, gamma) / config.tau
    else:
        theta0 = np.zeros_like(Q)

    if flat.R_obs is not None:
        reward = np.ascontiguousarray(flat.R_obs, dtype=np.float64)
    else:
        reward = np.ascontiguousarray(flat.realized_reward(), dtype=np.float64)[..., None]

    zmax = int(n_obs.max())
    O_k = np.zeros((n, A, S, zmax))
    for k in range(n):
        for z in range(flat.n_joint_observations):
            O_k[k, :, :, obs_table[z, k]] += flat.O[:, :, z]

    if ti:
        n_local = np.asarray(model.n_local_states, dtype=np.int64)
        xmax, amax = int(n_local.max()), int(n_actions.max())
        local_T = np.zeros((n, amax, xmax, xmax))
        for k, P in enumerate(model.local_T):
            local_T[k, : P.shape[0], : P.shape[1], : P.shape[2]] = P
        state_table = component_table(n_local)
        marg = np.zeros((n, xmax))
        b0_joint = model.b0.reshape(tuple(n_local))
        for k in range(n):
            axes = tuple(j for j in range(n) if j != k)
            marg[k, : n_local[k]] = b0_joint.sum(axis=axes)
        exc_states = np.asarray(model.exception_states, dtype=np.int64)
        exc_T = np.ascontiguousarray(model.exception_T, dtype=np.float64)
    else:
        n_local = np.array([S], dtype=np.int64)
        local_T = np.zeros((1, 1, 1, 1))
        state_table = np.zeros((S, 1), dtype=np.int64)
        marg = np.zeros((1, 1))
        exc_states = np.zeros(0, dtype=np.int64)
        exc_T = np.zeros((0, A, S))

    return LearnerArrays(
        n_actions=n_actions,
        n_observations=n_obs,
        strides=strides,
        act_table=act_table,
        members=members,
        obs_table=obs_table,
        gamma=gamma,
        Q=Q,
        theta0=np.ascontiguousarray(theta0),
        b0=np.ascontiguousarray(flat.b0, dtype=np.float64),
        env_T=np.ascontiguousarray(flat.T, dtype=np.float64),
        env_O=np.ascontiguousarray(flat.O, dtype=np.float64),
        reward=reward,
        O_k=O_k,
        independent=independent,
        n_local=n_local,
        local_T=local_T,
        state_table=state_table,
        b0_marginals=marg,
        exc_states=exc_states,
        exc_T=exc_T,
        estimate=ESTIMATES[config.action_estimate],
        actor=_ACTORS[config.actor],
        step_rule=RULES[config.step_rule],
        reward_beliefs=bool(config.reward_beliefs),
        decaying=config.schedule == "decaying",
        const_feature=config.value_features == "belief+const",
        value_features=_FEATURES[config.value_features],
        hat_knots=int(config.hat_knots),
        entropy_bonus=float(config.entropy_bonus),
        beta=float(config.beta),
        alpha_win=float(config.alpha_win),
        alpha_lose=float(config.alpha_lose),
        schedule_scale=float(config.schedule_scale),
        schedule_power=float(config.schedule_power),
        n_features=S + n_extra_features(
            config.value_features, S,
            tuple(int(x) for x in n_local) if independent else None, int(config.hat_knots),
        ),
    )
