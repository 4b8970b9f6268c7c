"""Numba kernel of the sawtooth upper bound (twin: :func:`sawtooth_reference`, tested equal).

For unnormalised beliefs ``tau`` and stored points ``(b_i, v_i)`` of one stage,
``phi_i(tau) = min_{s in supp b_i} tau(s) / b_i(s)`` is the largest weight with
``tau - phi_i b_i >= 0``. By convexity of ``V*`` (Hauskrecht, JAIR 2000, section 5.3):

- ``"corner"`` interpolation: ``V*(tau) <= c . tau + phi_i (v_i - c . b_i)``, ``c`` the
  upper bounds at the corners ``e_s`` (Hauskrecht's sawtooth, eq. 26);
- ``"fib"`` interpolation: ``V*(tau) <= phi_i v_i + max_a (tau - phi_i b_i) . Q_a``, the
  remainder ``tau - phi_i b_i`` bounded by the fast informed bound ``Q (S, A)``
  instead of the corners; never looser, since ``max_a x . Q_a <= x . c`` for ``x >= 0``.

Either way the bound is ``min(max_a tau . Q_a, min_i candidate_i)``. The kernel
skips a point as soon as its candidate cannot beat the best so far: ``phi`` only
decreases while the support is scanned, which (with ``v_i <= max_a b_i . Q_a``)
only raises the candidate's lower bound ``tau . Q_{a_i} + phi (v_i - b_i . Q_{a_i})``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["sawtooth_kernel", "sawtooth_prepared", "sawtooth_reference", "prepare"]


@njit(cache=True)
def _sawtooth(tau, tq, base, indptr, idx, inv, values, delta, pq, best_a, slope, fib_mode, out):
    """Write the bound of each row of ``tau (M, S)`` to ``out (M,)``.

    ``tq (M, A)``: ``tau . Q_a``; ``base (M,)``: ``tau . c``; point ``i``'s support is
    ``idx[indptr[i]:indptr[i + 1]]`` with ``inv`` = ``1 / b_i(s)`` there; ``values`` ``v_i``,
    ``delta`` ``v_i - c . b_i``, ``pq (N, A)`` ``b_i . Q_a``, ``best_a`` ``argmax_a b_i . Q_a``,
    ``slope`` ``v_i - b_i . Q_{best_a}`` (<= 0) (:func:`prepare`).
    """
    M, A = tq.shape
    N = values.shape[0]
    for m in range(M):
        fib = tq[m, 0]
        for a in range(1, A):
            if tq[m, a] > fib:
                fib = tq[m, a]
        best = fib
        if not fib_mode:
            if base[m] < best:
                best = base[m]
        for i in range(N):
            phi = np.inf
            skip = False
            for j in range(indptr[i], indptr[i + 1]):
                r = tau[m, idx[j]] * inv[j]
                if r < phi:
                    phi = r
                    if phi <= 0.0:
                        skip = True
                        break
                    if fib_mode:
                        if tq[m, best_a[i]] + phi * slope[i] >= best:
                            skip = True
                            break
                    elif base[m] + phi * delta[i] >= best:
                        skip = True
                        break
            if skip:
                continue
            if fib_mode:
                cand = tq[m, 0] - phi * pq[i, 0]
                for a in range(1, A):
                    c = tq[m, a] - phi * pq[i, a]
                    if c > cand:
                        cand = c
                cand += phi * values[i]
            else:
                cand = base[m] + phi * delta[i]
            if cand < best:
                best = cand
        out[m] = best


def sawtooth_kernel(tau, corner, Q, points, values, fib_mode):
    """The compiled sawtooth bound at each row of ``tau (M, S)`` (same result as the twin).

    Parameters
    ----------
    tau : (M, S) unnormalised beliefs. corner : (S,). Q : (S, A) fast-informed Q-values.
    points : (N, S) beliefs ``b_i``; values : (N,) their upper bounds ``v_i``.
    fib_mode : ``"fib"`` (True) or ``"corner"`` (False) interpolation.
    """
    return sawtooth_prepared(tau, corner, Q, prepare(points, values, corner, Q), fib_mode)


def prepare(points: np.ndarray, values: np.ndarray, corner: np.ndarray, Q: np.ndarray) -> tuple:
    """The per-point arrays the kernel reads (CSR support, ``1 / b_i``, ``delta``, ``b_i . Q``)."""
    rows, cols = np.nonzero(points > 0.0)
    indptr = np.zeros(len(points) + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=len(points)), out=indptr[1:])
    inv = 1.0 / points[rows, cols]
    pq = points @ Q if len(points) else np.zeros((0, Q.shape[1]))
    best_a = pq.argmax(axis=1) if len(points) else np.zeros(0, dtype=np.int64)
    slope = values - pq[np.arange(len(points)), best_a]
    delta = values - points @ corner
    return (
        indptr,
        cols.astype(np.int64),
        inv,
        np.ascontiguousarray(values, dtype=np.float64),
        delta,
        np.ascontiguousarray(pq),
        best_a.astype(np.int64),
        np.minimum(slope, 0.0),
    )


def sawtooth_prepared(tau, corner, Q, prepared, fib_mode) -> np.ndarray:
    """The compiled bound at the rows of ``tau`` with the points already :func:`prepare`-d."""
    tau = np.ascontiguousarray(tau, dtype=np.float64)
    tq = tau @ Q
    base = tau @ corner
    out = np.empty(tau.shape[0])
    _sawtooth(tau, tq, base, *prepared, bool(fib_mode), out)  # type: ignore[call-arg]
    return out


def sawtooth_reference(
    tau: np.ndarray,
    corner: np.ndarray,
    Q: np.ndarray,
    points: np.ndarray,
    values: np.ndarray,
    fib_mode: bool,
    chunk_bytes: int = 32 * 2**20,
) -> np.ndarray:
    """Plain NumPy twin of :func:`sawtooth_kernel`: the same bound, dense, in chunks.

    ``min(max_a tau . Q_a, min_i candidate_i)`` (module docstring), with
    ``candidate_i = c . tau + phi_i (v_i - c . b_i)`` (also ``c . tau`` itself) for the
    ``"corner"`` interpolation and ``phi_i v_i + max_a (tau - phi_i b_i) . Q_a`` for ``"fib"``.
    """
    tq = tau @ Q
    fib = tq.max(axis=1)
    best = fib if fib_mode else np.minimum(fib, tau @ corner)
    N, S = points.shape
    if N == 0 or tau.shape[0] == 0:
        return best
    with np.errstate(divide="ignore"):
        inv = np.where(points > 0.0, 1.0 / np.where(points > 0.0, points, 1.0), np.inf)
    pq = points @ Q
    delta = values - points @ corner
    out = best.copy()
    chunk = max(1, chunk_bytes // (8 * N * max(S, Q.shape[1])))
    with np.errstate(invalid="ignore"):
        for lo in range(0, tau.shape[0], chunk):
            sl = slice(lo, lo + chunk)
            # 0 * inf = nan marks states outside b_i's support; fmin skips nan.
            phi = np.fmin.reduce(tau[sl, None, :] * inv[None, :, :], axis=2)  # (m, N)
            if fib_mode:
                cand = phi * values[None, :] + (tq[sl, None, :] - phi[:, :, None] * pq[None]).max(
                    axis=2
                )
            else:
                cand = (tau[sl] @ corner)[:, None] + phi * delta[None, :]
            cand = np.where(phi > 0.0, cand, np.inf)
            out[sl] = np.minimum(out[sl], cand.min(axis=1))
    return out
