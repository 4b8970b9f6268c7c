"""The occupancy search's Bayesian-game payoffs from the heuristics or the centralized bound.

At an occupancy state ``eta_t`` with ``k = H - t`` stages to go, a decision rule ``d`` is
bounded by ``sum_theta u(theta, d(theta))`` with ``u(theta, a) >= P(theta) Q*(theta, a)``,
the value of taking ``a`` after joint history ``theta`` and playing on optimally with the
joint history made public (more information: at least the decentralized value):

- ``"qbg"``, ``"qpomdp"``, ``"qmdp"``: ``u(theta, a) = P(theta) Q^k(b_theta, a)`` from
  :class:`decpomdp.planning.bayes.heuristics.Heuristic`, memoised by belief;
- ``"bound"``: one step of the centralized POMDP's Bellman equation on the upper bound
  ``U_{k-1}`` of :func:`decpomdp.planning.relaxations.pomdp.pomdp_bound` (fast informed bound and
  sawtooth points; Hauskrecht, JAIR 2000),
  ``u(theta, a) = sum_s eta(s, theta) R(s, a) + gamma sum_z U_{k-1}(tau_{theta, a, z})``
  with ``tau_{theta, a, z}(s') = sum_s eta(s, theta) T^a(s, s') O^a(s', z)``. ``U`` is
  positively homogeneous, so the unnormalised ``tau`` gives
  ``P(theta) P(z | b_theta, a) U_{k-1}(b_theta^{a, z})`` without a division, and the cost is
  one vectorised sawtooth evaluation per joint action, whatever the number of beliefs:
  the choice where the beliefs reachable from ``b0`` are too many to memoise.

Three stages from the end, whatever the kind, two-agent models with few two-step trees
use the exact decentralized value with the joint history made public,
``Q^dec_3(b, a) = R(b, a) + gamma V*_2(eta_1(b, a))``, where
``eta_1(b, a)(s', z) = sum_s b(s) T^a(s, s') O^a(s', z)`` is the occupancy state one step
after ``b`` (its types are the agents' own observations) and ``V*_2`` its two-stage game
(:mod:`decpomdp.planning.occupancy._terminal`): a valid bound (the agents only gain from
knowing ``theta``) and the tightest of them, as ``Q_BG^3`` shares the next joint observation
too (the recursive heuristic of Koops, Jansen, Junges and Simao, IJCAI 2023, one level
deep).

**Recursive payoffs** (``recursion = K``, Koops, Jansen, Junges and Simao's heuristic at
every depth up to ``K``): with ``3 <= k <= K`` steps to go (``k = 3`` only where the
two-stage game is not used),

    Q^dec_k(b, a) = R(b, a) + gamma Ubar_{k-1}(eta_1(b, a)),

``Ubar_{k-1}`` the upper bound at the root of a *nested* occupancy search of ``k - 1`` steps
from ``eta_1(b, a)`` (types: the agents' own next observations, compressed), which uses
these same payoffs (so ``Q^dec_{k-1}`` at its own first stage) and runs until its bounds
meet. It is valid at any stop: any decentralized continuation of the agents restricted to
one joint history ``theta`` is a policy of the nested problem from ``eta_1(b_theta, a)``,
so ``sum_theta P(theta) Q^dec_k(b_theta, d(theta))`` bounds ``R(eta, d) + gamma
V*_{t+1}(P(eta, d))``; and it is at most ``Q_BG^k`` (which shares every joint observation
one step late, not only the history up to now). At a belief all agents know (``b0``),
``max_a Q^dec_k(b0, a)`` is the decentralized optimum of ``k`` steps (tested against
GMAA*-ICE). Memoised by ``(k, b)``; each belief costs ``|A|`` nested searches.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

import numpy as np

from decpomdp.budget import Budget, BudgetExceeded
from decpomdp.models import DecPOMDP
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.bayes.heuristics import Heuristic, choose_heuristic
from decpomdp.planning.bayes.stages import type_payoffs
from decpomdp.planning.bayes.types import cluster_types
from decpomdp.planning.occupancy._kernels import best_policy
from decpomdp.planning.occupancy._states import canonical_order, mdp_values
from decpomdp.planning.occupancy._terminal import TwoStageGame
from decpomdp.planning.relaxations.pomdp import pomdp_bound
from decpomdp.planning.result import PlanResult

__all__ = ["PAYOFFS", "Payoffs", "choose_payoffs", "choose_recursion"]

#: The heuristics the occupancy search takes (``"auto"`` is resolved before).
PAYOFFS = ("qbg", "qpomdp", "qmdp", "bound")
#: Relative gap to which the centralized bound is run for ``"bound"``.
_BOUND_GAP = 1e-3
#: ``Q^dec_3`` is used while the joint two-step trees are at most this many.
_EXACT_TREES = 1024
#: ``"auto"`` memoises ``Q_BG`` / ``Q_POMDP`` while at most this many beliefs are reachable.
_AUTO_BELIEFS = 20_000
#: Beliefs whose successors are formed at once while counting them.
_AUTO_CHUNK = 256
#: ``recursion="auto"``: the observation histories per agent a nested search may end with.
_AUTO_HISTORIES = 64


def successors(beliefs: np.ndarray, T: np.ndarray, O: np.ndarray) -> np.ndarray:
    """``X[b, a, z, s'] = sum_s beliefs[b, s] T[a, s, s'] O[a, s', z]``: every belief's
    unnormalised successors, ``np.einsum("bs,asy,ayz->bazy", beliefs, T, O)`` computed as
    one BLAS product and a broadcast (the three-operand einsum loops over ``b, s, a, s', z``
    at once: about ``|S|`` times the work, 6 of Mars h4's 10 s)."""
    BT = np.tensordot(beliefs, T, axes=([1], [1]))  # (b, a, s')
    return BT[:, :, None, :] * np.swapaxes(O, 1, 2)[None]


def choose_payoffs(model: DecPOMDP, horizon: int) -> str:
    """``"auto"``: the memoised heuristic
    (:func:`~decpomdp.planning.bayes.heuristics.choose_heuristic`) while the beliefs it
    needs, those reachable from ``b0`` within ``H - 2`` steps, are at most
    :data:`_AUTO_BELIEFS` (Dec-Tiger: a few dozen), else ``"bound"`` (GridSmall from ``H = 6``).
    """
    kind = choose_heuristic(model)
    level = model.b0[None, :].astype(float)
    seen = {np.round(model.b0, 11).tobytes()}
    for _ in range(max(horizon - 2, 0)):
        fresh = []
        for lo in range(0, level.shape[0], _AUTO_CHUNK):
            X = successors(level[lo:lo + _AUTO_CHUNK], model.T, model.O)
            X = X.reshape(-1, model.n_states)
            p = X.sum(axis=1)
            for row in X[p > 1e-12] / p[p > 1e-12, None]:
                key = np.round(row, 11).tobytes()
                if key not in seen:
                    seen.add(key)
                    fresh.append(row)
            if len(seen) > _AUTO_BELIEFS:
                return "bound"
        if not fresh:
            break
        level = np.array(fresh)
    return kind


def choose_recursion(model: DecPOMDP, horizon: int, kind: str) -> int:
    """``recursion="auto"``: the recursive payoffs' depth ``K`` from the model, the horizon
    and the heuristic that runs (``kind``, resolved).

    ``K = H - 1`` (every stage but the root's), capped where a nested search grows large:
    the ``k``-step payoffs' nested searches end at histories of ``k - 1`` observations, so
    ``K`` is the largest ``k`` with ``|Z_i|^(k - 1) <= 64`` for every agent (Dec-Tiger,
    GridSmall, fireFighting: 7; boxPushingUAI07: 3; Mars: 3). The recursion is memoised by
    belief, so it is off (0) where the heuristic is not (``"bound"``: too many beliefs are
    reachable from ``b0``), and 0 when ``K < 3``. Measured (docs/planners.md): Dec-Tiger h8
    and Mars h5 are proven with it and not without; GridSmall h6, whose beliefs are many, is
    proven 3x faster without.
    """
    if kind == "bound":
        return 0
    depth = 2
    while depth + 1 <= horizon - 1 and all(
            int(z) ** depth <= _AUTO_HISTORIES for z in model.n_observations):
        depth += 1
    return depth if depth >= 3 else 0


class Payoffs:
    """``u(theta, a)`` for the joint types of an occupancy state (module docstring).

    Parameters
    ----------
    model : flat Dec-POMDP.
    horizon, gamma : ``H`` and the discount.
    kind : one of :data:`PAYOFFS`.
    budget : the search's budget: its meter is ticked per heuristic backup; ``"bound"``
        runs the centralized bound within its time and memory limits (its point backups are
        not the search's work) and raises ``BudgetExceeded`` when one of them stopped it.
    two : the model's two-stage game, if it has one (``Q^dec_3``, module docstring).
    bound_work : ``"bound"`` only: the point backups the centralized bound may spend
        (``None``: until its relative gap is ``1e-3``). When they run out, its upper sets
        so far are used (the MMDP's values if they ran out before its first iteration):
        every one of them is an upper bound, so the payoffs stay valid, only looser, and
        the same on every machine.
    bound_gap : ``"bound"`` only: the relative gap at which the centralized bound stops
        (``None``: ``1e-3``; its exploration depends on it too, so with ``bound_work`` and
        ``bound_gap = 0.01`` it is the very run of ``pomdp_bound``'s defaults).
    depth, nested : the recursive payoffs ``Q^dec_k`` for ``3 <= k <= depth`` (0: off;
        beyond the two-stage game's ``k = 3``), ``nested(eta, steps)`` an upper bound on
        ``V*_steps(eta)`` from a nested search of the search that owns these payoffs
        (:mod:`decpomdp.planning.occupancy.search`).

    Attributes
    ----------
    upper : an upper bound on the decentralized optimum from ``b0`` (``inf`` if none).
    """

    def __init__(self, model: DecPOMDP, horizon: int, gamma: float, kind: str,
                 budget: Budget, two: TwoStageGame | None = None,
                 bound_work: int | None = None, bound_gap: float | None = None,
                 depth: int = 0, nested: Callable[[np.ndarray, int], float] | None = None):
        self.m, self.gamma, self.kind = model, gamma, kind
        self.meter = Meter(budget)
        self.two = two if two is not None and int(np.prod(two.trees)) <= _EXACT_TREES else None
        self.exact3: dict[bytes, np.ndarray] = {}
        self.depth, self.nested = (depth, nested) if nested is not None else (0, None)
        self.recursive: dict[tuple[int, bytes], np.ndarray] = {}
        self.upper = math.inf
        self.heuristic: Heuristic | None = None
        self.bound: PlanResult | None = None
        self.mdp: np.ndarray | None = None  # (H + 1, S) V^MDP_k when the bound has no sets
        if kind == "bound":
            self._run_bound(horizon, budget, bound_work,
                            _BOUND_GAP if bound_gap is None else bound_gap)
        else:
            self.heuristic = Heuristic(model, gamma, kind, meter=self.meter)

    def _run_bound(self, horizon: int, budget: Budget, work: int | None, gap: float) -> None:
        left = budget.time_left()
        if left <= 0.0:  # the search's own time ran out first: a time stop, not a bad limit
            raise BudgetExceeded("time", "computing the centralized bound: no time left")
        bound = pomdp_bound(self.m, horizon, discount=self.gamma, gap=gap,
                            work_limit=work, time_limit=left if math.isfinite(left) else None,
                            memory_limit=budget.memory_limit)
        if bound.budget in ("time", "memory"):
            stop: Literal["time", "memory"] = "time" if bound.budget == "time" else "memory"
            raise BudgetExceeded(stop, f"computing the centralized bound: "
                                 f"{bound.stats.get('budget_message', 'stopped')}")
        self.bound = bound  # its stage-wise upper sets: CentralizedBound.upper_values
        self.upper = float(bound.upper)
        if not bound.extra.has_upper_sets:  # its work ran out in the FIB: the MMDP stands in
            self.mdp = mdp_values(self.m, horizon, self.gamma)

    def __call__(self, flat: np.ndarray, k: int) -> np.ndarray:
        """``u (n_joint_types, A)`` for ``flat (n_joint_types, S) = eta(s, theta)``, ``k``
        stages to go (``k = 1``: the reward)."""
        reward = flat @ self.m.R.T
        if k <= 1:
            return reward
        if k == 3 and self.two is not None:
            return self._per_belief(flat, self._exact3)
        if 3 <= k <= self.depth:
            return self._per_belief(flat, lambda b: self._recursive(b, k))
        if self.heuristic is not None:
            heuristic = self.heuristic
            return type_payoffs(flat, lambda b: heuristic(b, k), self.m.n_joint_actions)
        m, bound = self.m, self.bound
        assert bound is not None
        u = reward
        if self.mdp is not None:
            # Q_MDP: sum_s' (sum_s eta(s, theta) T^a(s, s')) V^MDP_{k-1}(s'), every joint action
            for a in range(m.n_joint_actions):
                u[:, a] += self.gamma * ((flat @ m.T[a]) @ self.mdp[k - 1])
            return u
        for a in range(m.n_joint_actions):
            tau = (flat @ m.T[a])[:, :, None] * m.O[a][None]  # (Theta, S', Z)
            rows = np.ascontiguousarray(tau.transpose(0, 2, 1)).reshape(-1, m.n_states)
            future = bound.extra.upper_values(k - 1, rows).reshape(flat.shape[0], -1).sum(axis=1)
            u[:, a] += self.gamma * future
        return u

    def _per_belief(self, flat: np.ndarray, q: Callable[[np.ndarray], np.ndarray]
                    ) -> np.ndarray:
        """``u[theta] = P(theta) q(b_theta)`` (``q``: ``(A,)`` per belief, asked belief by
        belief in the joint types' order), 0 where ``P(theta) = 0``."""
        A = self.m.n_joint_actions
        return type_payoffs(flat, lambda b: np.array([q(row) for row in b]).reshape(-1, A), A)

    def _eta1(self, b: np.ndarray, a: int) -> np.ndarray:
        """``eta_1(b, a)`` over ``(z^1, ..., z^n, s')`` (joint observations unravel last agent
        fastest): the occupancy state one step after belief ``b`` and joint action ``a``."""
        m = self.m
        return ((b @ m.T[a])[:, None] * m.O[a]).T.reshape(tuple(m.n_observations) + (-1,))

    def _exact3(self, b: np.ndarray) -> np.ndarray:
        """``Q^dec_3(b, a)`` for every joint action ``a``, ``(A,)``, memoised by belief."""
        key = np.round(b, 11).tobytes()
        hit = self.exact3.get(key)
        if hit is not None:
            return hit
        m, two = self.m, self.two
        assert two is not None
        q = b @ m.R.T
        for a in range(m.n_joint_actions):
            self.meter.tick("computing the heuristic")
            eta = self._eta1(b, a)
            found = best_policy(two.payoffs(eta), eta.shape[:-1], two.trees,
                                eta.sum(axis=-1).reshape(-1), meter=self.meter)
            assert found is not None
            q[a] += self.gamma * found[0]
        self.exact3[key] = q
        return q

    def _recursive(self, b: np.ndarray, k: int) -> np.ndarray:
        """``Q^dec_k(b, a) = R(b, a) + gamma Ubar_{k-1}(eta_1(b, a))`` for every joint action,
        ``(A,)``, memoised by ``(k, b)``: ``Ubar`` the upper bound at the root of a nested
        search of ``k - 1`` steps from ``eta_1(b, a)`` (:attr:`nested`; module docstring)."""
        key = (k, np.round(b, 11).tobytes())
        hit = self.recursive.get(key)
        if hit is not None:
            return hit
        m = self.m
        assert self.nested is not None
        q = b @ m.R.T
        for a in range(m.n_joint_actions):
            self.meter.tick("computing the heuristic")
            clustered, _ = cluster_types(self._eta1(b, a))
            q[a] += self.gamma * self.nested(canonical_order(clustered)[0], k - 1)
        self.recursive[key] = q
        return q

    @property
    def beliefs(self) -> int:
        """Beliefs the heuristic memoised (0 for ``"bound"``)."""
        return ((len(self.heuristic.memo) if self.heuristic is not None else 0) + len(self.exact3)
                + len(self.recursive))

    @property
    def fallbacks(self) -> int:
        """Backups where the heuristic fell back to ``Q_MDP`` (memo full)."""
        return self.heuristic.fallbacks if self.heuristic is not None else 0
