"""The underlying MMDP: the joint state fully observed by one central controller (SPEC 1)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from decpomdp.models import DecPOMDP, TIDecPOMDP

__all__ = ["MMDPSolution", "solve_mmdp"]


@dataclass(frozen=True)
class MMDPSolution:
    """Optimal values of the underlying MMDP.

    Attributes
    ----------
    Q : (n_states, n_joint_actions) float64
        ``Q*[s, a] = R[a, s] + gamma * sum_s' T[a, s, s'] V*[s']`` (paper eq. 2).
    V : (n_states,) float64
        ``V*[s] = max_a Q*[s, a]``.
    discount : float
    iterations : int
        Value-iteration sweeps performed.
    residual : float
        Sup-norm of the last Bellman update, below the requested tolerance.
    value : float
        ``b0 @ V*``: the optimal value from the start distribution.
    """

    Q: np.ndarray
    V: np.ndarray
    discount: float
    iterations: int
    residual: float
    value: float


def solve_mmdp(
    model: DecPOMDP | TIDecPOMDP,
    discount: float | None = None,
    tol: float = 1e-10,
    max_iterations: int = 1_000_000,
) -> MMDPSolution:
    """Value iteration on the underlying MMDP (see :func:`_solve_mmdp`); memoised per model.

    Models are immutable, so the solution (read-only arrays) is computed once
    per ``(model, discount, tol)`` and shared.
    """
    gamma = model.discount if discount is None else float(discount)
    return _solve_mmdp(model, gamma, float(tol), int(max_iterations))


@functools.lru_cache(maxsize=64)
def _solve_mmdp(
    model: DecPOMDP | TIDecPOMDP,
    discount: float,
    tol: float,
    max_iterations: int,
) -> MMDPSolution:
    """Value iteration on the underlying MMDP to a sup-norm residual below ``tol``.

    ``V_{k+1}[s] = max_a (R[a, s] + gamma * sum_s' T[a, s, s'] V_k[s'])``. For a
    transition-independent model the expectation is taken factor by factor
    (:meth:`TIDecPOMDP.expected_next`), so the joint ``T`` is never formed.

    Parameters
    ----------
    model : the Dec-POMDP (flat or TI).
    discount : ``gamma`` (default: the model's); must be below 1.
    tol : stop when the sup-norm error bound ``residual * gamma / (1 - gamma)``
        is below ``tol`` (so ``|V - V*| < tol`` everywhere, and the residual too).
    """
    gamma = discount
    if not 0.0 <= gamma < 1.0:
        raise ValueError(
            f"the MMDP value needs a discount in [0, 1), got {gamma} "
            "(pass discount=0.95, or --discount on the command line)"
        )
    R = model.R
    V = np.zeros(model.n_states)
    residual = np.inf
    for iteration in range(1, max_iterations + 1):  # noqa: B007 (used after the loop)
        Q = R + gamma * model.expected_next(V)  # (A, S)
        V_new = Q.max(axis=0)
        residual = float(np.max(np.abs(V_new - V)))
        V = V_new
        if residual * gamma / (1.0 - gamma) < tol or residual == 0.0:
            break
    else:
        raise RuntimeError(f"value iteration did not reach {tol:g} in {max_iterations} sweeps")
    Q = (R + gamma * model.expected_next(V)).T.copy()
    V = Q.max(axis=1)
    Q.flags.writeable = False
    V.flags.writeable = False
    return MMDPSolution(
        Q=Q,
        V=V,
        discount=gamma,
        iterations=iteration,
        residual=residual,
        value=float(model.b0 @ V),
    )


@dataclass(frozen=True)
class FiniteHorizonMMDP:
    """Optimal finite-horizon values of the underlying MMDP.

    Attributes
    ----------
    Q : (horizon, n_states, n_joint_actions) float64
        ``Q[t, s, a]``: the optimal value of taking ``a`` in ``s`` with
        ``horizon - t`` steps to go (step ``t``'s reward undiscounted).
    policy : (horizon, n_states) int64
        ``argmax_a Q[t, s, a]``.
    value : float
        ``b0 @ max_a Q[0, :, a]``: the optimal ``sum_{t<horizon} gamma^t r_t`` from ``b0``.
    """

    Q: np.ndarray
    policy: np.ndarray
    discount: float
    value: float


def solve_mmdp_finite(
    model: DecPOMDP | TIDecPOMDP, horizon: int, discount: float | None = None
) -> FiniteHorizonMMDP:
    """Backward induction on the MMDP for ``horizon`` steps (the 50-step bound of SPEC 3/6).

    ``V_H = 0``; ``Q_t[s, a] = R[a, s] + gamma * sum_s' T[a, s, s'] V_{t+1}[s']``.
    Any decentralized policy scores at most ``value`` on the same measure.
    """
    gamma = model.discount if discount is None else float(discount)
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    V = np.zeros(model.n_states)
    Q = np.empty((horizon, model.n_states, model.n_joint_actions))
    for t in range(horizon - 1, -1, -1):
        Q[t] = (model.R + gamma * model.expected_next(V)).T
        V = Q[t].max(axis=1)
    return FiniteHorizonMMDP(
        Q=Q, policy=Q.argmax(axis=2), discount=gamma, value=float(model.b0 @ V)
    )
