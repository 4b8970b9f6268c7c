"""MBDP's best-response sweeps: one agent's trees rebuilt against the others' fixed trees.

After the MBDP passes, :func:`improve` runs rounds of sweeps; in each round every agent
in turn rebuilds all its trees (:func:`best_response_sweep`) and the sweep is kept only
when it raises the exact value of the joint policy (:func:`~decpomdp.planning.
mbdp_policy.evaluate_mbdp`). A sweep is bottom-up, as MBDP, but selects at the
*multiagent* beliefs of the policy's own execution: at stage ``t`` a belief is
``B(s, q^{-k})``, the distribution over the state and the others' joint tree given agent
``k``'s tree at ``t - 1`` and its last observation (from the occupancy of
:func:`~decpomdp.planning.mbdp.policy.occupancy`; stage 0: ``b0`` and the others' start
trees). At each, agent ``k`` keeps its best tree ``(a^k, z^k -> q')`` against the others'
trees, whose value is separable per own observation (Nair et al., IJCAI 2003: JESP's best
response, restricted to ``K`` trees per stage). Each belief is one *belief backup*, the
unit of MBDP's work budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from decpomdp.budget import BudgetExceeded
from decpomdp.models.joint import component_table
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.mbdp.backup import Problem
from decpomdp.planning.mbdp.policy import MBDPPolicy, evaluate_mbdp, occupancy

__all__ = ["improve", "best_response_sweep"]


def improve(
    P: Problem,
    policy: MBDPPolicy,
    value: float,
    max_trees: int,
    rounds: int,
    meter: Meter | None = None,
) -> tuple[MBDPPolicy, float, int, str | None]:
    """Up to ``rounds`` rounds of best-response sweeps over the agents (two or more).

    Parameters
    ----------
    P : Problem
        The run's arrays and flat model (:class:`~decpomdp.planning.mbdp.backup.Problem`).
    policy : MBDPPolicy
        The policy to improve, of exact value ``value``.
    value : float
    max_trees : int
        ``K``: beliefs, and so at most trees, per stage of a sweep.
    rounds : int
        The most rounds; they stop early when a round improves nothing.
    meter : Meter, optional
        Spends one unit per belief; when a budget runs out the sweep in progress is
        dropped (the policy so far is kept).

    Returns
    -------
    policy, value : the best policy and its exact value.
    rounds_done : int
        Rounds completed.
    budget : str or None
        The budget that stopped the sweeps (``"work"``, ``"time"``, ``"memory"``), else None.
    """
    done = 0
    try:
        for _ in range(rounds):
            improved = False
            for k in range(P.n):
                candidate = best_response_sweep(P, policy, k, max_trees, meter)
                cand_value = evaluate_mbdp(P.m, candidate, P.gamma)
                # a relative margin: a sweep that only reorders equal trees is no gain
                if cand_value > value + 1e-12 * max(1.0, abs(value)):
                    policy, value, improved = candidate, cand_value, True
            done += 1
            if not improved:
                break
    except BudgetExceeded as error:
        return policy, value, done, error.budget
    return policy, value, done, None


@dataclass
class _Others:
    """The other agents' joint trees of one stage, as agent ``k`` sees them.

    ``joint[a^k, qo]``: the joint action of agent ``k``'s action with the others' joint
    tree ``qo`` (their trees in ``grid[qo]``, the last agent fastest); ``next[qo, zo]``:
    the others' joint tree of the next stage after their joint observation ``zo``
    (``None`` at the last stage).
    """

    grid: np.ndarray  # (Qo, n - 1)
    joint: np.ndarray  # (A^k, Qo)
    next: np.ndarray | None  # (Qo, |Z^-k|)


def _others_at(P: Problem, policy: MBDPPolicy, k: int, t: int) -> _Others:
    """The others' joint trees of stage ``t`` (:class:`_Others`)."""
    others = [j for j in range(P.n) if j != k]
    sizes = policy.n_trees(t)
    grid = component_table(tuple(sizes[j] for j in others))  # (Qo, n - 1)
    index: list = [None] * P.n
    index[k] = np.arange(P.A[k])[:, None]
    for i, j in enumerate(others):
        index[j] = policy.actions[t][j][grid[:, i]][None, :]
    joint = P.ja[tuple(index)]  # broadcast to (A^k, Qo): the one joint-action assembly
    nxt = None
    if t + 1 < policy.horizon:
        zc = component_table(tuple(P.Z[j] for j in others))  # (|Z^-k|, n - 1)
        nxt = np.ravel_multi_index(
            tuple(
                policy.next[t][j][grid[:, i][:, None], zc[None, :, i]] for i, j in enumerate(others)
            ),
            tuple(policy.n_trees(t + 1)[j] for j in others),
        )
    return _Others(grid, joint, nxt)


def _own_observation(P: Problem, a: int, k: int) -> np.ndarray:
    """``(S, |Z^k|, |Z^-k|)``: ``O[a, y, z]`` with agent ``k``'s observation apart."""
    return np.moveaxis(P.O[a].reshape((P.S,) + P.Z), 1 + k, 1).reshape(P.S, P.Z[k], -1)


def best_response_sweep(
    P: Problem, policy: MBDPPolicy, k: int, max_trees: int, meter: Meter | None = None
) -> MBDPPolicy:
    """Agent ``k``'s trees rebuilt as best responses to the others' fixed trees (one sweep).

    Bottom-up over the stages (module docstring); at stage ``t`` agent ``k`` keeps, at each
    of the ``max_trees`` most probable beliefs ``B(s, q^-k)`` of the policy's execution, its
    best tree against the others' trees. The others' trees are unchanged; agent ``k``
    starts in its tree 0 (the one chosen at ``b0``). Needs two or more agents.

    Parameters
    ----------
    P : Problem
    policy : MBDPPolicy
    k : int
        The agent that responds.
    max_trees : int
    meter : Meter, optional
        Ticked once per belief (one belief backup).

    Returns
    -------
    MBDPPolicy
        ``policy`` with agent ``k``'s trees replaced.
    """
    H = policy.horizon
    occ = [Pt.copy() for _, Pt, _ in occupancy(P.m, policy)]
    new_acts: list[np.ndarray] = [np.empty(0, np.int64)] * H
    new_maps: list[np.ndarray] = [np.empty((0, P.Z[k]), np.int64)] * H
    V_next = None  # (K^k_{t+1}, Qo_{t+1}, S): values of (new tree, others' joint tree)
    for t in range(H - 1, -1, -1):
        others = _others_at(P, policy, k, t)
        if t == 0:
            B = [_start_belief(P, policy, k, others)]
        else:
            B = _reached_beliefs(P, policy, k, t, occ[t - 1], max_trees)
        chosen: dict[tuple, int] = {}
        for Bq in B:
            if meter is not None:
                meter.tick("sweeping best responses")
            chosen.setdefault(_best_tree(P, k, Bq, others, V_next), len(chosen))
        trees = np.array(list(chosen), dtype=np.int64).reshape(-1, 1 + P.Z[k])
        new_acts[t], new_maps[t] = trees[:, 0], trees[:, 1:]
        V_next = _tree_values(P, k, trees, others, V_next)
    actions = [list(stage) for stage in policy.actions]
    nexts = [list(stage) for stage in policy.next]
    for t in range(H):
        actions[t][k] = new_acts[t]
        if t < H - 1:
            nexts[t][k] = new_maps[t]
    start = list(policy.start)
    start[k] = 0
    return MBDPPolicy(actions, nexts, start, policy.n_actions, policy.n_observations)


def _start_belief(P: Problem, policy: MBDPPolicy, k: int, others: _Others) -> np.ndarray:
    """``(Qo, S)``: stage 0's belief, ``b0`` at the others' start trees."""
    sizes = policy.n_trees(0)
    Qo_sizes = tuple(sizes[j] for j in range(P.n) if j != k)
    B = np.zeros((len(others.grid), P.S))
    B[np.ravel_multi_index(tuple(policy.start[j] for j in range(P.n) if j != k), Qo_sizes)] = P.m.b0
    return B


def _reached_beliefs(
    P: Problem, policy: MBDPPolicy, k: int, t: int, occ_prev: np.ndarray, max_trees: int
) -> list[np.ndarray]:
    """The ``max_trees`` most probable beliefs ``B(s, q^-k)`` of stage ``t >= 1``.

    One per agent ``k``'s tree ``q^k`` of stage ``t - 1`` and own observation ``z^k``:
    ``B(y, q') ∝ sum_{qo, s, zo : next(qo, zo) = q'} P_{t-1}(q^k, qo, s) T[a, s, y]
    O[a, y, (z^k, zo)]``, ``a`` the joint action of ``q^k`` and ``qo``.
    """
    S = P.S
    prev = policy.n_trees(t - 1)
    Pp = occ_prev.reshape(prev + (S,))
    Pp = np.moveaxis(Pp, k, 0).reshape(prev[k], -1, S)  # (K^k_{t-1}, Qo_{t-1}, S)
    before = _others_at(P, policy, k, t - 1)
    assert before.next is not None
    Qo = int(np.prod([n for j, n in enumerate(policy.n_trees(t)) if j != k]))
    cands, mass = [], []
    for qk in range(prev[k]):
        ak = policy.actions[t - 1][k][qk]
        for zk in range(P.Z[k]):
            Bq = np.zeros((Qo, S))
            for qo in range(len(before.grid)):
                w = Pp[qk, qo]
                if not w.any():
                    continue
                a = int(before.joint[ak, qo])
                Oa = _own_observation(P, a, k)[:, zk]  # (S, |Z^-k|)
                pred = w @ P.T[a]  # (S,)
                np.add.at(Bq, before.next[qo], (pred[:, None] * Oa).T)
            m = Bq.sum()
            if m > 1e-12:
                cands.append(Bq / m)
                mass.append(m)
    order = np.argsort(-np.array(mass), kind="stable")[:max_trees]
    return [cands[i] for i in order]


def _best_tree(
    P: Problem, k: int, Bq: np.ndarray, others: _Others, V_next: np.ndarray | None
) -> tuple[int, ...]:
    """Agent ``k``'s best tree ``(a^k, map...)`` at the belief ``Bq (Qo, S)``.

    For each own action, the value is ``r + sum_{z^k} max_c G[z^k, c]`` with
    ``G[z^k, c] = gamma sum_{qo, y, zo} P(y | Bq[qo], a) O[a, y, (z^k, zo)]
    V_next[c, next(qo, zo), y]``: the best subtree ``c`` per own observation.
    """
    best_val, best_tree = -math.inf, None
    live = np.flatnonzero(Bq.any(axis=1)).tolist()
    for ak in range(P.A[k]):
        r = 0.0
        G = np.zeros((P.Z[k], 1 if V_next is None else V_next.shape[0]))
        for qo in live:
            a = int(others.joint[ak, qo])
            r += float(Bq[qo] @ P.R[a])
            if V_next is None:
                continue
            assert others.next is not None
            pred = Bq[qo] @ P.T[a]  # (S,)
            Vsel = V_next[:, others.next[qo], :]  # (C, |Z^-k|, S)
            G += P.gamma * np.einsum("y,yzo,coy->zc", pred, _own_observation(P, a, k), Vsel)
        maps = G.argmax(axis=1)
        val = r + float(G.max(axis=1).sum())
        if val > best_val:
            best_val, best_tree = val, (ak,) + tuple(int(x) for x in maps)
    assert best_tree is not None
    return best_tree


def _tree_values(
    P: Problem, k: int, trees: np.ndarray, others: _Others, V_next: np.ndarray | None
) -> np.ndarray:
    """``(C, Qo, S)``: the value vector of each new tree of agent ``k`` with each others'
    joint tree, ``R[a] + gamma T[a] sum_{z} O[a, ., z] V_next[tree(z^k), next(qo, zo)]``."""
    Vt = np.empty((len(trees), len(others.grid), P.S))
    for c, tree in enumerate(trees):
        for qo in range(len(others.grid)):
            a = int(others.joint[tree[0], qo])
            v = np.array(P.R[a], dtype=float)
            if V_next is not None:
                assert others.next is not None
                Vsel = V_next[tree[1:]][:, others.next[qo], :]  # (Zk, |Z^-k|, S)
                v = v + P.gamma * P.T[a] @ np.einsum("yzo,zoy->y", _own_observation(P, a, k), Vsel)
            Vt[c, qo] = v
    return Vt
