"""The policy and the critic's features in the joint learner's kernels (SPEC 4, SPEC 8).

Helpers of :mod:`decpomdp._kernels.learner` and :mod:`decpomdp._kernels.scoring`, all
``inline="always"`` (the reasons are :mod:`decpomdp._kernels.learner`'s): the support of a
belief, the softmax policy of eq. 6 (twin of :func:`decpomdp.learning.reference.policy`) and
the extra critic features (twin of :func:`decpomdp.learning.reference.value_features`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from decpomdp._kernels.inputs import ValueFeatures

__all__: list[str] = []


@njit(inline="always")
def _support_row(x, supp, k):
    """``supp[k, :m]`` = the non-zero entries of ``x`` in order; returns ``m`` (no branches)."""
    m = 0
    for s in range(x.shape[0]):
        supp[k, m] = s
        m += x[s] != 0.0
    return m


@njit(inline="always")
def _softmax(u, k, r, members, n_own, per, q, pi, p, full):
    """Agent ``k``'s policy from the scores ``u[k, r]`` (eq. 6): ``pi[k]``; ``full``: ``q``, ``p``.

    Twin of :func:`decpomdp.learning.reference.policy`: ``q[k, c, j]`` is the
    softmax of the scores over ``members[k, c]`` (the joint actions whose own
    component is ``c``), taken with the subset's own max (SPEC 4.4);
    ``pi[k, c] = Σ_j exp(u_j - top)`` over the subset and ``p[a] = pi_c q[c, j]``,
    so no further exponentials are needed. ``exp(0.0) = 1.0`` is not called
    (glibc's ``exp`` returns exactly 1 there). Without
    ``full`` (the policy of ``theta_bar``, of which only ``pi`` is used) ``q``
    holds the subset's unnormalised exponentials and ``p`` is not written.
    Returns False if the scores are not finite.
    """
    A = u.shape[2]
    top = u[k, r, 0]
    for a in range(1, A):
        if u[k, r, a] > top:
            top = u[k, r, a]
    if not math.isfinite(top):
        return False
    Z = 0.0
    for c in range(n_own):
        mc = -np.inf
        for j in range(per):
            x = u[k, r, members[k, c, j]]
            if x > mc:
                mc = x
        sc = 0.0
        for j in range(per):
            x = u[k, r, members[k, c, j]] - mc
            e = 1.0 if x == 0.0 else math.exp(x)
            q[k, c, j] = e
            sc += e
        if full:
            for j in range(per):
                q[k, c, j] /= sc
        x = mc - top
        pc = sc if x == 0.0 else sc * math.exp(x)
        pi[k, c] = pc
        Z += pc
    for c in range(n_own):
        pi[k, c] /= Z
    if full:
        for c in range(n_own):
            for j in range(per):
                p[k, members[k, c, j]] = pi[k, c] * q[k, c, j]
    return True


@njit(inline="always")
def _extra_features(code, G, bv, mv, S, n, n_local, independent, fidx, fval, row):
    """The critic features after ``b`` in ``xi(b)``, sparse: ``fidx[row, :m]``, ``fval[row, :m]``.

    Twin of :func:`decpomdp.learning.reference.value_features` (the non-zero entries of its
    vector past ``b``, indices into ``v``): ``bv (S,)`` the belief, ``mv (n, Xmax)`` its
    marginals (independent tracking). ``code`` is ``ValueFeatures.QUADRATIC`` (products of
    the entries over the support: ``b ⊗ b``'s upper triangle, or each marginal's and, with
    three agents or more, each pair's) or ``ValueFeatures.HAT`` (``G`` hat values per entry,
    at most two non-zero). Returns ``m``.
    """
    m = 0
    base = S
    parts = n if independent else 1
    if code == ValueFeatures.HAT:
        for j in range(parts):
            size = n_local[j] if independent else S
            for x in range(size):
                y = mv[j, x] if independent else bv[x]
                y = min(max(y, 0.0), 1.0)
                pos = y * (G - 1)
                g = min(int(math.floor(pos)), G - 2)
                frac = pos - g
                lo = 1.0 - frac
                if lo != 0.0:
                    fidx[row, m] = base + x * G + g
                    fval[row, m] = lo
                    m += 1
                if frac != 0.0:
                    fidx[row, m] = base + x * G + g + 1
                    fval[row, m] = frac
                    m += 1
            base += size * G
        return m
    for j in range(parts):
        size = n_local[j] if independent else S
        for x1 in range(size):
            y1 = mv[j, x1] if independent else bv[x1]
            if y1 != 0.0:
                # row x1 of the upper triangle starts at x1 size - x1 (x1 - 1) / 2
                off = base + x1 * size - (x1 * (x1 - 1)) // 2 - x1
                for x2 in range(x1, size):
                    y2 = mv[j, x2] if independent else bv[x2]
                    if y2 != 0.0:
                        fidx[row, m] = off + x2
                        fval[row, m] = y1 * y2
                        m += 1
        base += size * (size + 1) // 2
    if independent and n >= 3:
        for j in range(n):
            for l2 in range(j + 1, n):
                for x1 in range(n_local[j]):
                    y1 = mv[j, x1]
                    if y1 != 0.0:
                        for x2 in range(n_local[l2]):
                            y2 = mv[l2, x2]
                            if y2 != 0.0:
                                fidx[row, m] = base + x1 * n_local[l2] + x2
                                fval[row, m] = y1 * y2
                                m += 1
                base += n_local[j] * n_local[l2]
    return m

