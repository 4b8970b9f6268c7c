"""The learner's ``init="pomdp"``: ``theta`` fitted to the centralized POMDP (beyond the paper).

The paper's optimistic initialisation ``theta = Q*/tau`` (SPEC 4) takes ``Q*`` of the
MMDP, which assumes the state is known: on Dec-Tiger it opens a door at once. This
option starts instead from the joint policy that the *centralized POMDP* (the team with
free communication, :mod:`decpomdp.planning.relaxations.pomdp`) would follow, as far as the
learner's linear scores ``u = b @ theta`` can express it. With ``H = fit_horizon(gamma)``,

    Q(b, a) = b . R[a] + gamma sum_z P(z | b, a) V(b^{a,z}),    V(b) = max_i alpha_i . b,

where ``alpha_i`` are the lower bound's alpha vectors with ``H - 1`` steps to go
(:meth:`~decpomdp.planning.relaxations.pomdp.CentralizedBound.lower_alpha`: exact values of
conditional plans, so ``Q`` is the value of acting ``a`` and then following a plan), and
``P(z | b, a) V(b^{a,z}) = max_i alpha_i . tau`` with the unnormalised successor
``tau[y] = O[a, y, z] sum_s b[s] T[a, s, y]`` (``V`` is positively homogeneous). Then

    Q_fit[:, a] = argmin_theta sum_n (b_n . theta - Q(b_n, a))^2

over the beliefs ``b_n`` of :func:`fit_beliefs`, one :func:`numpy.linalg.lstsq` with all
joint actions as the right-hand side, and ``theta0 = Q_fit / tau``. Where ``Q(b, a)`` is
linear in ``b`` (``gamma = 0``: ``Q = b . R[a]``) the fit is exact, ``Q_fit = R.T``.

Everything is deterministic and the same for every trial (``prepare`` is shared by all):
the bound runs under a *work* limit (:data:`WORK_LIMIT` point backups, never a clock) with
the seed :data:`BOUND_SEED`, and the beliefs come from :data:`BELIEF_SEED`, not from the
trial seed. Only ``theta0`` changes: ``Q*`` of the optimistic action estimate (SPEC 5) stays
the MMDP's. The factored learner (:mod:`decpomdp.learning.factored`) has no such option.

Cost: at ``gamma = 0.95`` (``H = 90``) the bound converges on ``dectiger`` well under
:data:`WORK_LIMIT` and stops at it on ``paper-grid`` (a second or two); the fit's arrays hold
``8 N (S + A)`` bytes for ``N = S + 1 + WALKS * WALK_STEPS`` beliefs, and the targets
are formed in chunks of beliefs of at most 32 MiB. Fits are remembered per
model content and discount within a process (:func:`pomdp_theta`), so that ``learn`` and
the evaluations of its result that prepare the same arrays run the bound once.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from decpomdp._rng import RngLike, resolve_rng
from decpomdp.budget import BudgetExceeded, is_complete
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.planning.relaxations.pomdp import pomdp_bound

__all__ = [
    "fit_horizon",
    "fit_beliefs",
    "pomdp_targets",
    "fit_theta",
    "pomdp_theta",
    "FIT_TOLERANCE",
    "MAX_FIT_HORIZON",
    "WORK_LIMIT",
    "BOUND_SEED",
    "BELIEF_SEED",
    "WALKS",
    "WALK_STEPS",
]

#: The fit horizon ``H`` is the smallest with ``gamma^H <= FIT_TOLERANCE``: what an
#: ``H``-step value leaves out of the discounted infinite sum is at most this fraction of
#: its scale ``max |R| / (1 - gamma)``, so the fitted scores stand for the learner's
#: infinite-horizon criterion as ``Q*`` of the MMDP does (``H = 90`` at ``gamma = 0.95``).
FIT_TOLERANCE = 1e-2
#: A cap on ``H`` (reached for ``gamma > 0.955``): the bound's fast informed bound alone
#: costs ``S A`` point backups per stage, which must leave room in :data:`WORK_LIMIT`.
MAX_FIT_HORIZON = 100
#: Point backups of the bound (:data:`decpomdp.planning.relaxations.pomdp.WORK_UNIT`;
#: deterministic, unlike a time limit). At ``gamma = 0.95``, ``H = 90``: Dec-Tiger's bound
#: converges in about 28,000;
#: paper-grid's stops here with its lower bound within 0.3 % of what 10^6 reach, in a fifth
#: of the time. A stop at this limit is not an error: every lower vector is a plan's value.
WORK_LIMIT = 200_000
#: Seed of the bound's simulated and HSVI trajectories.
BOUND_SEED = 0
#: Seed of the random walks of :func:`fit_beliefs` (fixed: every trial shares ``theta0``).
BELIEF_SEED = 2008
#: Random walks from ``b0``, and the steps of each, that give the fit's beliefs.
WALKS, WALK_STEPS = 40, 50

#: Working set of one chunk of beliefs in :func:`pomdp_targets`.
_CHUNK_BYTES = 32 * 2**20
#: Fits already made in this process: (model content hash, gamma, limits) -> Q_fit (read-only).
_FITS: dict[tuple[Any, ...], np.ndarray] = {}
_MAX_FITS = 8


def fit_horizon(gamma: float) -> int:
    """``H``: the smallest horizon with ``gamma^H <= FIT_TOLERANCE``, at most the cap, >= 1.

    ``gamma = 0`` gives 1 (``Q(b, a) = b . R[a]``: nothing follows the first step).
    """
    if not 0.0 <= gamma < 1.0:
        raise ConfigError(f"discount must lie in [0, 1), got {gamma!r}")
    if gamma == 0.0:
        return 1
    H = math.ceil(math.log(FIT_TOLERANCE) / math.log(gamma) - 1e-12)
    return max(1, min(MAX_FIT_HORIZON, H))


def fit_beliefs(model: DecPOMDP, rng: RngLike = BELIEF_SEED, walks: int = WALKS,
                steps: int = WALK_STEPS) -> np.ndarray:
    """The beliefs the fit is made on, ``(S + 1 + walks * steps, S)``.

    The corners ``e_s`` (so that the fit is determined: the rows span ``R^S``), ``b0``,
    then the beliefs of ``walks`` walks of ``steps`` steps from ``b0``, each step a
    uniformly random joint action ``a`` and an observation ``z ~ P(z | b, a)``, updated
    exactly: ``b'[y] ∝ O[a, y, z] sum_s b[s] T[a, s, y]``. Beliefs visited often weigh
    more in the fit. ``model`` is flat (``T (A, S, S)``, ``O (A, S, Z)``).
    """
    for name, value in (("walks", walks), ("steps", steps)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise ConfigError(f"{name} must be an integer >= 0, got {value!r}")
    gen = resolve_rng(rng)
    A, S = model.n_joint_actions, model.n_states
    out = np.empty((S + 1 + walks * steps, S))
    out[:S] = np.eye(S)
    out[S] = model.b0
    row = S + 1
    for _ in range(walks):
        b = np.asarray(model.b0, dtype=np.float64)
        for _ in range(steps):
            a = int(gen.integers(A))
            joint = (b @ model.T[a])[:, None] * model.O[a]  # (S', Z): P(y, z | b, a)
            pz = joint.sum(axis=0)
            z = int(gen.choice(len(pz), p=pz / pz.sum()))
            b = joint[:, z] / pz[z]
            out[row] = b
            row += 1
    return out


def pomdp_targets(model: DecPOMDP, alpha: np.ndarray, gamma: float,
                  beliefs: np.ndarray) -> np.ndarray:
    """``Q(b, a) = b . R[a] + gamma sum_z max_i alpha_i . tau_{b,a,z}`` for each belief, ``(N, A)``.

    ``model`` : flat, ``R (A, S)``, ``T (A, S, S)``, ``O (A, S, Z)``; ``alpha`` : ``(n, S)``
    value vectors of the next stage; ``beliefs`` : ``(N, S)``. ``tau_{b,a,z}[y] =
    O[a, y, z] sum_s b[s] T[a, s, y]`` is unnormalised, so each term is
    ``P(z | b, a) V(b^{a,z})`` (module docstring).
    """
    A, S, Z = model.n_joint_actions, model.n_states, model.n_joint_observations
    B = np.asarray(beliefs, dtype=np.float64)
    alpha = np.asarray(alpha, dtype=np.float64)
    if B.ndim != 2 or B.shape[1] != S:
        raise ConfigError(f"beliefs must have shape (N, {S}), got {B.shape}")
    if alpha.ndim != 2 or alpha.shape[1] != S or len(alpha) == 0:
        raise ConfigError(f"alpha must have shape (n >= 1, {S}), got {alpha.shape}")
    Q = B @ model.R.T
    chunk = max(1, _CHUNK_BYTES // (8 * Z * (2 * S + len(alpha))))
    for lo in range(0, len(B), chunk):
        b = B[lo : lo + chunk]
        for a in range(A):
            tau = (b @ model.T[a])[:, :, None] * model.O[a][None]  # (n, S', Z)
            values = (tau.transpose(0, 2, 1) @ alpha.T).max(axis=2)  # (n, Z)
            Q[lo : lo + chunk, a] += gamma * values.sum(axis=1)
    return Q


def fit_theta(beliefs: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The least-squares ``theta (S, A)`` with ``beliefs @ theta ≈ targets``, column by column.

    ``beliefs`` : ``(N, S)``; ``targets`` : ``(N, A)``. One :func:`numpy.linalg.lstsq` with
    the matrix right-hand side; the minimum-norm solution if the beliefs do not span
    ``R^S`` (those of :func:`fit_beliefs` do).
    """
    B, Y = np.asarray(beliefs, dtype=np.float64), np.asarray(targets, dtype=np.float64)
    if B.ndim != 2 or Y.ndim != 2 or len(B) != len(Y):
        raise ConfigError(f"beliefs (N, S) and targets (N, A) must have the same N, got "
                          f"{B.shape} and {Y.shape}")
    return np.linalg.lstsq(B, Y, rcond=None)[0]


def pomdp_theta(model: DecPOMDP | TIDecPOMDP, gamma: float, *, work_limit: int = WORK_LIMIT,
                memory_limit: int | str | None = None) -> np.ndarray:
    """``Q_fit (S, A)``: the fit of the centralized POMDP's look-ahead (module docstring).

    ``model`` : any model the learner takes (flattened here); ``gamma`` in ``[0, 1)``;
    ``work_limit``, ``memory_limit`` : the bound's budget
    (:func:`~decpomdp.planning.relaxations.pomdp.pomdp_bound`). The result (read-only) is
    remembered per model content, discount and
    limits for the rest of the process.

    Raises
    ------
    ConfigError
        ``model`` is not a model, ``gamma`` is out of range, or the bound did not run to
        its work limit (the memory budget stopped it).
    """
    if not isinstance(model, DecPOMDP | TIDecPOMDP):
        raise ConfigError(f"init: 'pomdp' needs a DecPOMDP or TIDecPOMDP, got "
                          f"{type(model).__name__}")
    H = fit_horizon(float(gamma))
    flat = model.flatten()
    key = (flat.content_hash(), float(gamma), work_limit, memory_limit)
    if key in _FITS:
        return _FITS[key]
    try:
        bound = pomdp_bound(flat, H, discount=float(gamma), work_limit=work_limit,
                            memory_limit=memory_limit, seed=BOUND_SEED)
        stopped = None if is_complete(bound.budget) else f"its {bound.budget} budget ran out"
    except BudgetExceeded as error:
        stopped = str(error)
    if stopped is not None:
        raise ConfigError(
            f"init: 'pomdp' needs the centralized POMDP bound of {model.name!r} (horizon {H}, "
            f"discount {gamma}), which could not run: {stopped}; use init='optimistic' or a "
            "smaller model"
        )
    beliefs = fit_beliefs(flat)
    theta = fit_theta(beliefs, pomdp_targets(flat, bound.extra.lower_alpha(H - 1), float(gamma),
                                             beliefs))
    theta.setflags(write=False)
    if len(_FITS) >= _MAX_FITS:
        _FITS.pop(next(iter(_FITS)))
    _FITS[key] = theta
    return theta
