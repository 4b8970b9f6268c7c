"""Collaborative Bayesian games: joint BG policies enumerated best first.

A stage of GMAA* is an identical-payoff Bayesian game: agent ``k`` has types
``theta^k`` (clusters of its observation histories), a joint type ``theta`` has a
payoff ``u(theta, a)`` for each joint action (probability times heuristic
value), and a BG policy ``beta = (beta^1, ..., beta^n)`` scores
``sum_theta u(theta, beta(theta))``. GMAA*-ICE needs the BG policies one at a time
in decreasing order of score (Oliehoek, Spaan, Amato and Whiteson, JAIR 2013,
section 5: incremental expansion); :class:`BGEnumerator` does this by best-first
branch and bound over the individual types, assigned in order of decreasing
probability, in the manner of BaGaBaB (Oliehoek, Whiteson and Spaan, AAMAS 2010).
The bound of a partial assignment is ``sum_theta max u(theta, a)`` over the joint
actions ``a`` consistent with the types assigned so far; it is exact when every
type is assigned, so leaves leave the queue in order of their true score.
"""

from __future__ import annotations

import heapq
import itertools

import numpy as np

from decpomdp.errors import ConfigError
from decpomdp.models.joint import component_table
from decpomdp.planning._budgeting import Meter

__all__ = ["BGEnumerator"]


class BGEnumerator:
    """Best-first enumeration of the BG policies of one Bayesian game.

    Parameters
    ----------
    u : (n_joint_types, n_joint_actions) float64
        Payoffs; joint types over ``type_sizes`` and joint actions over
        ``action_sizes`` are both indexed last agent fastest (``models.joint``).
    type_sizes : number of types of each agent.
    action_sizes : number of actions of each agent.
    type_weights : optional ``(n_joint_types,)`` probabilities, used to order the
        individual types (most probable first); default: ``max_a |u|``.
    meter : optional budget meter, ticked per partial assignment expanded (raises
        ``BudgetExceeded`` when a time or memory budget runs out).

    Raises
    ------
    ConfigError
        ``u``'s shape is not ``(prod(type_sizes), prod(action_sizes))``, or a size is
        below 1.
    """

    def __init__(
        self,
        u: np.ndarray,
        type_sizes: tuple[int, ...],
        action_sizes: tuple[int, ...],
        type_weights: np.ndarray | None = None,
        meter: Meter | None = None,
    ):
        self.meter = meter if meter is not None else Meter(None)
        self.u = np.asarray(u, dtype=float)
        self.type_sizes = tuple(int(n) for n in type_sizes)
        self.action_sizes = tuple(int(n) for n in action_sizes)
        self.n = len(self.type_sizes)
        _check_game(self.u, self.type_sizes, self.action_sizes)
        self.tcomp = component_table(self.type_sizes)  # (Theta, n)
        self.acomp = component_table(self.action_sizes)  # (A, n)
        self.joint_action = np.empty(self.action_sizes, dtype=np.int64)
        self.joint_action[tuple(self.acomp.T)] = np.arange(self.acomp.shape[0])
        weights = np.abs(self.u).max(axis=1) if type_weights is None else np.asarray(type_weights)
        # (agent, type) pairs, most probable first: branching on them early tightens the bound
        pairs = []
        for k in range(self.n):
            marg = np.bincount(self.tcomp[:, k], weights=weights, minlength=self.type_sizes[k])
            pairs += [(-float(marg[tau]), k, tau) for tau in range(self.type_sizes[k])]
        pairs.sort()
        self._pairs = pairs
        self.order = [(k, tau) for _, k, tau in pairs]
        self.rows = [np.nonzero(self.tcomp[:, k] == tau)[0] for k, tau in self.order]
        self.offsets = np.concatenate([[0], np.cumsum(self.type_sizes)]).astype(np.int64)
        self.n_slots = int(self.offsets[-1])
        self.counter = itertools.count()
        self.expanded = 0
        root = np.full(self.n_slots, -1, dtype=np.int16)
        bound = float(self.u.max(axis=1).sum())
        # entries (-bound, -depth, counter, depth, x): among equal bounds the deepest first,
        # so that ties (common with 0/1 rewards) are resolved by diving, not by a breadth sweep
        self.root_bound = bound
        self.heap: list[tuple[float, int, int, int, np.ndarray]] = [
            (-bound, 0, next(self.counter), 0, root)
        ]

    def peek(self) -> float:
        """Upper bound on the score of every BG policy not yet returned (``-inf``: none left)."""
        return -self.heap[0][0] if self.heap else -np.inf

    def _masked(self, rows: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``u[rows]`` with the joint actions inconsistent with assignment ``x`` set to ``-inf``."""
        ok = np.ones((rows.size, self.acomp.shape[0]), dtype=bool)
        for j in range(self.n):
            assigned = x[self.offsets[j] + self.tcomp[rows, j]].astype(np.int64)  # (R,)
            ok &= (assigned[:, None] < 0) | (self.acomp[None, :, j] == assigned[:, None])
        return np.where(ok, self.u[rows], -np.inf)

    def score(self, x: np.ndarray) -> float:
        """Exact score ``sum_theta u(theta, beta(theta))`` of a complete assignment."""
        acts = [x[self.offsets[k] + self.tcomp[:, k]].astype(np.int64) for k in range(self.n)]
        a = self.joint_action[tuple(acts)]
        return float(self.u[np.arange(a.size), a].sum())

    def split(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """Per-agent action arrays ``beta^k (type_sizes[k],)`` of an assignment."""
        return tuple(
            x[self.offsets[k] : self.offsets[k + 1]].astype(np.int64) for k in range(self.n)
        )

    def next(self, threshold: float = -np.inf) -> tuple[float, tuple[np.ndarray, ...]] | None:
        """The best BG policy not yet returned, with score above ``threshold``; ``None`` if none.

        Partial assignments whose bound is at most ``threshold`` are discarded for
        good, so later calls must not lower the threshold.
        """
        while self.heap:
            neg, _, _, depth, x = heapq.heappop(self.heap)
            bound = -neg
            if bound <= threshold:
                self.heap.clear()
                return None
            if depth == len(self.order):
                return self.score(x), self.split(x)
            for child_bound, child in self._children(bound, depth, x, threshold):
                heapq.heappush(
                    self.heap, (-child_bound, -(depth + 1), next(self.counter), depth + 1, child)
                )
        return None

    def _children(
        self, bound: float, depth: int, x: np.ndarray, threshold: float
    ) -> list[tuple[float, np.ndarray]]:
        """The assignments one type deeper, with their bounds above ``threshold``, best first."""
        self.meter.tick("solving a Bayesian game")
        self.expanded += 1
        k, tau = self.order[depth]
        rows = self.rows[depth]
        masked = self._masked(rows, x)
        before = float(masked.max(axis=1).sum())
        out = []
        for c in range(self.action_sizes[k]):
            cols = self.acomp[:, k] == c
            after = float(masked[:, cols].max(axis=1).sum())
            child_bound = bound - before + after
            if child_bound <= threshold or not np.isfinite(after):
                continue
            child = x.copy()
            child[self.offsets[k] + tau] = c
            out.append((child_bound, child))
        out.sort(key=lambda item: -item[0])
        return out

    def best(self, threshold: float = -np.inf) -> tuple[float, tuple[np.ndarray, ...]] | None:
        """The best BG policy if it scores above ``threshold`` (else ``None``), by depth-first
        branch and bound; uses little memory, for the last stage where only the best is needed.
        The incumbent starts from alternating maximisation, a cheap lower bound."""
        best_score, best_x = threshold, None
        if not np.isfinite(threshold):
            # no incumbent to prune with yet: start from a local optimum
            best_x = self._alternating()
            best_score = self.score(best_x)
        if self.n == 2:
            best_x = self._best_two(best_score, best_x)
            if best_x is None:
                return None
            return self.score(best_x), self.split(best_x)
        root = np.full(self.n_slots, -1, dtype=np.int16)
        stack = [(self.root_bound, 0, root)]
        n_order = len(self.order)
        while stack:
            bound, depth, x = stack.pop()
            if bound <= best_score + 1e-12 * max(1.0, abs(best_score)):
                continue
            if depth == n_order:
                value = self.score(x)
                if value > best_score:
                    best_score, best_x = value, x
                continue
            children = self._children(bound, depth, x, best_score)
            stack.extend((b, depth + 1, c) for b, c in reversed(children))  # best on top
        if best_x is None:
            return None
        return self.score(best_x), self.split(best_x)

    def _best_two(self, best_score: float, best_x: np.ndarray | None) -> np.ndarray | None:
        """Two agents: branch and bound over agent 1's types, agent 2 best-responding.

        With agent 1's types ``tau_1`` assigned (most probable first) and the rest free,
        ``C[tau_2, a_2] = sum_{assigned tau_1} u(tau_1, tau_2, beta^1(tau_1), a_2)
        + sum_{free tau_1} max_{a_1} u(tau_1, tau_2, a_1, a_2)`` and the bound
        ``sum_{tau_2} max_{a_2} C[tau_2, a_2]`` is exact once all of agent 1 is assigned
        (agent 2's best response); much tighter than the per-joint-type bound, as
        agent 2 must take one action per type. Returns the best assignment found with a
        score above ``best_score`` (``best_x`` if none).
        """
        T1, T2 = self.type_sizes
        A1, A2 = self.action_sizes
        U = self.u.reshape(T1, T2, A1, A2)
        M = U.max(axis=2)  # (T1, T2, A2)
        Ut = U.transpose(0, 2, 1, 3) - M[:, None]  # (T1, A1, T2, A2): gain of fixing a_1
        order = [tau for _w, k, tau in self._pairs if k == 0]
        C0 = M.sum(axis=0)  # (T2, A2)
        root_bound = float(C0.max(axis=1).sum())
        assign0 = np.full(T1, -1, dtype=np.int64)
        stack = [(root_bound, 0, C0, assign0)]
        found: np.ndarray | None = None
        tol = 1e-12 * max(1.0, abs(best_score)) if np.isfinite(best_score) else 0.0
        while stack:
            bound, depth, C, assign = stack.pop()
            if bound <= best_score + tol:
                continue
            if depth == T1:
                best_score, found = bound, assign
                tol = 1e-12 * max(1.0, abs(best_score))
                continue
            self.meter.tick("solving a Bayesian game")
            tau = order[depth]
            Cs = C[None] + Ut[tau]  # (A1, T2, A2)
            bounds = Cs.max(axis=2).sum(axis=1)
            for c in np.argsort(bounds, kind="stable"):  # worst pushed first, best on top
                if bounds[c] <= best_score + tol:
                    continue
                child = assign.copy()
                child[tau] = c
                stack.append((float(bounds[c]), depth + 1, Cs[c], child))
        if found is None:
            return best_x
        C = M.sum(axis=0) + sum(Ut[tau, found[tau]] for tau in range(T1))
        x = np.empty(self.n_slots, dtype=np.int16)
        x[: self.offsets[1]] = found
        x[self.offsets[1] :] = C.argmax(axis=1)
        return x

    def _alternating(self, rounds: int = 20) -> np.ndarray:
        """A BG policy from alternating best responses, started at each type's greedy action."""
        best_joint = self.u.argmax(axis=1)
        x = np.empty(self.n_slots, dtype=np.int16)
        for k in range(self.n):
            # agent k's start: the component of the best joint action of its most likely joint type
            for tau in range(self.type_sizes[k]):
                rows = np.nonzero(self.tcomp[:, k] == tau)[0]
                top = rows[np.argmax(np.abs(self.u[rows]).max(axis=1))]
                x[self.offsets[k] + tau] = self.acomp[best_joint[top], k]
        value = self.score(x)
        for _ in range(rounds):
            improved = False
            for k in range(self.n):
                for tau in range(self.type_sizes[k]):
                    self.meter.tick("solving a Bayesian game")
                    slot = self.offsets[k] + tau
                    keep = x[slot]
                    for c in range(self.action_sizes[k]):
                        x[slot] = c
                        v = self.score(x)
                        if v > value + 1e-12:
                            value, keep, improved = v, c, True
                    x[slot] = keep
            if not improved:
                break
        return x


def _check_game(u: np.ndarray, type_sizes: tuple[int, ...], action_sizes: tuple[int, ...]) -> None:
    """A :class:`ConfigError` unless ``u`` is a payoff table of these sizes without NaN."""
    if len(type_sizes) != len(action_sizes) or not type_sizes:
        raise ConfigError(
            f"one type count and one action count per agent, got {len(type_sizes)} "
            f"and {len(action_sizes)}"
        )
    if min(type_sizes) < 1 or min(action_sizes) < 1:
        raise ConfigError(f"type and action counts must be >= 1, got {type_sizes}, {action_sizes}")
    shape = (int(np.prod(type_sizes)), int(np.prod(action_sizes)))
    if u.shape != shape:
        raise ConfigError(f"payoffs must have shape {shape} (joint types, joint actions), got "
                          f"{u.shape}")
    if np.isnan(u).any():
        raise ConfigError("payoffs must not be NaN")
