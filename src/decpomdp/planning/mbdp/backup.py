"""The backup of MBDP's selection at one belief: every candidate tree pair, never formed.

At stage ``t``, agent ``k``'s candidates are every action with every map
``z^k -> q'`` onto the trees kept at ``t + 1``; the joint candidate ``q`` has the value
``b . V_t(q)`` at a belief ``b`` (:mod:`decpomdp.planning.mbdp.planner`'s equation). One
*belief backup* (the unit of MBDP's work budget) is :func:`select` at one belief:
:func:`backup` forms ``G[a, z, q'] = gamma sum_y P(y, z | b, a) V_{t+1}(q')[y]`` and
``r[a] = b . R[a]``; :func:`search` finds ``argmax_q b . V_t(q)`` by enumerating the
maps of all agents but the last, whose best map is a per-observation argmax (the value
is a sum over its observations of terms that each depend on one branch), so a belief
costs ``|A| prod_{k<n} K^{|Z^k|} |Z| K`` instead of ``prod_k |A^k| K^{|Z^k|}``;
:func:`complete` is IMBDP's local search; :func:`stage_values` gives the value vectors
of the trees a stage keeps.

These are the planner's internals (their names are public only so that the sibling
modules and the tests can use them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from decpomdp.budget import array_bytes
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table
from decpomdp.planning.policies.evaluate import joint_action_table

__all__ = [
    "Problem",
    "Backup",
    "backup",
    "search",
    "complete",
    "select",
    "stage_values",
    "mapping_table",
    "enumeration_bytes",
    "branch_values",
]


class Problem:
    """The arrays one MBDP run reads, with its joint-index tables."""

    def __init__(self, model: DecPOMDP, gamma: float):
        self.m = model
        self.gamma = gamma
        self.n = model.n_agents
        self.A, self.Z, self.S = model.n_actions, model.n_observations, model.n_states
        self.T, self.O, self.R = np.asarray(model.T), np.asarray(model.O), np.asarray(model.R)
        self.ja = joint_action_table(self.A)
        self.ac = component_table(self.A)  # (|A|, n)
        self.zc = component_table(self.Z)  # (|Z|, n)


def mapping_table(K: int, Zk: int, searched: np.ndarray) -> np.ndarray:
    """``(K^{|searched|}, Zk)``: every map of the searched observations onto ``K`` trees.

    Observations not in ``searched`` map to the default tree 0.
    """
    table = np.zeros((K ** len(searched), Zk), dtype=np.int64)
    if len(searched):
        table[:, searched] = component_table((K,) * len(searched))
    return table


def enumeration_bytes(K_next: tuple[int, ...], Z: tuple[int, ...], n_searched: list[int]) -> int:
    """Bytes of the largest array :func:`search` forms for one joint action."""
    n = len(Z)
    M, worst = 1, 0
    for k in range(n - 1):
        Mk = K_next[k] ** n_searched[k]
        rest = int(np.prod(Z[k + 1 :])) * int(np.prod(K_next[k + 1 :]))
        worst = max(worst, array_bytes((M, Mk, Z[k], rest)))
        M *= Mk
    return worst + array_bytes((max(M, 1), Z[-1], K_next[-1]))


def branch_values(G: np.ndarray, maps: list[np.ndarray], k: int, Z: tuple[int, ...]) -> np.ndarray:
    """``(|Z^k|, K^k)``: agent ``k``'s value of each subtree per own observation, others fixed.

    ``G (Z^1..Z^n, K^1..K^n)``: the continuation value of each joint observation and joint
    next tree; ``maps[j] (|Z^j|,)`` the other agents' maps.
    """
    n = len(Z)
    out = np.zeros((Z[k], G.shape[n + k]))
    for z in np.ndindex(*Z):
        idx = tuple(z) + tuple(slice(None) if j == k else int(maps[j][z[j]]) for j in range(n))
        out[z[k]] += G[idx]
    return out


@dataclass
class Backup:
    """One belief's backup quantities: ``G (|A|, |Z|, prod K')`` continuations, ``r (|A|,)``."""

    b: np.ndarray
    G: np.ndarray
    r: np.ndarray
    pz: np.ndarray  # (|A|, |Z|): P(z | b, a), for IMBDP's most likely observations


def backup(P: Problem, b: np.ndarray, Vn: np.ndarray) -> Backup:
    """``G[a, z, q'] = gamma sum_y P(y, z | b, a) V_{t+1}(q')[y]`` and ``r[a] = b . R[a]``."""
    pred = np.einsum("s,asy->ay", b, P.T)  # (A, S): P(y | b, a)
    W = pred[:, :, None] * P.O  # (A, S, Z): P(y, z | b, a)
    G = P.gamma * np.einsum("ayz,qy->azq", W, Vn.reshape(-1, P.S))
    return Backup(b, G, P.R @ b, W.sum(axis=1))


def _sum_over_maps(Xm: np.ndarray, searched: np.ndarray) -> np.ndarray:
    """``Y[m * M_j + r] = sum_z Xm[m, z, map_r(z)]`` for every map ``r`` of :func:`mapping_table`.

    ``Xm (M, Z_j, K_j, rest...)``. The maps are a Cartesian product over the searched
    observations (the others at tree 0), so the sums are built by broadcasting, one
    observation at a time, without gathering ``Z_j`` copies.
    """
    M, Zj = Xm.shape[0], Xm.shape[1]
    rest = Xm.shape[3:]
    others = np.setdiff1d(np.arange(Zj), searched)
    acc = Xm[:, others, 0].sum(axis=1)[:, None]  # (M, 1, rest...)
    for z in searched:
        acc = acc[:, :, None] + Xm[:, z][:, None]  # (M, P, K_j, rest...)
        acc = acc.reshape((M, -1) + rest)
    return acc.reshape((-1,) + rest)


def search(
    P: Problem,
    bk: Backup,
    K_next: tuple[int, ...],
    max_obs: int | None,
    first: int = 0,
) -> tuple[float, np.ndarray, list[np.ndarray], np.ndarray, np.ndarray]:
    """The best joint candidate at a belief, and agent ``first``'s value of each candidate.

    The agents are enumerated in the order ``first``, then the others; the last of that
    order best-responds per observation (module docstring). With ``max_obs`` (IMBDP) the
    enumerated agents search only their ``max_obs`` most likely observations under each
    joint action, the others at the default tree 0.

    Returns
    -------
    value, actions (n,), maps (one ``(|Z^k|,)`` per agent) : the best joint candidate
        (before IMBDP's completion, :func:`complete`).
    codes, values : ``(C,)`` agent ``first``'s searched candidates, coded
        ``a * K'^{|Z|} + ravel(map)``, and the best value of each with the others' best.
    """
    n = P.n
    order = [first] + [k for k in range(n) if k != first]
    Z = tuple(P.Z[k] for k in order)
    Kn = tuple(K_next[k] for k in order)
    perm = order + [n + k for k in order]
    restricted = max_obs is not None and any(max_obs < Z[j] for j in range(n - 1))
    full = [mapping_table(Kn[j], Z[j], np.arange(Z[j])) for j in range(n - 1)]
    best_val, best = -math.inf, None
    codes, values = [], []
    for a in range(bk.G.shape[0]):
        G = bk.G[a].reshape(P.Z + K_next).transpose(perm)
        if restricted:
            tables, searched_sets = _likely_maps(bk.pz[a], P.Z, order, Kn, int(max_obs or 0))
        else:
            tables, searched_sets = full, [np.arange(Z[j]) for j in range(n - 1)]
        X = G[None]
        for j in range(n - 1):
            Xm = np.moveaxis(X, 1 + (n - j), 2)  # (M, Z_j, K_j, Z_{j+1}.., K_{j+1}..)
            X = _sum_over_maps(Xm, searched_sets[j])  # (M * M_j, Z_{j+1}.., K_{j+1}..)
        last = bk.r[a] + X.max(axis=2).sum(axis=1)  # (M,): the last agent's best map each
        i = int(np.argmax(last))
        acts = P.ac[a][order]
        if n > 1:
            rows = np.unravel_index(i, [t.shape[0] for t in tables])
            maps = [tables[j][rows[j]] for j in range(n - 1)]
            per_first = last.reshape(tables[0].shape[0], -1).max(axis=1)
            first_maps = tables[0]
        else:
            maps, per_first = [], last
            first_maps = X[0].argmax(axis=1)[None]
        maps = maps + [X[i].argmax(axis=1).astype(np.int64)]
        codes.append(acts[0] * Kn[0] ** Z[0] + np.ravel_multi_index(first_maps.T, (Kn[0],) * Z[0]))
        values.append(per_first)
        if last[i] > best_val:
            best_val, best = float(last[i]), (acts, maps)
    assert best is not None
    out_acts, out_maps = _in_agent_order(order, *best)
    return best_val, out_acts, out_maps, np.concatenate(codes), np.concatenate(values)


def _likely_maps(
    pz: np.ndarray, Z: tuple[int, ...], order: list[int], Kn: tuple[int, ...], max_obs: int
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """IMBDP's maps of the enumerated agents (all but the last of ``order``) under one action.

    ``pz (|Z|,)``: ``P(z | b, a)``; agent ``order[j]`` searches its ``max_obs`` most likely
    own observations (ties: the lower index first) and maps the others to tree 0.
    Returns the map tables (:func:`mapping_table`) and the searched observations.
    """
    n = len(order)
    pz = pz.reshape(Z).transpose(order)
    tables, searched_sets = [], []
    for j in range(n - 1):
        Zj = Z[order[j]]
        marg = pz.sum(axis=tuple(i for i in range(n) if i != j))
        searched = np.sort(np.argsort(-marg, kind="stable")[: min(max_obs or Zj, Zj)])
        tables.append(mapping_table(Kn[j], Zj, searched))
        searched_sets.append(searched)
    return tables, searched_sets


def _in_agent_order(
    order: list[int], acts: np.ndarray, maps: list[np.ndarray]
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The actions and maps of a candidate enumerated in ``order``, back in agent order."""
    out_acts = np.empty(len(order), dtype=np.int64)
    out_maps: list[np.ndarray] = [np.empty(0, np.int64)] * len(order)
    for j, k in enumerate(order):
        out_acts[k], out_maps[k] = acts[j], np.asarray(maps[j], dtype=np.int64).copy()
    return out_acts, out_maps


def complete(
    P: Problem, bk: Backup, K_next: tuple[int, ...], acts: np.ndarray, maps: list[np.ndarray]
) -> list[np.ndarray]:
    """IMBDP's completion: each agent in turn gives each branch its best subtree, others fixed.

    One pass of coordinate ascent over the agents' maps for the joint action ``acts``
    (never lowers the joint value at the belief).
    """
    a = int(P.ja[tuple(acts)])
    G = bk.G[a].reshape(P.Z + K_next)
    maps = [m.copy() for m in maps]
    for k in range(P.n):
        maps[k] = branch_values(G, maps, k, P.Z).argmax(axis=1).astype(np.int64)
    return maps


def _decode(code: int, Kn: int, Zk: int) -> tuple[int, ...]:
    """Inverse of the candidate code of :func:`search`: ``(action, map...)``."""
    a, rest = divmod(int(code), Kn**Zk)
    return (a,) + tuple(int(x) for x in np.unravel_index(rest, (Kn,) * Zk))


def select(
    P: Problem,
    b: np.ndarray,
    Vn: np.ndarray,
    max_obs: int | None,
    K: int,
    keep_all: list[bool],
    chosen: list[dict[tuple, int]],
    distinct: bool,
) -> None:
    """Add to each agent's kept trees (``chosen[k]``, tree -> index) its tree for belief ``b``.

    MBDP's rule: agent ``k`` keeps its component of the best joint candidate at ``b``. With
    ``distinct``, an agent whose component is already kept keeps instead its best candidate
    not yet kept (valued with the others' best response at ``b``), so repeated beliefs still
    fill the ``K`` trees.
    """
    K_next = Vn.shape[:-1]
    imbdp = max_obs is not None and max_obs < max(P.Z)
    bk = backup(P, b, Vn)
    _, acts, maps, codes0, vals0 = search(P, bk, K_next, max_obs)
    if imbdp:
        maps = complete(P, bk, K_next, acts, maps)
    for k in range(P.n):
        if keep_all[k] or len(chosen[k]) >= K:
            continue
        tree = (int(acts[k]),) + tuple(int(x) for x in maps[k])
        if tree not in chosen[k]:
            chosen[k][tree] = len(chosen[k])
            continue
        if not distinct:
            continue
        codes, vals = (codes0, vals0) if k == 0 else search(P, bk, K_next, max_obs, k)[3:]
        for code in codes[np.argsort(-vals, kind="stable")]:
            cand = _decode(code, K_next[k], P.Z[k])
            if imbdp:  # complete the searched candidate against the best joint's partners
                other = acts.copy()
                other[k] = cand[0]
                trial = [m.copy() for m in maps]
                trial[k] = np.array(cand[1:], dtype=np.int64)
                cand = (cand[0],) + tuple(int(x) for x in complete(P, bk, K_next, other, trial)[k])
            if cand not in chosen[k]:
                chosen[k][cand] = len(chosen[k])
                break


def stage_values(P: Problem, actions: list[np.ndarray], maps: list[np.ndarray], Vn: np.ndarray):
    """``(K^1, ..., K^n, S)``: value vectors of every kept joint tree of a stage (eq. above)."""
    sizes = tuple(a.size for a in actions)
    grid = component_table(sizes)  # (Q, n)
    a = P.ja[tuple(actions[k][grid[:, k]] for k in range(P.n))]  # (Q,)
    K_next = Vn.shape[:-1]
    nq = np.ravel_multi_index(
        tuple(maps[k][grid[:, k][:, None], P.zc[None, :, k]] for k in range(P.n)), K_next
    )  # (Q, Z)
    Vflat = Vn.reshape(-1, P.S)
    V = np.empty((grid.shape[0], P.S))
    for action in np.unique(a):
        rows = np.flatnonzero(a == action)
        cont = np.einsum("yz,qzy->qy", P.O[action], Vflat[nq[rows]])  # (rows, S)
        V[rows] = P.R[action] + P.gamma * cont @ P.T[action].T
    return V.reshape(sizes + (P.S,))
