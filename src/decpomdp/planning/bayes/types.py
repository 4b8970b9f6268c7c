"""Lossless clustering of a stage's types (Oliehoek, Spaan, Amato and Whiteson, JAIR 46
(2013), section 4.1): two histories of an agent whose conditional distributions over
(state, the others' types) are equal are merged into one type. GMAA*-ICE
(:mod:`decpomdp.planning.exact.gmaa`) and FB-HSVI (:mod:`decpomdp.planning.occupancy`)
both keep their stages in clustered types.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cluster_types"]

#: Types with probability below this fraction of the stage's mass are dropped.
_PRUNE = 1e-14
#: Decimals to which conditional distributions are rounded before comparison.
_CLUSTER_DECIMALS = 10


def cluster_types(P: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Lossless clustering of a stage's types (JAIR 2013, section 4.1).

    Parameters
    ----------
    P : (m_1, ..., m_n, S) float64
        Joint distribution over the agents' (unclustered) types and the state.

    Returns
    -------
    (P', relabel) : the clustered joint distribution ``(n_1, ..., n_n, S)`` and, per
        agent, ``relabel[k] (m_k,)`` mapping each old type to its cluster (``-1``:
        probability zero, dropped).
    """
    n = P.ndim - 1
    relabel = [np.arange(P.shape[k]) for k in range(n)]
    total = float(P.sum())
    changed, first = True, True
    while changed:
        changed = False
        for k in range(n):
            X = np.moveaxis(P, k, 0)
            shape = X.shape
            X = X.reshape(shape[0], -1)
            w = X.sum(axis=1)
            alive = np.nonzero(w > _PRUNE * total)[0]
            cond = np.round(X[alive] / w[alive, None], _CLUSTER_DECIMALS) + 0.0  # no -0.0
            # equal rounded rows, numbered in order of their first member (stable labels);
            # a dict of row bytes is much faster than np.unique(axis=0) on a few hundred rows
            seen: dict[bytes, int] = {}
            groups = np.fromiter(
                (seen.setdefault(row.tobytes(), len(seen)) for row in cond),
                dtype=np.int64,
                count=cond.shape[0],
            )
            first_index = np.arange(len(seen))  # only its size is used below
            if first_index.size == shape[0] and not first:
                continue
            merged = np.zeros((first_index.size, X.shape[1]))
            np.add.at(merged, groups, X[alive])
            step = np.full(shape[0], -1, dtype=np.int64)
            step[alive] = groups
            relabel[k] = np.where(relabel[k] >= 0, step[np.maximum(relabel[k], 0)], -1)
            P = np.moveaxis(merged.reshape((first_index.size,) + shape[1:]), 0, k)
            if first_index.size < shape[0]:
                changed = True
        first = False
    return P, relabel
