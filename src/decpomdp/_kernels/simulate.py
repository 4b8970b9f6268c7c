"""Compiled twin of :mod:`decpomdp.simulate`: one step of a model from given uniforms.

Inlined into the learner's kernels (``inline="always"``) and indexing the full
arrays with scalar indices (no views, so no reference-count traffic). The same
additions in the same order as :func:`decpomdp.simulate.sample_index`
(``np.cumsum`` adds left to right), so the draws are identical (tested).
"""

from __future__ import annotations

from numba import njit

__all__ = ["sample_row", "sample_at", "env_step"]


@njit(inline="always")
def sample_row(P, k, n, u):
    """Inverse CDF of ``P[k, :n]`` at ``u``: first ``x`` with ``u < P[k, 0] + .. + P[k, x]``.

    When rounding leaves the sum below ``u``, the last ``x`` with ``P[k, x] > 0``.
    """
    c = 0.0
    for x in range(n):
        c += P[k, x]
        if u < c:
            return x
    for x in range(n - 1, -1, -1):
        if P[k, x] > 0.0:
            return x
    return n - 1


@njit(inline="always")
def sample_at(P, a, s, n, u):
    """Inverse CDF of ``P[a, s, :n]`` at ``u`` (as :func:`sample_row`)."""
    c = 0.0
    for x in range(n):
        c += P[a, s, x]
        if u < c:
            return x
    for x in range(n - 1, -1, -1):
        if P[a, s, x] > 0.0:
            return x
    return n - 1


@njit(inline="always")
def env_step(T, O, reward, s, a, u_y, u_z):
    """``y ~ T[a, s, .]``, ``z ~ O[a, y, .]`` and the realized reward ``reward[a, s, y, z]``.

    Twin of :func:`decpomdp.simulate.step`; ``reward`` is ``(A, S, S, Z or 1)``.
    """
    y = sample_at(T, a, s, T.shape[2], u_y)
    z = sample_at(O, a, y, O.shape[2], u_z)
    r = reward[a, s, y, z if reward.shape[3] > 1 else 0]
    return y, z, r
