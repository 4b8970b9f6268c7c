"""Optimal finite-horizon planning over occupancy states: heuristic search value iteration.

Implements the occupancy-MDP approach of Dibangoye, Amato, Buffet and Charpillet,
"Optimally solving Dec-POMDPs as continuous-state MDPs" (JAIR 55, 2016; IJCAI 2013),
FB-HSVI. (The paper's equations are cited by what they say, [OM-x] below; their numbers
in the paper were not at hand.)

- **The occupancy MDP** (:mod:`decpomdp.planning.occupancy._states`): the Dec-POMDP as a
  deterministic MDP whose states are occupancy states ``eta_t(s, theta_t)``, whose actions
  are decentralized decision rules ``d_t = (d^1_t, ..., d^n_t)``, ``d^k_t: theta^k_t -> a^k``,
  with the transition ``eta_{t+1} = P(eta_t, d_t)`` [OM-transition] and the reward
  ``R(eta_t, d_t) = sum_{s, theta} eta_t(s, theta) R(s, d_t(theta))`` [OM-reward]. Its
  optimal value obeys Bellman's equation over decision rules [OM-Bellman]:

      V*_t(eta_t) = max_{d_t} [ R(eta_t, d_t) + gamma V*_{t+1}(P(eta_t, d_t)) ],  V*_H = 0,

  and ``V*_0(b0)`` is the Dec-POMDP's optimum.
- **Lossless compression** [OM-equivalence]: the histories of an agent that are
  probabilistically equivalent are one type, and occupancy states equal up to relabelling
  are one state: the search runs over a graph, not a tree.
- **Upper bound** ``U_t``: a value per occupancy state visited (a point set over the
  occupancy simplex, looked up exactly), initialised from admissible heuristics and lowered
  by backups. A new occupancy state starts at the least of its MMDP value
  ``sum_s eta(s) V^MDP_{H-t}(s)``, the bound its parent's game implies for it, and, once
  visited, ``max_d sum_theta u(theta, d(theta))`` with ``u(theta, a) >= P(theta) Q*(theta, a)``
  (:mod:`decpomdp.planning.occupancy._bound`: the library's ``Q_BG``, ``Q_POMDP``, ``Q_MDP``
  or one Bellman step on the centralized POMDP bound; three stages from the end the exact
  ``Q`` with the joint history made public, and with ``recursion = K`` the same at every
  ``k <= K`` steps to go, each from a nested search), so that
  ``sum_theta u(theta, d(theta)) >= R(eta, d) + gamma V*_{t+1}(P(eta, d))``. The backup is
  [OM-Bellman] over the decision rules, with the game's bound for those not generated yet:

      U_t(eta) = max( L_t(eta), max_{d generated} [R(eta, d) + gamma U_{t+1}(P(eta, d))],
                      max_{d not generated} sum_theta u(theta, d(theta)) ).

- **Greedy decision rules**: the decision rules of an occupancy state are the policies of a
  collaborative Bayesian game over the types with payoffs ``u``;
  :class:`~decpomdp.planning.bayes.game.BGEnumerator` hands them out best first, one at a
  time (GMAA*-ICE's incremental expansion), so the greedy rule of the upper bound is found
  without enumerating the rest. The last two stages need no search: with two agents,
  stage ``H - 2`` is one game over two-step policy trees whose best policy is
  ``V*_{H-2}`` (:mod:`decpomdp.planning.occupancy._terminal`); else the last stage's game
  has the reward as payoff and its best policy is ``V*_{H-1}``. These best policies come
  from a compiled branch and bound (:mod:`decpomdp.planning.occupancy._kernels`), pruned
  below the value that would matter to the trajectory that asks.
- **Lower bound** ``L_t``: the exact value of the best policy known from each occupancy
  state (a decision rule and the best known continuation of its successor),
  ``L_t(eta) = max_d [R(eta, d) + gamma L_{t+1}(P(eta, d))]``, started at the best blind
  policy (every agent repeating one action;
  :func:`~decpomdp.planning.occupancy._states.blind_values`).
- **Exploration** (HSVI, Smith and Simmons, UAI 2004; FB-HSVI's trials): from
  ``eta_0 = b0``, follow the decision rule greedy on the upper bound while the gap
  ``U_t - L_t`` exceeds ``eps gamma^{-t}``, then back both bounds up along the
  trajectory, from its end to ``b0``. The run ends when ``U_0(b0) - L_0(b0) <= eps``
  (``eps = gap |U_0(b0)|``, and the rounding allowance ``1e-9 (1 + |U_0|)``), or when its
  work, time or memory budget runs out, with the best policy and the upper bound so far.

The work unit is one BG solution (a decision rule generated from a game, or a game of the
last stages solved), as in GMAA*-ICE; a work limit stops the search at the same step on
every machine. The policy comes back as a
:class:`~decpomdp.planning.policies.trees.PolicyGraph` over the types (a
:class:`~decpomdp.planning.policies.trees.JointPolicy` while its tables are small) and its
value is computed exactly (:func:`~decpomdp.planning.policies.evaluate.evaluate_policy`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, cast

import numpy as np

from decpomdp.budget import Budget, BudgetExceeded, BudgetName, array_bytes
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table
from decpomdp.planning._budgeting import Meter, guarded
from decpomdp.planning.bayes.game import BGEnumerator
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.occupancy._bound import PAYOFFS, Payoffs, choose_payoffs
from decpomdp.planning.occupancy._kernels import best_policy
from decpomdp.planning.occupancy._states import (
    blind_values,
    initial_state,
    joint_actions,
    mdp_values,
    state_key,
    successor,
)
from decpomdp.planning.occupancy._terminal import TwoStageGame, two_stage_size
from decpomdp.planning.policies.evaluate import evaluate_policy, joint_action_table
from decpomdp.planning.policies.trees import JointPolicy, PolicyGraph

__all__ = ["fbhsvi", "WORK_UNIT"]

#: What the work budget counts.
WORK_UNIT = "BG solutions"
#: Policies whose action tables would hold more entries come back as a PolicyGraph.
_TABLE_LIMIT = 2**22
#: Seconds between two progress reports.
_REPORT_EVERY = 0.5
#: Two agents: stage ``H - 2`` is solved as one game over two-step trees
#: (:mod:`decpomdp.planning.occupancy._terminal`) while its payoffs have at most this many
#: entries (else its decision rules are enumerated like those of earlier stages).
_TWO_STAGE_ENTRIES = 2**23
#: ... and while each agent has at most this many maps from observations to actions.
_TWO_STAGE_RULES = 1024
#: Trials in a row that change nothing before the search says it stalled (rounding).
_STALL = 3


class _Edge:
    """A decision rule generated at an occupancy state: ``d``, ``R(eta, d)``, ``P(eta, d)``."""

    __slots__ = ("beta", "reward", "child", "succ")

    def __init__(self, beta: tuple[np.ndarray, ...], reward: float, child: _Node,
                 succ: list[np.ndarray]):
        self.beta, self.reward, self.child, self.succ = beta, reward, child, succ


class _Node:
    """An occupancy state ``eta_t`` of the search graph, with its bounds ``U_t``, ``L_t``.

    ``choice`` says how ``lower`` is reached: ``("blind", a)``, ``("edge", edge)`` or, at
    the last stage, ``("rule", beta)``. ``P``, ``bg`` and ``rewards`` are set when the node
    is first visited and released once its gap has closed.
    """

    __slots__ = ("t", "sizes", "P", "upper", "lower", "choice", "edges", "bg", "rewards",
                 "closed", "cap", "first")

    def __init__(self, t: int, P: np.ndarray, upper: float, lower: float, action: int):
        self.t, self.sizes = t, tuple(int(n) for n in P.shape[:-1])
        self.P: np.ndarray | None = P  # (n_1, ..., n_n, S); None once the gap has closed
        self.upper, self.lower = upper, lower
        self.choice: tuple[str, Any] = ("blind", action)
        self.edges: list[_Edge] = []
        self.bg: BGEnumerator | None = None
        self.rewards: np.ndarray | None = None  # (n_joint_types, A): P(theta) R(b_theta, a)
        self.closed = False
        # two agents: the game's best score (a bound on every rule) and its rule, generated
        # first by the compiled branch and bound, so that the enumerator's copy is skipped
        self.cap = np.inf
        self.first: tuple[np.ndarray, ...] | None = None


class _Search:
    """One FB-HSVI run: the graph of occupancy states, its bounds and its counters.

    Parameters
    ----------
    model : flat Dec-POMDP.
    horizon, gamma : ``H`` and the discount.
    kind : the heuristic, resolved (``"qbg"``, ``"qpomdp"`` or ``"qmdp"``).
    gap : the relative gap at which the search stops.
    budget : the call's budget; one unit of work per BG solution.
    bound_work, bound_gap, recursion : the payoffs' options (:class:`Payoffs`; a nested
        search takes its parent's payoffs and needs none of them).
    start, parent : a nested search's first occupancy state and the search whose payoffs
        and tables it shares.
    """

    def __init__(self, model: DecPOMDP, horizon: int, gamma: float, kind: str, gap: float,
                 budget: Budget, bound_work: int | None = None, recursion: int = 0,
                 start: np.ndarray | None = None, parent: _Search | None = None,
                 bound_gap: float | None = None):
        self.m, self.H, self.gamma, self.gap, self.budget = model, horizon, gamma, gap, budget
        self.bound_work, self.recursion, self.bound_gap = bound_work, recursion, bound_gap
        self.meter = Meter(budget)  # time and memory in the heuristic and the BG searches
        self.solutions = Meter(budget, work=1)  # the work budget: one unit per BG solution
        self.kind = kind
        if parent is not None:  # a nested search: the parent's tables (by steps to go)
            self.payoffs: Payoffs | None = parent.payoffs
            self.blind, self.mdp_values, self.two = parent.blind, parent.mdp_values, parent.two
            self.ja, self.acomp = parent.ja, parent.acomp
        else:
            self.ja = joint_action_table(model.n_actions)
            self.acomp = component_table(model.n_actions)
            self.payoffs = None  # built by run(), under the budget
            self.blind = blind_values(model, horizon, gamma)
            self.mdp_values = mdp_values(model, horizon, gamma)
            few = all(a**z <= _TWO_STAGE_RULES
                      for a, z in zip(model.n_actions, model.n_observations))
            self.two = TwoStageGame(model, gamma) if model.n_agents == 2 and few else None
        self.table: list[dict[bytes, _Node]] = [{} for _ in range(horizon)]
        self.stats: dict[str, Any] = {
            "heuristic": kind, "trials": 0, "nodes": [0] * horizon, "edges": 0,
            "transpositions": 0, "max_types": [0] * model.n_agents, "stalled": False,
            "nested_searches": 0,
        }
        self.trace: list[tuple[int, int, float, float]] = []
        P0 = initial_state(model) if start is None else start
        self.root = self._new_node(0, P0, np.inf)
        self.table[0][state_key(P0)] = self.root
        self.scale = 1.0 + abs(self.root.upper)
        self.tol = 1e-12 * self.scale

    # -- occupancy states -------------------------------------------------------
    def _new_node(self, t: int, P: np.ndarray, upper: float) -> _Node:
        """A new occupancy state: ``U`` its MMDP value or ``upper``, ``L`` the best blind policy."""
        marginal = P.reshape(-1, self.m.n_states).sum(axis=0)
        blind = self.blind[self.H - t] @ marginal
        action = int(np.argmax(blind))
        node = _Node(t, P, min(upper, float(marginal @ self.mdp_values[self.H - t])),
                     float(blind[action]), action)
        node.upper = max(node.upper, node.lower)
        self.stats["nodes"][t] += 1
        for k, n in enumerate(node.sizes):
            self.stats["max_types"][k] = max(self.stats["max_types"][k], n)
        return node

    def _child(self, node: _Node, beta: tuple[np.ndarray, ...], score: float) -> None:
        """The edge of decision rule ``beta`` (heuristic score ``score``) and its successor."""
        assert node.P is not None and node.rewards is not None
        a = joint_actions(self.ja, beta, node.sizes)
        reward = float(node.rewards[np.arange(a.size), a].sum())  # R(eta, d): [OM-reward]
        P, succ = successor(self.m, node.P, a, self.budget, node.t)  # P(eta, d): [OM-transition]
        # score >= R(eta, d) + gamma V*_{t+1}(P(eta, d)): a bound on the successor's value
        bound = (score - reward) / self.gamma if self.gamma > 0 else np.inf
        key = state_key(P)
        child = self.table[node.t + 1].get(key)
        if child is None:
            child = self._new_node(node.t + 1, P, bound)
            self.table[node.t + 1][key] = child
        else:
            self.stats["transpositions"] += 1
            child.upper = max(child.lower, min(child.upper, bound))
        node.edges.append(_Edge(beta, reward, child, succ))
        self.stats["edges"] += 1

    def _open(self, node: _Node) -> None:
        """The first visit of a stage ``t < H - 1`` state: its Bayesian game over decision rules.

        Payoffs ``u(theta, a) = P(theta) Q^{H-t}(b_theta, a)``; the game's bound on its best
        policy bounds ``V*_t(eta)`` (the greedy decision rule, with ``u`` for the rest).
        """
        assert node.P is not None
        flat = node.P.reshape(-1, self.m.n_states)
        node.rewards = flat @ self.m.R.T
        assert self.payoffs is not None
        u = self.payoffs(flat, self.H - node.t)
        weights = flat.sum(axis=1)
        node.bg = BGEnumerator(u, node.sizes, self.m.n_actions, type_weights=weights,
                               meter=self.meter)
        if self.m.n_agents == 2:
            # the greedy rule at once (the enumerator's first rule can cost a long search)
            self.solutions.tick("solving a Bayesian game")
            found = best_policy(u, node.sizes, self.m.n_actions, weights, meter=self.meter)
            assert found is not None
            node.cap, node.first = found[0], found[1]
            self._child(node, found[1], found[0])
        node.upper = max(node.lower, min(node.upper, self._rest(node)))

    def _rest(self, node: _Node) -> float:
        """The bound of the decision rules not generated yet (``-inf``: none left)."""
        return min(node.bg.peek(), node.cap) if node.bg is not None else -np.inf

    def _solve_last(self, node: _Node, need: float) -> None:
        """The last stage: ``V*_{H-1}(eta) = max_d R(eta, d)``, the best policy of one BG.

        Only a value above ``need`` (the least that would lift the parent's lower bound,
        ``(L_{H-2} - R(eta_{H-2}, d)) / gamma``) matters to the trajectory that asks, so the
        branch and bound prunes below it (as GMAA*-ICE does with its incumbent); when none
        is above, ``need`` becomes the node's upper bound and the node stays open for a
        trajectory that needs less.
        """
        assert node.P is not None
        self.solutions.tick("solving a Bayesian game")
        flat = node.P.reshape(-1, self.m.n_states)
        threshold = max(node.lower, need)
        found = best_policy(flat @ self.m.R.T, node.sizes, self.m.n_actions, flat.sum(axis=1),
                            threshold - self.tol, self.meter)
        if found is None:
            node.upper = max(node.lower, min(node.upper, threshold))
            return
        if found[0] > node.lower:
            node.lower, node.choice = found[0], ("rule", found[1])
        node.upper = node.lower
        self._close(node)

    def _two_stage(self, node: _Node) -> bool:
        """Whether ``node`` is solved by the two-stage game (stage ``H - 2``, small enough)."""
        return (node.t == self.H - 2 and self.two is not None
                and two_stage_size(self.m, node.sizes) <= _TWO_STAGE_ENTRIES)

    def _solve_two(self, node: _Node, need: float) -> None:
        """Stage ``H - 2``: ``V*_{H-2}(eta)``, the best policy of the two-stage game over
        two-step trees (:mod:`decpomdp.planning.occupancy._terminal`), pruned below ``need``
        as in :meth:`_solve_last`."""
        assert node.P is not None and self.two is not None
        self.solutions.tick("solving a Bayesian game")
        entries = two_stage_size(self.m, node.sizes)
        self.budget.reserve(6 * array_bytes(entries), f"the stage-{node.t} two-stage game")
        U = self.two.payoffs(node.P)
        threshold = max(node.lower, need)
        found = best_policy(U, node.sizes, self.two.trees,
                            node.P.reshape(-1, self.m.n_states).sum(axis=1),
                            threshold - self.tol, self.meter)
        if found is None:
            node.upper = max(node.lower, min(node.upper, threshold))
            return
        if found[0] > node.lower:
            rules = self.two.rules
            now = tuple(m // r.shape[0] for m, r in zip(found[1], rules))
            later = tuple(r[m % r.shape[0]] for m, r in zip(found[1], rules))
            node.lower, node.choice = found[0], ("tree", (now, later))
        node.upper = node.lower
        self._close(node)

    def _close(self, node: _Node) -> None:
        """Release what only a node with an open gap needs (the policy keeps ``choice``)."""
        node.P, node.bg, node.rewards, node.edges, node.closed = None, None, None, [], True

    # -- the bounds -------------------------------------------------------------
    def _q(self, reward: float, value: float) -> float:
        """``R(eta, d) + gamma V(P(eta, d))`` (the successor's value unused when gamma = 0)."""
        return reward if self.gamma == 0 else reward + self.gamma * value

    def _update(self, node: _Node) -> None:
        """The point-based backup of both bounds at ``node`` ([OM-Bellman], module docstring)."""
        best_upper = -np.inf
        for edge in node.edges:
            best_upper = max(best_upper, self._q(edge.reward, edge.child.upper))
            low = self._q(edge.reward, edge.child.lower)
            if low > node.lower:
                node.lower, node.choice = low, ("edge", edge)
        node.upper = max(node.lower, min(node.upper, max(best_upper, self._rest(node))))
        if node.upper - node.lower <= self.tol:
            self._close(node)

    def _select(self, node: _Node) -> _Edge | None:
        """The decision rule greedy on the upper bound, generating rules while the BG's bound
        of the ungenerated ones is higher (``None``: the node's gap has closed)."""
        assert node.bg is not None
        while True:
            best, edge = -np.inf, None
            for e in node.edges:
                q = self._q(e.reward, e.child.upper)
                if q > best:
                    best, edge = q, e
            if self._rest(node) <= max(best, node.lower) + self.tol:
                break
            self.solutions.tick("solving a Bayesian game")
            # rules scoring at most L_t cannot improve on the policy known from here
            found = node.bg.next(node.lower - self.tol)
            if found is None:
                continue
            if node.first is not None and all(
                    np.array_equal(a, b) for a, b in zip(found[1], node.first)):
                node.first = None  # generated already, by the compiled search
                continue
            self._child(node, found[1], found[0])
        self._update(node)
        if node.closed or best <= node.lower + self.tol:
            return None
        return edge

    def _eps(self, t: int, eps: float) -> float:
        """HSVI's gap threshold at stage ``t``: ``eps gamma^{-t}``."""
        if t == 0:
            return eps
        if self.gamma == 0.0:
            return np.inf
        with np.errstate(over="ignore"):
            return float(eps * self.gamma ** (-t))

    # -- the search -------------------------------------------------------------
    def trial(self, eps: float) -> None:
        """One HSVI trajectory from ``b0`` along the greedy rules, then the backups."""
        path: list[_Node] = []
        node, need = self.root, -np.inf
        while not node.closed:
            if node.t == self.H - 1:
                self._solve_last(node, need)
                break
            if self._two_stage(node):
                self._solve_two(node, need)
                break
            if node.bg is None:
                self._open(node)
            if node.upper - node.lower <= self._eps(node.t, eps):
                break
            edge = self._select(node)
            if edge is None:
                break
            path.append(node)
            need = (node.lower - edge.reward) / self.gamma if self.gamma > 0 else -np.inf
            node = edge.child
        for visited in reversed(path):
            self._update(visited)

    def target(self) -> float:
        """The gap at which the search stops: ``gap |U_0|`` plus the rounding allowance."""
        upper = self.root.upper
        return self.gap * abs(upper) + 1e-9 * (1.0 + abs(upper))

    def run(self, progress: Callable[[dict[str, Any]], None] | None) -> str | None:
        """Trials until the gap closes; the name of the budget that ended the run, if any."""
        last_report, still = time.perf_counter(), 0
        try:
            with guarded("searching occupancy states"):
                if self.payoffs is None:
                    self.payoffs = Payoffs(self.m, self.H, self.gamma, self.kind, self.budget,
                                           self.two, self.bound_work, self.bound_gap,
                                           self.recursion, self._nested)
                    root = self.root
                    root.upper = max(root.lower, min(root.upper, self.payoffs.upper))
                while self.root.upper - self.root.lower > self.target():
                    before = (self.root.upper, self.root.lower, self.budget.work,
                              sum(self.stats["nodes"]))
                    self.trial(self.target())
                    self.stats["trials"] += 1
                    self._record()
                    after = (self.root.upper, self.root.lower, self.budget.work,
                             sum(self.stats["nodes"]))
                    still = still + 1 if after == before else 0
                    if still >= _STALL:
                        self.stats["stalled"] = True
                        break
                    if progress is not None and time.perf_counter() - last_report > _REPORT_EVERY:
                        last_report = time.perf_counter()
                        progress(self.report())
        except BudgetExceeded as error:
            self.stats["budget_message"] = error.message
            self._record()  # where the trial that the budget cut short left the bounds
            return error.budget
        return None

    def _nested(self, eta: np.ndarray, steps: int) -> float:
        """An upper bound on ``V*_steps(eta)``: the root of a search of ``steps`` steps from
        occupancy state ``eta`` (the recursive payoffs, :mod:`decpomdp.planning.occupancy._bound`),
        run until its bounds meet on this search's budget; a budget that ends it ends this
        search too."""
        sub = _Search(self.m, steps, self.gamma, self.kind, 0.0, self.budget, start=eta,
                      parent=self)
        ended = sub.run(None)
        self.stats["nested_searches"] += 1 + sub.stats["nested_searches"]
        if ended is not None:
            raise BudgetExceeded(cast(BudgetName, ended),
                                 sub.stats.get("budget_message", "in a nested search"))
        return float(sub.root.upper)

    def _record(self) -> None:
        """Append ``(trials, work, L_0, U_0)`` to the trace unless it is the last entry."""
        entry = (self.stats["trials"], int(self.budget.work), self.root.lower, self.root.upper)
        if not self.trace or self.trace[-1] != entry:
            self.trace.append(entry)

    def report(self) -> dict[str, Any]:
        """The progress callback's dict."""
        return {"lower": self.root.lower, "upper": self.root.upper,
                "trials": self.stats["trials"], "nodes": sum(self.stats["nodes"]),
                "work": int(self.budget.work)}

    # -- the policy -------------------------------------------------------------
    def chain(self) -> list[tuple[_Node, str, Any]]:
        """The stages of the lower bound's policy from ``b0``: ``(node, kind, payload)``."""
        stages = []
        node = self.root
        while True:
            kind, payload = node.choice
            stages.append((node, kind, payload))
            if kind != "edge":
                return stages
            node = payload.child

    def graph(self) -> PolicyGraph:
        """The lower bound's policy as a graph whose stage-``t`` nodes are the types.

        Agent ``k``'s stage-``t`` nodes are the types of the stage-``t`` occupancy state
        on the chain, acting by its decision rule and moving on each observation to the
        type its extended history was merged into; histories of probability zero go to an
        extra node acting 0 from then on. A blind stage and the stages after it act the
        blind joint action's component (one node per stage after it).
        """
        stages = self.chain()
        n, H = self.m.n_agents, self.H
        actions: list[list[np.ndarray]] = [[] for _ in range(n)]
        successors: list[list[np.ndarray]] = [[] for _ in range(n)]
        for k in range(n):
            _agent_graph(stages, k, self.m.n_observations[k], H, self.acomp, actions[k],
                         successors[k])
        return PolicyGraph(tuple(tuple(a) for a in actions), tuple(tuple(s) for s in successors),
                           self.m.n_actions, self.m.n_observations, H)

    def outcome(self, ended: str | None) -> tuple[JointPolicy | PolicyGraph, float, float]:
        """The policy, its exact value and the upper bound; the last counters into ``stats``."""
        graph = self.graph()
        value = float(evaluate_policy(self.m, graph, self.gamma))
        upper = max(float(self.root.upper), value)
        policy: JointPolicy | PolicyGraph = graph
        if graph.table_size() <= _TABLE_LIMIT:
            policy = graph.to_policy()
        self.stats.update({
            "lower": float(self.root.lower), "search_upper": float(self.root.upper),
            "trace": self.trace, "budget": ended,
            "heuristic_beliefs": self.payoffs.beliefs if self.payoffs else 0,
            "heuristic_fallbacks": self.payoffs.fallbacks if self.payoffs else 0,
            "centralized_upper": self.payoffs.upper if self.payoffs else math.inf,
            # "bound" only: the centralized bound's point backups and the budget that ended it
            "centralized_work": int(self.payoffs.bound.work)
            if self.payoffs and self.payoffs.bound else 0,
            "centralized_budget": self.payoffs.bound.budget
            if self.payoffs and self.payoffs.bound else None,
            "policy_nodes": [max(graph.n_nodes(k)) for k in range(self.m.n_agents)],
        })
        return policy, value, upper


def _agent_graph(stages: list[tuple[_Node, str, Any]], k: int, Zk: int, H: int,
                 acomp: np.ndarray, actions: list[np.ndarray], successors: list[np.ndarray]
                 ) -> None:
    """Agent ``k``'s stage actions and successor tables of :meth:`_Search.graph`, appended."""
    zero_node = False  # whether this stage has the extra node of probability-zero histories
    for t, (node, kind, payload) in enumerate(stages):
        extra = np.zeros(int(zero_node), dtype=np.int64)
        if kind == "blind":
            a = int(acomp[payload, k])
            width = node.sizes[k] + int(zero_node)
            for u in range(t, H):
                actions.append(np.full(width if u == t else 1, a, dtype=np.int64))
                if u + 1 < H:
                    successors.append(np.zeros((width if u == t else 1, Zk), dtype=np.int64))
            return
        if kind == "tree":
            _tree_stages(payload, k, node.sizes[k], Zk, zero_node, actions, successors)
            return
        beta = payload.beta if kind == "edge" else payload
        actions.append(np.concatenate([np.asarray(beta[k], dtype=np.int64), extra]))
        if kind == "rule":
            return
        nxt = np.asarray(payload.succ[k], dtype=np.int64)
        if zero_node:
            nxt = np.vstack([nxt, np.full((1, Zk), -1, dtype=np.int64)])
        zero_node = bool((nxt < 0).any())
        successors.append(np.where(nxt < 0, payload.child.sizes[k], nxt))


def _tree_stages(trees: tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]], k: int,
                 n_types: int, Zk: int, zero_node: bool, actions: list[np.ndarray],
                 successors: list[np.ndarray]) -> None:
    """Agent ``k``'s last two stages from the two-stage game's trees ``(now, later)``: type
    ``tau`` acts ``now[k][tau]`` and moves on ``z`` to node ``tau |Z^k| + z``, which acts
    ``later[k][tau, z]`` (the extra node of probability-zero histories to one more node)."""
    now, later = trees
    extra = np.zeros(int(zero_node), dtype=np.int64)
    actions.append(np.concatenate([np.asarray(now[k], dtype=np.int64), extra]))
    nxt = np.arange(n_types * Zk, dtype=np.int64).reshape(n_types, Zk)
    if zero_node:
        nxt = np.vstack([nxt, np.full((1, Zk), n_types * Zk, dtype=np.int64)])
    successors.append(nxt)
    actions.append(np.concatenate([np.asarray(later[k], dtype=np.int64).reshape(-1), extra]))


def _check_options(model: DecPOMDP, heuristic: Any, gap: Any) -> tuple[str, float]:
    """The heuristic to run (``"auto"`` resolved) and the gap, or a :class:`ConfigError`."""
    if heuristic == "auto":
        kind = ""  # resolved with the horizon (choose_payoffs)
    elif heuristic not in PAYOFFS:
        raise ConfigError(f"unknown heuristic {heuristic!r}; choose auto, {', '.join(PAYOFFS)}")
    elif heuristic == "qbg" and model.n_agents != 2:
        raise ConfigError("the Q_BG heuristic is implemented for two agents; use qpomdp")
    else:
        kind = str(heuristic)
    try:
        value = float(gap)
    except (TypeError, ValueError):
        raise ConfigError(f"gap must be a number >= 0, got {gap!r}") from None
    if isinstance(gap, bool) or not (value >= 0.0 and math.isfinite(value)):
        raise ConfigError(f"gap must be a finite number >= 0, got {gap!r}")
    return kind, value


def _check_bound_work(limit: Any) -> int | None:
    """``bound_work_limit`` as an int >= 1 (or ``None``), or a :class:`ConfigError`."""
    if limit is None:
        return None
    if isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or limit < 1:
        raise ConfigError(f"bound_work_limit must be an integer >= 1 (point backups of the "
                          f"centralized bound), got {limit!r}")
    return int(limit)


def _check_bound_gap(gap: Any) -> float | None:
    """``bound_gap`` as a finite float > 0 (or ``None``), or a :class:`ConfigError`."""
    if gap is None:
        return None
    if isinstance(gap, bool) or not isinstance(gap, (int, float, np.floating)) or not (
            math.isfinite(float(gap)) and float(gap) > 0.0):
        raise ConfigError(f"bound_gap must be a finite number > 0 (the centralized bound's "
                          f"relative gap), got {gap!r}")
    return float(gap)


def _check_recursion(recursion: Any, horizon: int) -> int:
    """``recursion`` as 0 or an int >= 3, capped at ``H - 1`` (the root's payoffs are never
    recursive; 0 when that leaves less than 3), or a :class:`ConfigError`."""
    if (isinstance(recursion, bool) or not isinstance(recursion, (int, np.integer))
            or not (recursion == 0 or recursion >= 3)):
        raise ConfigError(f"recursion must be 0 (off) or an integer >= 3 (steps to go), "
                          f"got {recursion!r}")
    depth = int(min(recursion, horizon - 1))
    return depth if depth >= 3 else 0


@planner("fbhsvi", WORK_UNIT)
def fbhsvi(
    run: Run,
    *,
    heuristic: str = "auto",
    gap: float = 0.0,
    bound_work_limit: int | None = None,
    recursion: int = 0,
    bound_gap: float | None = None,
) -> Outcome:
    """The optimal joint policy for horizon ``H`` by HSVI over occupancy states (FB-HSVI).

    The vocabulary's arguments are the harness's (:func:`~decpomdp.planning.harness.planner`):
    ``discount`` in ``[0, 1]`` (default: the model's; 1 gives the literature's values);
    ``seed`` is recorded and unused (the search is deterministic); the work budget counts
    BG solutions (deterministic), time and memory are safety stops, and when one runs out
    the search stops with the best policy found so far, ``upper`` the upper bound at
    ``b0`` and ``budget`` naming it; ``progress`` is called at most every 0.5 s with
    ``{"lower", "upper", "trials", "nodes", "work"}``.

    Parameters
    ----------
    heuristic : str
        The upper bound's initial payoffs (:mod:`decpomdp.planning.occupancy._bound`):
        ``"qbg"``, ``"qpomdp"``, ``"qmdp"`` (memoised by belief), ``"bound"`` (one Bellman
        step on the centralized POMDP bound, run first to a relative gap of ``1e-3``), or
        ``"auto"``: ``qbg`` (two agents with small one-step BGs, else ``qpomdp``) while at most
        20 000 beliefs are reachable from ``b0`` within ``H - 2`` steps, else ``bound``.
    gap : float
        Stop when ``upper - lower <= gap * |upper|`` (0, the default: when they meet, to
        a rounding allowance of ``1e-9 (1 + |upper|)``).
    bound_work_limit : int, optional
        With the ``"bound"`` heuristic: the point backups the centralized POMDP bound may
        spend before the search starts (``None``, the default: until its relative gap is
        ``1e-3``, which can take minutes on large models). Its upper sets when the limit is
        reached are upper bounds all the same, so the search stays sound; a work limit
        makes the initial bound, and so a run with ``work_limit=1`` (the decentralized
        bound of Table 1 and the suite), the same on every machine. Ignored by the other
        heuristics.
    bound_gap : float, optional
        With the ``"bound"`` heuristic: the relative gap at which that centralized bound
        stops (default ``1e-3``). Its exploration depends on the gap, so
        ``bound_gap=0.01`` with ``bound_work_limit=N`` reruns exactly the
        ``plan(..., "bound", work_limit=N)`` of the same model: the upper bound is then at
        most that bound's upper end (the suite's ``fbhsvi-bound`` row).
    recursion : int
        0 (the default) or ``K >= 3``: with ``k`` steps to go, ``3 <= k <= K``, the payoffs
        are the recursive bound ``Q^dec_k(b, a) = R(b, a) + gamma V*_{k-1}(eta_1(b, a))``
        (the joint history made public, the next ``k - 1`` steps decentralized; Koops,
        Jansen, Junges and Simao, IJCAI 2023), each ``V*_{k-1}`` the upper bound of a nested
        search from ``eta_1(b, a)`` run until its bounds meet, memoised by ``(k, b)``, on
        this call's budget (its BG solutions count as work). Tighter than every other
        heuristic, at the cost of ``|A|`` nested searches per belief; with two agents
        ``k = 3`` is the two-stage game whatever ``recursion`` is.

    Returns
    -------
    PlanResult
        ``method="fbhsvi"``; ``value`` the exact value of ``policy`` (a
        :class:`JointPolicy`, or a :class:`PolicyGraph` over the types when tables would
        exceed ``2**22`` entries); ``upper`` a bound on the optimum; ``optimal`` True when
        they meet; ``work`` in ``"BG solutions"``; ``stats["trace"]`` the
        ``(trial, work, lower, upper)`` at ``b0`` after each trial; ``settings``
        ``{"heuristic"`` (the one that ran), ``"gap"``, ``"seed"}``.

    Raises
    ------
    ConfigError
        A bad horizon, discount, heuristic, gap, seed or budget.

    Examples
    --------
    >>> import decpomdp
    >>> from decpomdp.planning.occupancy.search import fbhsvi
    >>> result = fbhsvi(decpomdp.load("dectiger"), 3, discount=1.0)
    >>> round(result.value, 4), result.optimal
    (5.1908, True)
    """
    flat, H, gamma = run.model, run.horizon, run.discount
    assert H is not None
    kind, gap_value = _check_options(flat, heuristic, gap)
    bound_work = _check_bound_work(bound_work_limit)
    depth = _check_recursion(recursion, H)
    bound_gap = _check_bound_gap(bound_gap)
    kind = kind or choose_payoffs(flat, H)
    search = _Search(flat, H, gamma, kind, gap_value, run.budget, bound_work, depth,
                     bound_gap=bound_gap)
    ended = search.run(run.progress)
    policy, value, upper = search.outcome(ended)
    optimal = upper - value <= 1e-9 * (1.0 + abs(upper))
    search.stats["converged"] = upper - value <= gap_value * abs(upper) + 1e-9 * (1 + abs(upper))
    return Outcome(
        policy,
        value,
        value if optimal else upper,
        optimal=optimal,
        budget=ended,
        stats=search.stats,
        settings={"heuristic": kind, "gap": gap_value, "seed": run.seed,
                  "bound_work_limit": bound_work, "recursion": depth,
                  "bound_gap": bound_gap},
    )
