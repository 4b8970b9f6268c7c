"""GMAA*-ICE: exact finite-horizon planning with lossless clustering and incremental expansion.

Implements Oliehoek, Spaan, Amato and Whiteson, "Incremental clustering and
expansion for faster optimal planning in Dec-POMDPs", JAIR 46 (2013):

- **GMAA*** (section 3): A* over partial joint policies ``phi^t = (delta^0, ...,
  delta^{t-1})``. Choosing ``delta^t`` given ``phi^t`` is a collaborative Bayesian
  game (BG) whose types are the agents' observation histories and whose payoffs
  are ``P(theta^t) Q^{H-t}(b_theta, a)`` for an admissible heuristic ``Q``
  (:mod:`decpomdp.planning.heuristics`); a child's value
  ``V^{0..t-1}(phi^t) + gamma^t sum_theta P(theta) Q(b_theta, delta^t(theta))``
  bounds every completion of ``phi^{t+1}`` from above.
- **Lossless clustering** (section 4): two histories of an agent whose
  conditional distributions over (state, the others' types) are equal are
  merged into one type; this is lossless for the optimal value, and is what keeps
  Dec-Tiger's BGs small (histories with equal counts of hear-left / hear-right).
  It is applied for each agent in turn until nothing merges.
- **Incremental expansion** (section 5): a node's children are generated one
  at a time in decreasing order of value (:class:`BGEnumerator`); the parent
  stays open with the bound of its best ungenerated child.
- The last stage's BG has the immediate reward as payoff, so its best solution
  completes the policy exactly (section 3.2); it updates the incumbent (lower
  bound) and nodes whose bound does not exceed it are pruned.

The search stops when no open node can beat the incumbent (optimal), or at the
time limit, returning the incumbent and the best open bound.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table
from decpomdp.planning._blas import blas_single_threaded
from decpomdp.planning.bayesian_game import BGEnumerator
from decpomdp.planning.evaluate import evaluate_policy, joint_action_table
from decpomdp.planning.heuristics import Heuristic, choose_heuristic
from decpomdp.planning.policy_tree import JointPolicy
from decpomdp.planning.result import PlanResult

__all__ = ["gmaa_ice", "cluster_types"]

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
            cond = np.round(X[alive] / w[alive, None], _CLUSTER_DECIMALS)
            _, first_index, inverse = np.unique(
                cond, axis=0, return_index=True, return_inverse=True
            )
            inverse = inverse.reshape(-1)
            if first_index.size == shape[0] and not first:
                continue
            # keep clusters in order of their first member, so labels are stable
            rank = np.empty(first_index.size, dtype=np.int64)
            rank[np.argsort(first_index, kind="stable")] = np.arange(first_index.size)
            groups = rank[inverse]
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


class _Node:
    """A partial joint policy ``phi^t``; expanded nodes hold their stage-``t`` BG."""

    __slots__ = (
        "t",
        "base",
        "bound",
        "parent",
        "beta",
        "P",
        "maps",
        "bg",
        "reward",
        "u_shape",
    )

    def __init__(self, t: int, base: float, bound: float, parent: _Node | None, beta):
        self.t, self.base, self.bound, self.parent, self.beta = t, base, bound, parent, beta
        # set when the node is expanded (``_Search._build``), released when it is done
        self.P: Any = None  # (n_1, ..., n_n, S) joint distribution over types and states
        self.maps: Any = None  # per agent: observation history -> type (-1: impossible)
        self.bg: Any = None  # BGEnumerator over the stage's BG policies
        self.reward: Any = None  # (n_joint_types, A): P(theta) R(b_theta, a)


class _Search:
    def __init__(self, model: DecPOMDP, horizon: int, gamma: float, heuristic: str):
        self.m, self.H, self.gamma = model, horizon, gamma
        self.kind = choose_heuristic(model) if heuristic == "auto" else heuristic
        self.Q = Heuristic(model, gamma, self.kind)
        self.ja = joint_action_table(model.n_actions)
        self.n = model.n_agents
        self.incumbent = -np.inf
        self.best: Any = None  # (last-stage node, its BG policy) of the incumbent
        self.stats: dict[str, Any] = {
            "nodes_expanded": 0,
            "children_generated": 0,
            "last_stage_bgs": 0,
            "max_types": [0] * self.n,
            "heuristic": self.kind,
            "max_open": 0,
        }

    # -- building a node's Bayesian game ------------------------------------
    def _joint_actions(self, beta: tuple[np.ndarray, ...], sizes: tuple[int, ...]) -> np.ndarray:
        tcomp = component_table(sizes)
        return self.ja[tuple(beta[k][tcomp[:, k]] for k in range(self.n))]

    def _build(self, node: _Node) -> None:
        m = self.m
        if node.parent is None:
            P = m.b0.reshape((1,) * self.n + (m.n_states,)).astype(float)
            maps = [np.zeros(1, dtype=np.int64) for _ in range(self.n)]
        else:
            parent = node.parent
            Pp = parent.P
            sizes = Pp.shape[:-1]
            flat = Pp.reshape(-1, m.n_states)
            a = self._joint_actions(node.beta, sizes)
            nxt = np.empty((flat.shape[0], m.n_states, m.n_joint_observations))
            for action in np.unique(a):
                rows = a == action
                nxt[rows] = (flat[rows] @ m.T[action])[:, :, None] * m.O[action][None]
            # joint observations unravel C-order, last agent fastest (models.joint)
            X = nxt.reshape(tuple(sizes) + (m.n_states,) + tuple(m.n_observations))
            axes = []
            for k in range(self.n):
                axes += [k, self.n + 1 + k]
            X = X.transpose(axes + [self.n])
            X = X.reshape(
                tuple(sizes[k] * m.n_observations[k] for k in range(self.n)) + (m.n_states,)
            )
            P, relabel = cluster_types(X)
            maps = []
            for k in range(self.n):
                Zk = m.n_observations[k]
                old, z = np.divmod(np.arange(parent.maps[k].size * Zk), Zk)
                prev = parent.maps[k][old]
                pre = np.where(prev >= 0, prev * Zk + z, -1)  # history extension, as in policy_tree
                maps.append(np.where(pre >= 0, relabel[k][np.maximum(pre, 0)], -1))
        node.P, node.maps = P, maps
        for k in range(self.n):
            self.stats["max_types"][k] = max(self.stats["max_types"][k], P.shape[k])
        flat = P.reshape(-1, m.n_states)
        prob = flat.sum(axis=1)
        node.reward = flat @ m.R.T  # P(theta) R(b_theta, a)
        k_left = self.H - node.t
        if k_left == 1:
            u = node.reward
        else:
            u = np.zeros_like(node.reward)
            live = prob > 0
            u[live] = prob[live, None] * self.Q(flat[live] / prob[live, None], k_left)
        node.bg = BGEnumerator(u, P.shape[:-1], m.n_actions, type_weights=prob)
        self.stats["nodes_expanded"] += 1

    def _threshold(self, node: _Node) -> float:
        scale = self.gamma**node.t
        if not np.isfinite(self.incumbent) or scale == 0.0:
            return -np.inf
        return (self.incumbent - node.base) / scale - 1e-12 * max(1.0, abs(self.incumbent))

    def step(self, node: _Node) -> _Node | None:
        """Generate ``node``'s next child (or complete the policy at the last stage)."""
        if node.bg is None:
            self._build(node)
        scale = self.gamma**node.t
        if node.t == self.H - 1:
            found = node.bg.best(self._threshold(node))
            self.stats["last_stage_bgs"] += 1
            # the best completion is all a last-stage node is needed for
            node.bg, node.P, node.bound = None, None, -np.inf
            if found is not None:
                value = node.base + scale * found[0]
                if value > self.incumbent:
                    self.incumbent, self.best = value, (node, found[1])
            return None
        found = node.bg.next(self._threshold(node))
        if found is None:
            node.bg, node.P, node.bound = None, None, -np.inf
            return None
        score, beta = found
        a = self._joint_actions(beta, node.P.shape[:-1])
        base = node.base + scale * float(node.reward[np.arange(a.size), a].sum())
        child = _Node(node.t + 1, base, min(node.bound, node.base + scale * score), node, beta)
        self.stats["children_generated"] += 1
        node.bound = min(node.bound, node.base + scale * node.bg.peek())
        return child

    def policy(self) -> JointPolicy:
        """The incumbent's policy trees, read off the chain of nodes back to the root."""
        node, beta = self.best
        stages: list[tuple[np.ndarray, ...]] = []
        while node is not None:
            stages.append(
                tuple(
                    np.where(node.maps[k] >= 0, beta[k][np.maximum(node.maps[k], 0)], 0)
                    for k in range(self.n)
                )
            )
            beta = node.beta
            node = node.parent
        stages.reverse()
        return JointPolicy.from_stages(stages, self.m.n_actions, self.m.n_observations)


@blas_single_threaded
def gmaa_ice(
    model: DecPOMDP,
    horizon: int,
    discount: float | None = None,
    *,
    heuristic: str = "auto",
    time_limit: float | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> PlanResult:
    """The optimal joint policy for horizon ``H`` by GMAA*-ICE (JAIR 2013, Alg. 1 and 3).

    Parameters
    ----------
    model : flat Dec-POMDP (TI models: pass ``model.flatten()``).
    horizon : ``H >= 1``.
    discount : ``gamma`` in ``[0, 1]`` (default: the model's); 1 gives the
        undiscounted values reported in the literature.
    heuristic : ``"auto"`` (``qbg`` for two agents with small one-step BGs, else
        ``qpomdp``), ``"qbg"``, ``"qpomdp"`` or ``"qmdp"``.
    time_limit : seconds; when reached, the best policy found so far is returned
        with ``optimal=False`` and ``upper_bound`` the best open bound.
    progress : called now and then with ``{"lower", "upper", "open", "expanded"}``.
    """
    model = model.flatten()
    if int(horizon) < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    H = int(horizon)
    gamma = model.discount if discount is None else float(discount)
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"discount must lie in [0, 1], got {gamma}")
    start = time.perf_counter()
    deadline = None if time_limit is None else start + float(time_limit)
    search = _Search(model, H, gamma, heuristic)
    counter = itertools.count()
    open_list: list[tuple[float, int, _Node]] = []

    def beats_incumbent(bound: float) -> bool:
        inc = search.incumbent
        return bound > inc + 1e-12 * max(1.0, abs(inc)) if np.isfinite(inc) else bound > inc

    def push(node: _Node) -> None:
        if beats_incumbent(node.bound):
            heapq.heappush(open_list, (-node.bound, next(counter), node))

    # a depth-first dive first, so that the incumbent prunes from the start
    node: _Node | None = _Node(0, 0.0, np.inf, None, None)
    while node is not None:
        if deadline is not None and time.perf_counter() > deadline and node.parent is not None:
            push(node)
            break
        child = search.step(node)
        push(node)
        node = child
    timed_out = node is not None
    last_report = time.perf_counter()
    while open_list and not timed_out:
        neg, _, node = heapq.heappop(open_list)
        if not beats_incumbent(-neg):
            open_list.clear()
            break
        if deadline is not None and time.perf_counter() > deadline:
            heapq.heappush(open_list, (neg, next(counter), node))
            timed_out = True
            break
        if node.bound < -neg:  # stale entry: the node was re-queued with a lower bound
            push(node)
            continue
        child = search.step(node)
        push(node)
        if child is not None:
            push(child)
        search.stats["max_open"] = max(search.stats["max_open"], len(open_list))
        if progress is not None and time.perf_counter() - last_report > 0.5:
            last_report = time.perf_counter()
            progress(
                {
                    "lower": search.incumbent,
                    "upper": max(search.incumbent, -open_list[0][0])
                    if open_list
                    else search.incumbent,
                    "open": len(open_list),
                    "expanded": search.stats["nodes_expanded"],
                }
            )
    upper = search.incumbent
    if timed_out and open_list:
        upper = max(upper, -open_list[0][0])
    if search.best is None:
        # a time limit before the first complete policy: fall back to the open-loop zero policy
        policy = JointPolicy.constant(model, H, (0,) * model.n_agents)
    else:
        policy = search.policy()
    value = evaluate_policy(model, policy, gamma)
    search.stats["heuristic_beliefs"] = len(search.Q.memo)
    search.stats["heuristic_fallbacks"] = search.Q.fallbacks
    return PlanResult(
        policy=policy,
        value=float(value),
        upper_bound=float(upper if timed_out else value),
        horizon=H,
        discount=gamma,
        method="exact",
        optimal=not timed_out,
        seconds=time.perf_counter() - start,
        stats=search.stats,
    )
