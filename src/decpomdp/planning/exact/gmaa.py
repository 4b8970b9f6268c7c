"""GMAA*-ICE: exact finite-horizon planning with lossless clustering and incremental expansion.

Implements Oliehoek, Spaan, Amato and Whiteson, "Incremental clustering and
expansion for faster optimal planning in Dec-POMDPs", JAIR 46 (2013):

- **GMAA*** (section 3): A* over partial joint policies ``phi^t = (delta^0, ...,
  delta^{t-1})``. Choosing ``delta^t`` given ``phi^t`` is a collaborative Bayesian
  game (BG) whose types are the agents' observation histories and whose payoffs
  are ``P(theta^t) Q^{H-t}(b_theta, a)`` for an admissible heuristic ``Q``
  (:mod:`decpomdp.planning.bayes.heuristics`); a child's value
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

The search stops when no open node can beat the incumbent (optimal), or when its
work, time or memory budget runs out (:mod:`decpomdp.budget`), returning the incumbent
and the best open bound. Work is counted in BG solutions, one per step of the search
(a node's next-best child, or a last-stage node's best completion), so a work limit
stops the search at the same step on every machine; time and memory are safety stops.

Everything is kept in clustered types, never in observation histories: a node's BG is
built from its parent's distribution over (types, state), the incumbent's policy comes
out as a :class:`PolicyGraph` whose nodes are the types, and its value is computed over
(state, joint node); so the cost of a stage is set by the number of types, which on
broadcastChannel stays at one or two for hundreds of stages.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from decpomdp.budget import Budget, BudgetExceeded, array_bytes
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.planning._budgeting import Meter, guarded
from decpomdp.planning.bayes.game import BGEnumerator
from decpomdp.planning.bayes.heuristics import HEURISTICS, Heuristic, choose_heuristic
from decpomdp.planning.bayes.stages import (
    initial_state,
    joint_actions,
    next_types,
    rule_stage,
    type_graph,
    type_payoffs,
)
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.policies.evaluate import evaluate_policy, joint_action_table
from decpomdp.planning.policies.trees import JointPolicy, PolicyGraph

__all__ = ["gmaa_ice"]

#: Policies whose action tables would hold more entries come back as a PolicyGraph.
_TABLE_LIMIT = 2**22


class _Node:
    """A partial joint policy ``phi^t``; expanded nodes hold their stage-``t`` BG."""

    __slots__ = ("t", "base", "bound", "parent", "beta", "P", "succ", "bg", "reward")

    def __init__(self, t: int, base: float, bound: float, parent: _Node | None, beta):
        self.t, self.base, self.bound, self.parent, self.beta = t, base, bound, parent, beta
        # set when the node is expanded (``_Search._build``), released when it is done
        self.P: Any = None  # (n_1, ..., n_n, S) joint distribution over types and states
        # per agent (parent's types, |Z^k|): the type each parent type moves to on each
        # observation (-1: probability zero); the clustered types' policy graph edges
        self.succ: Any = None
        self.bg: Any = None  # BGEnumerator over the stage's BG policies
        self.reward: Any = None  # (n_joint_types, A): P(theta) R(b_theta, a)


class _Search:
    """The state of one GMAA*-ICE search: the open list, the incumbent and the counters.

    Parameters
    ----------
    model : flat Dec-POMDP.
    horizon : ``H``.
    gamma : discount.
    kind : the heuristic, resolved (``"qbg"``, ``"qpomdp"`` or ``"qmdp"``).
    budget : the call's budget; one unit of work is one BG solution (:meth:`step`: a
        node's next-best child, or the best completion of a last-stage node).
    """

    def __init__(self, model: DecPOMDP, horizon: int, gamma: float, kind: str, budget: Budget):
        self.m, self.H, self.gamma = model, horizon, gamma
        self.budget = budget
        # time and memory in the inner loops (heuristic backups, BG branch and bound)
        self.meter = Meter(budget)
        # the work budget: one unit per BG solution (a step of the search), spent first
        self.solutions = Meter(budget, work=1)
        self.kind = kind
        self.Q = Heuristic(model, gamma, self.kind, meter=self.meter)
        self.ja = joint_action_table(model.n_actions)
        self.n = model.n_agents
        self.incumbent = -np.inf
        self.best: Any = None  # (last-stage node, its BG policy) of the incumbent
        self.open: list[tuple[float, int, _Node]] = []  # (-bound, tie-break, node)
        self.counter = itertools.count()
        # the bound of the node being stepped when a budget ran out (it is off the open list)
        self.stepping = -np.inf
        self.stats: dict[str, Any] = {
            "nodes_expanded": 0,
            "children_generated": 0,
            "last_stage_bgs": 0,
            "max_types": [0] * self.n,
            "heuristic": self.kind,
            "max_open": 0,
        }

    # -- building a node's Bayesian game ------------------------------------
    def _build(self, node: _Node) -> None:
        """``node``'s stage: its distribution over (types, state), from its parent's under
        the parent's decision rule (clustered), its rewards and its Bayesian game."""
        m = self.m
        if node.parent is None:
            P = initial_state(m)
            succ = None
        else:
            Pp = node.parent.P
            a = joint_actions(self.ja, node.beta, Pp.shape[:-1])
            P, succ = next_types(m, Pp, a, self.budget, f"the stage-{node.t} Bayesian game")
        flat = P.reshape(-1, m.n_states)
        prob = flat.sum(axis=1)
        self.budget.reserve(
            4 * array_bytes((flat.shape[0], m.n_joint_actions)), f"the stage-{node.t} payoffs"
        )
        reward = flat @ m.R.T  # P(theta) R(b_theta, a)
        k_left = self.H - node.t
        if k_left == 1:
            u = reward
        else:
            u = type_payoffs(flat, lambda b: self.Q(b, k_left), m.n_joint_actions)
        bg = BGEnumerator(u, P.shape[:-1], m.n_actions, type_weights=prob, meter=self.meter)
        # assigned last: a budget that runs out above leaves the node as it was
        node.P, node.succ, node.reward, node.bg = P, succ, reward, bg
        for k in range(self.n):
            self.stats["max_types"][k] = max(self.stats["max_types"][k], P.shape[k])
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
        a = joint_actions(self.ja, beta, node.P.shape[:-1])
        base = node.base + scale * float(node.reward[np.arange(a.size), a].sum())
        child = _Node(node.t + 1, base, min(node.bound, node.base + scale * score), node, beta)
        self.stats["children_generated"] += 1
        node.bound = min(node.bound, node.base + scale * node.bg.peek())
        return child

    def graph(self) -> PolicyGraph:
        """The incumbent as a policy graph over the clustered types, read off its chain.

        Agent ``k``'s stage-``t`` nodes are its stage-``t`` types, acting by the stage's
        BG policy and moving on each observation to the type the clustering put the
        extended history in. Histories of probability zero (type ``-1``) go to an extra
        node acting ``0`` from then on, as the action tables always had them.
        """
        node, beta = self.best
        chain: list[tuple[_Node, tuple[np.ndarray, ...]]] = []
        while node is not None:
            chain.append((node, beta))
            beta = node.beta
            node = node.parent
        chain.reverse()  # chain[t] = (stage-t node, its decision rule beta^t)
        H, n = self.H, self.n
        actions: list[list[np.ndarray]] = [[] for _ in range(n)]
        successors: list[list[np.ndarray]] = [[] for _ in range(n)]
        for k in range(n):
            zero_node = False  # whether stage t has the extra action-0 node
            for t in range(H):
                last = t + 1 == H
                zero_node = rule_stage(
                    actions[k], successors[k], chain[t][1][k],
                    None if last else chain[t + 1][0].succ[k],
                    0 if last else len(chain[t + 1][1][k]), zero_node,
                )
        return type_graph(self.m, H, actions, successors)

    # -- the search ------------------------------------------------------------
    def run(self, progress: Callable[[dict[str, Any]], None] | None) -> str | None:
        """Search until no open node can beat the incumbent; the name of the budget that
        ended the search first (``None``: it ran to the end, the incumbent is optimal)."""
        try:
            with guarded("searching"):
                self._dive()
                self._best_first(progress)
        except BudgetExceeded as error:
            self.stats["budget_message"] = error.message
            return error.budget
        return None

    def _beats_incumbent(self, bound: float) -> bool:
        inc = self.incumbent
        return bound > inc + 1e-12 * max(1.0, abs(inc)) if np.isfinite(inc) else bound > inc

    def _push(self, node: _Node) -> None:
        if self._beats_incumbent(node.bound):
            heapq.heappush(self.open, (-node.bound, next(self.counter), node))

    def _step(self, node: _Node, bound: float) -> _Node | None:
        """:meth:`step` as one unit of work, ``node`` back on the open list after it.

        The unit is spent (work first, then the clock) before the step; when a budget
        refuses it, ``node`` is off the open list, so its ``bound`` is kept in
        ``stepping`` for the upper bound.
        """
        self.stepping = bound
        self.solutions.tick("solving a Bayesian game")
        child = self.step(node)
        self.stepping = -np.inf
        self._push(node)
        return child

    def _dive(self) -> None:
        """Depth-first from the root to a complete policy, so that the incumbent prunes
        from the start."""
        node: _Node | None = _Node(0, 0.0, np.inf, None, None)
        while node is not None:
            node = self._step(node, node.bound)

    def _best_first(self, progress: Callable[[dict[str, Any]], None] | None) -> None:
        """A* over the open list (ICE: a node stays open with its next child's bound)."""
        last_report = time.perf_counter()
        while self.open:
            neg, _, node = heapq.heappop(self.open)
            if not self._beats_incumbent(-neg):
                self.open.clear()
                break
            if node.bound < -neg:  # stale entry: the node was re-queued with a lower bound
                self._push(node)
                continue
            child = self._step(node, -neg)
            if child is not None:
                self._push(child)
            self.stats["max_open"] = max(self.stats["max_open"], len(self.open))
            if progress is not None and time.perf_counter() - last_report > 0.5:
                last_report = time.perf_counter()
                progress(self._report())

    def _report(self) -> dict[str, Any]:
        """The progress callback's dict: the bounds, the open list's size, the expansions."""
        upper = max(self.incumbent, -self.open[0][0]) if self.open else self.incumbent
        return {
            "lower": self.incumbent,
            "upper": upper,
            "open": len(self.open),
            "expanded": self.stats["nodes_expanded"],
        }

    def outcome(self, ended: str | None) -> tuple[JointPolicy | PolicyGraph, float, float]:
        """The incumbent's policy (tables while they are small enough), its exact value and
        the upper bound, after :meth:`run`; the last counters go into ``stats``."""
        # a budget before the first complete policy: fall back to the open-loop zero policy
        graph = _constant_graph(self.m, self.H) if self.best is None else self.graph()
        value = float(evaluate_policy(self.m, graph, self.gamma))
        upper = float(self.upper(ended, value))
        policy: JointPolicy | PolicyGraph = graph
        if graph.table_size() <= _TABLE_LIMIT:
            policy = graph.to_policy()
        self.stats["heuristic_beliefs"] = len(self.Q.memo)
        self.stats["heuristic_fallbacks"] = self.Q.fallbacks
        self.stats["budget"] = ended
        self.stats["policy_nodes"] = [max(graph.n_nodes(k)) for k in range(self.n)]
        return policy, value, upper

    def upper(self, ended: str | None, value: float) -> float:
        """The upper bound on the optimum: ``value`` (the incumbent's) when the search
        ended, else the best open bound (the MDP bound when nothing is open yet)."""
        if ended is None:
            return value
        top = -self.open[0][0] if self.open else -np.inf
        upper = max(self.incumbent, self.stepping, top)
        return upper if np.isfinite(upper) else self.mdp_bound()

    def mdp_bound(self) -> float:
        """``max_a Q_MDP^H(b0, a)``: an upper bound on the optimum that needs no search."""
        return float((self.m.b0 @ self.Q.qmdp(self.H).T).max())


@planner("exact", "BG solutions")
def gmaa_ice(run: Run, *, heuristic: str = "auto") -> Outcome:
    """The optimal joint policy for horizon ``H`` by GMAA*-ICE (JAIR 2013, Alg. 1 and 3).

    The vocabulary's arguments (``model, horizon, *, discount, seed, budget, work_limit,
    time_limit, memory_limit, progress``) are the harness's
    (:func:`~decpomdp.planning.harness.planner`): ``discount`` in ``[0, 1]`` (default:
    the model's; 1 gives the literature's undiscounted values); ``seed`` is recorded and
    unused (the search is deterministic); the work budget counts BG solutions (steps of
    the search; deterministic), and when a budget runs out the search stops with the best
    policy found so far, ``optimal=False``, ``upper`` the best open bound and ``budget``
    naming it; ``progress`` is called at most every 0.5 s with ``{"lower", "upper",
    "open", "expanded"}``.

    Parameters
    ----------
    heuristic : str
        ``"auto"`` (``qbg`` for two agents with small one-step BGs, else ``qpomdp``),
        ``"qbg"``, ``"qpomdp"`` or ``"qmdp"``.

    Returns
    -------
    PlanResult
        ``method="exact"``; ``policy`` a :class:`JointPolicy` while its tables hold at
        most ``2**22`` entries, else a :class:`PolicyGraph` over the clustered types;
        ``work`` in ``"BG solutions"``; ``settings`` ``{"heuristic"`` (the one that ran),
        ``"seed"}``.

    Raises
    ------
    ConfigError
        A bad horizon, discount, heuristic, seed or budget.
    """
    assert run.horizon is not None
    kind = _check_heuristic(run.model, heuristic)
    search = _Search(run.model, run.horizon, run.discount, kind, run.budget)
    ended = search.run(run.progress)
    policy, value, upper = search.outcome(ended)
    return Outcome(policy, value, upper, optimal=ended is None, budget=ended,
                   stats=search.stats, settings={"heuristic": kind})


def _check_heuristic(model: DecPOMDP, heuristic: Any) -> str:
    """The heuristic to run (``"auto"`` resolved), or a :class:`ConfigError`."""
    if heuristic == "auto":
        return choose_heuristic(model)
    if heuristic not in HEURISTICS:
        raise ConfigError(
            f"unknown heuristic {heuristic!r}; choose auto, {', '.join(HEURISTICS)}"
        )
    if heuristic == "qbg" and model.n_agents != 2:
        raise ConfigError("the Q_BG heuristic is implemented for two agents; use qpomdp")
    return str(heuristic)


def _constant_graph(model: DecPOMDP, horizon: int) -> PolicyGraph:
    """The open-loop policy in which every agent always takes action 0, as a graph."""
    n = model.n_agents
    acts = tuple(tuple(np.zeros(1, np.int64) for _ in range(horizon)) for _ in range(n))
    succ = tuple(
        tuple(np.zeros((1, model.n_observations[k]), np.int64) for _ in range(horizon - 1))
        for k in range(n)
    )
    return PolicyGraph(acts, succ, model.n_actions, model.n_observations, horizon)
