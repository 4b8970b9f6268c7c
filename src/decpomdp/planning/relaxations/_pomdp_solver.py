"""The centralized POMDP bound's solver (private to :mod:`~decpomdp.planning.relaxations.pomdp`).

:class:`_Solver` holds one run's arrays and both bounds' point sets
(:mod:`~decpomdp.planning.relaxations._pomdp_points`) and does its steps: the point-based
backups of both bounds at a batch of beliefs (:meth:`_Solver.update`), the HSVI and
simulated trajectories that choose those beliefs (:meth:`_Solver.explore`), and the
re-bounding of the fast informed bound's Q-vectors through the stage below
(:meth:`_Solver.tighten_bases`, the corner decomposition). Its memory is estimated from the
sizes alone by :func:`bound_nbytes`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from decpomdp.budget import Budget, array_bytes
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.relaxations._pomdp_points import (
    LowerSets,
    UpperSets,
    belief_key,
    distinct_rows,
)

#: Bytes of the corners' successors kept in memory, or built at once per chunk.
_CORNER_CHUNK = 64 * 2**20

#: Rounds of one action per belief before the remaining candidates of an upper backup.
_ROUNDS = 2
#: Actions (those of highest upper bound) on which the lower bound is backed up.
_LOWER_ACTIONS = 4

#: How a trajectory chooses its actions: greedy on the upper bound (HSVI), on the
#: lower bound, on the MMDP's Q-values (QMDP), or uniformly at random.
_MODES = ("upper", "lower", "qmdp", "random")


def bound_nbytes(n_actions: int, n_states: int, n_observations: int, horizon: int) -> int:
    """Bytes the bound allocates beyond the flat model, estimated from the sizes alone.

    ``O`` by observation ``(A, Z, S)``; one action's fast-informed backup, ``(S, Z A)``
    twice; four ``(H + 1, S, A)`` stage arrays (the FIB, the blind plans, the MMDP's
    ``Q`` and the points' kernel arrays); the corners' successors, at most two chunks of
    :data:`_CORNER_CHUNK` (:meth:`_Solver._corner_chunks`). The point sets grow during the
    run and are checked as they do (:meth:`_Solver.branch`).
    """
    A, S, Z, H = (int(n_actions), int(n_states), int(n_observations), int(horizon))
    corners = min(array_bytes((S * A * Z, S)), max(_CORNER_CHUNK, array_bytes((A * Z, S))))
    return (array_bytes((A, Z, S)) + 2 * array_bytes((S, Z * A))
            + 4 * array_bytes((H + 1, S, A)) + 2 * corners)


@dataclass
class _Solver:
    """The state of one run: the model's arrays, both bounds' point sets, the visited beliefs."""

    T: np.ndarray
    Oz: np.ndarray
    R: np.ndarray
    b0: np.ndarray
    gamma: float
    horizon: int
    lower: LowerSets
    upper: UpperSets
    qmdp: np.ndarray  # (H, S, A): MMDP Q-values, qmdp[t] with H - t steps to go
    budget: Budget
    visited: list[np.ndarray] = field(default_factory=list)
    keys: list[dict[bytes, int]] = field(default_factory=list)
    spread: float = 0.5  # share of HSVI trajectories that draw a non-greedy action

    def __post_init__(self) -> None:
        self._corners: tuple[int, np.ndarray, np.ndarray] | None = None
        # reading the resident memory costs a file read: the meter checks it every 64 backups
        self._meter = Meter(self.budget, every=64)

    def tighten_bases(self) -> float:
        """Re-bound every stage's FIB Q-values through the current upper bound (bottom up).

        ``Q'_k(s, a) = R(a, s) + gamma sum_z U_{k-1}(tau_{s,a,z})``, ``tau_{s,a,z}(y) =
        T[a, s, y] O[a, y, z]`` (the successors of the corners, :meth:`_corner_chunks`);
        see :class:`UpperSets`.
        Returns the largest decrease of a Q-value.
        """
        A, S = self.R.shape
        Z = self.Oz.shape[1]
        chunks = self._corner_chunks()
        drop = 0.0
        for k in range(1, self.horizon + 1):
            # one point backup per corner and action: S A of them per stage
            self.budget.spend(S * A, "tightening the fast informed bound")
            self.budget.check_time("tightening the fast informed bound")
            values = np.zeros(S * A * Z)
            for lo, rows, live in chunks():
                values[lo + live] = self.upper.value(k - 1, rows)
            Q = self.R.T + self.gamma * values.reshape(S, A, Z).sum(axis=2)
            drop = max(drop, self.upper.tighten_base(k, Q))
        return drop

    def _corner_chunks(self) -> Callable[[], Any]:
        """The corners' successors ``tau_{s,a,z}`` with positive mass, in chunks of states.

        Returns a function yielding ``(offset, rows, live)`` per chunk: ``rows`` the
        successors of the chunk's ``(s, a, z)`` with positive mass and ``live`` their flat
        indices from ``offset``. Kept in memory when the whole set takes at most 64 MiB,
        else rebuilt chunk by chunk on each pass (each chunk reserved in the budget).
        """
        A, S = self.R.shape
        Z = self.Oz.shape[1]
        per_state = array_bytes((A * Z, S))
        step = max(1, _CORNER_CHUNK // per_state)

        def build(lo: int) -> tuple[int, np.ndarray, np.ndarray]:
            hi = min(S, lo + step)
            self.budget.reserve(per_state * (hi - lo) * 2, "the corners' successors")
            # tau[s, a, z, y] = T[a, s, y] O[a, y, z] for the chunk's states s
            tau = self.T[:, lo:hi].transpose(1, 0, 2)[:, :, None, :] * self.Oz[None]
            tau = tau.reshape(-1, S)
            live = np.flatnonzero(tau.sum(axis=1) > 0.0)
            return lo * A * Z, np.ascontiguousarray(tau[live]), live

        if self._corners is None and per_state * S <= _CORNER_CHUNK:
            self._corners = build(0)
        if self._corners is not None:
            cached = self._corners
            return lambda: iter([cached])
        return lambda: (build(lo) for lo in range(0, S, step))

    def branch(self, k: int, beliefs: np.ndarray, actions: np.ndarray, lower: bool = True):
        """Successors of ``(b_j, a_j)`` for each row, with the stage ``k - 1`` bounds there.

        Returns ``tau (m, Z, S)`` (unnormalised: ``tau[j, z].sum() = P(z | b_j, a_j)``),
        ``uv (m, Z)`` the upper bound at each successor and ``QU (m,)``
        ``= b_j . R_{a_j} + gamma sum_z uv``; with ``lower`` also ``lv``, ``li (m, Z)``
        (the best plan of stage ``k - 1`` at each successor) and ``QL (m,)``.
        """
        m, S = beliefs.shape
        A, Z = self.Oz.shape[:2]
        nbytes = array_bytes((m, S)) + array_bytes((m, Z, S)) * 3 + self.upper.nbytes_for(
            m * Z, k - 1
        )
        # the work first (m point backups), so that a work limit stops every machine at the
        # same backup; a large request is reserved now, small ones are left to the meter
        self.budget.spend(m, "backing up beliefs")
        if nbytes > 2**24:
            self.budget.reserve(nbytes, "the successor beliefs of a backup")
        self._meter.tick("backing up beliefs")
        predicted = np.empty((m, S))
        for a in np.unique(actions):
            sel = actions == a
            predicted[sel] = beliefs[sel] @ self.T[a]
        tau = predicted[:, None, :] * self.Oz[actions]  # (m, Z, S)
        flat = tau.reshape(-1, S)
        live = flat.sum(axis=1) > 0.0
        rb = np.einsum("ms,ms->m", beliefs, self.R[actions])
        uv = np.zeros(m * Z)
        uv[live] = self.upper.value(k - 1, flat[live])
        uv = uv.reshape(m, Z)
        out = {"tau": tau, "uv": uv, "QU": rb + self.gamma * uv.sum(axis=1)}
        if lower:
            lv = np.zeros(m * Z)
            li = np.zeros(m * Z, dtype=np.int64)
            lv[live], li[live] = self.lower.value(k - 1, flat[live])
            lv, li = lv.reshape(m, Z), li.reshape(m, Z)
            out.update(lv=lv, li=li, QL=rb + self.gamma * lv.sum(axis=1))
        return out

    def backup(self, k: int, beliefs: np.ndarray, lower: bool = True) -> dict[str, np.ndarray]:
        """Both bounds' one-step backups at ``beliefs (K, S)`` with ``k`` steps to go.

        Returns ``QU (K, A)``: upper bounds on ``Q*_k(b, a)``, the smaller of the backup
        ``b . R_a + gamma sum_z U_{k-1}(tau_{b,a,z})`` and ``b . Q_{k, a}`` (the stage's FIB
        vectors, themselves upper bounds on ``Q*_k``). Actions are backed up in two rounds,
        first the best by ``b . Q_{k, a}``, then only those whose ``b . Q_{k, a}`` exceeds the
        best backed-up value (the others cannot be the maximum, and keep ``b . Q_{k, a}``).
        With ``lower``: ``QL (K, A)`` (``-inf`` where not backed up) and ``li (K, A, Z)``,
        for the actions whose upper bound exceeds the lower bound's current value at ``b``
        (no other action can improve it), and ``L (K,)`` that current value.
        """
        K = len(beliefs)
        A, Z = self.Oz.shape[:2]
        base = beliefs @ self.upper.fib[k]  # (K, A)
        QU = base.copy()
        done = np.zeros((K, A), dtype=bool)
        best = np.full(K, -np.inf)
        for round_ in range(_ROUNDS + 1):
            open_ = (base > best[:, None]) & ~done
            if round_ < _ROUNDS:
                # one action per belief: its best by b . Q_{k, a} among those still open
                i = np.flatnonzero(open_.any(axis=1))
                a = np.where(open_[i], base[i], -np.inf).argmax(axis=1)
            else:
                i, a = np.nonzero(open_)
            if len(i) == 0:
                break
            QU[i, a] = np.minimum(self.branch(k, beliefs[i], a, lower=False)["QU"], base[i, a])
            done[i, a] = True
            best = np.where(done, QU, -np.inf).max(axis=1)
        out = {"QU": QU}
        if lower:
            current = self.lower.value(k, beliefs)[0]
            QL = np.full((K, A), -np.inf)
            li = np.zeros((K, A, Z), dtype=np.int64)
            hopeful = QU > current[:, None] + 1e-12 * (1.0 + np.abs(current[:, None]))
            if A > _LOWER_ACTIONS:
                # the lower bound is backed up on the actions of highest upper bound only
                top = np.argsort(-QU, axis=1)[:, :_LOWER_ACTIONS]
                mask = np.zeros_like(hopeful)
                np.put_along_axis(mask, top, True, axis=1)
                hopeful &= mask
            i, a = np.nonzero(hopeful)
            if len(i):
                got = self.branch(k, beliefs[i], a, lower=True)
                QL[i, a], li[i, a] = got["QL"], got["li"]
            out.update(QL=QL, li=li, L=current)
        return out

    def update(self, k: int, beliefs: np.ndarray) -> int:
        """Point-based backups of both bounds at ``beliefs (K, S)`` (stage ``k``); returns changes.

        The lower bound gains the plan ``(a*, i(z))`` at each belief where it beats
        the stage's best vector there; the upper bound gains ``(b, max_a QU)``.
        """
        out = self.backup(k, beliefs, lower=True)
        K = len(beliefs)
        rows = np.arange(K)
        best = out["QL"].argmax(axis=1)
        nxt = out["li"][rows, best]  # (K, Z)
        current = out["L"]
        gain = out["QL"][rows, best] > current + 1e-12 * (1.0 + np.abs(current))
        changes = 0
        if gain.any():
            a, nz = best[gain], nxt[gain]
            cont = self.lower.alpha[k - 1][nz]  # (m, Z, S)
            mixed = (self.Oz[a] * cont).sum(axis=1)  # (m, S): sum_z O[a, y, z] alpha_z(y)
            alphas = np.empty_like(mixed)
            for action in np.unique(a):
                sel = a == action
                alphas[sel] = self.R[action] + self.gamma * (mixed[sel] @ self.T[action].T)
            first = distinct_rows(alphas)
            self.lower.add(k, alphas[first], a[first], nz[first])
            changes += len(first)
        changes += self.upper.add(k, beliefs, out["QU"].max(axis=1))
        return changes

    def remember(self, k: int, beliefs: np.ndarray) -> None:
        """Record the distinct beliefs visited with ``k`` steps to go."""
        keys, new = self.keys[k], []
        for b in beliefs:
            key = belief_key(b)
            if key not in keys:
                keys[key] = len(keys)
                new.append(b)
        if new:
            self.visited[k] = np.concatenate([self.visited[k], np.array(new)])

    def bounds(self) -> tuple[float, float]:
        """``(lower, upper)`` at ``b0``."""
        b0 = self.b0[None, :]
        return float(self.lower.value(self.horizon, b0)[0][0]), float(
            self.upper.value(self.horizon, b0)[0]
        )

    def _upper_actions(
        self,
        k: int,
        t: int,
        beliefs: np.ndarray,
        QU: np.ndarray,
        eps: float,
        gen: np.random.Generator,
    ) -> np.ndarray:
        """HSVI's actions: greedy on ``QU`` for the first trajectory at each belief; the others
        draw among the actions that may still be optimal, in proportion to their excess
        ``QU(b, a) - L(b) - eps gamma^{-t}``, so that a batch refutes several at once.
        """
        actions = QU.argmax(axis=1)
        if self.spread <= 0.0 or len(actions) < 2:
            return actions
        low = self.lower.value(k, beliefs)[0]
        excess = np.maximum(QU - low[:, None] - _excess_threshold(eps, self.gamma, t), 0.0)
        draw = (gen.random(len(actions)) < self.spread) & (excess.sum(axis=1) > 0.0)
        draw[0] = False
        if draw.any():
            cum = np.cumsum(excess[draw], axis=1)
            u = gen.random(int(draw.sum()))[:, None] * cum[:, -1:]
            actions[draw] = np.minimum((u >= cum).sum(axis=1), QU.shape[1] - 1)
        return actions

    def explore(self, modes: np.ndarray, eps: float, gen: np.random.Generator) -> int:
        """One batch of trajectories from ``b0`` (one per entry of ``modes``), then backups.

        Forward: at each stage the trajectories' distinct beliefs get their upper
        Q-values (and lower ones where a trajectory needs them), each picks its action by its mode,
        and its observation by ``P(z | b, a)`` (simulated modes) or by the excess
        gap (``"upper"``, HSVI); an HSVI trajectory ends where no observation has
        a positive excess. Backward: the visited beliefs are backed up from the
        last stage to the first, so improvements reach ``b0``. Returns the number
        of changes to the point sets.
        """
        H = self.horizon
        A = self.R.shape[0]
        beliefs = np.repeat(self.b0[None, :], len(modes), axis=0)
        path: list[np.ndarray] = []
        changes = 0
        for t in range(H):
            k = H - t
            self.budget.check_time("exploring beliefs")
            first = distinct_rows(beliefs)
            uniq = beliefs[first]
            inverse = _inverse(beliefs, uniq)
            self.remember(k, uniq)
            path.append(uniq)
            if k == 1:
                break
            need_lower = bool((modes == 1).any())
            out = self.backup(k, uniq, lower=need_lower)
            out = {key: value[inverse] for key, value in out.items()}
            actions = np.empty(len(modes), dtype=np.int64)
            for m, mode in enumerate(_MODES):
                sel = modes == m
                if not sel.any():
                    continue
                if mode == "upper":
                    actions[sel] = self._upper_actions(k, t, beliefs[sel], out["QU"][sel], eps,
                                                       gen)
                elif mode == "lower":
                    actions[sel] = out["QL"][sel].argmax(axis=1)
                elif mode == "qmdp":
                    actions[sel] = (beliefs[sel] @ self.qmdp[t]).argmax(axis=1)
                else:
                    actions[sel] = gen.integers(0, A, size=int(sel.sum()))
            hsvi = modes == 0
            chosen = self.branch(k, beliefs, actions, lower=bool(hsvi.any()))
            tau = chosen["tau"]  # (K, Z, S)
            prob = tau.sum(axis=2)  # (K, Z)
            weight = prob.copy()
            if hsvi.any():
                threshold = _excess_threshold(eps, self.gamma, t + 1)
                excess = np.maximum(chosen["uv"] - chosen["lv"] - prob * threshold, 0.0)
                weight[hsvi] = excess[hsvi]
            total = weight.sum(axis=1)
            alive = total > 0.0
            if not alive.any():
                break
            u = gen.random(len(modes))
            cum = np.cumsum(weight[alive], axis=1)
            z = np.minimum((u[alive, None] * cum[:, -1:] >= cum).sum(axis=1), weight.shape[1] - 1)
            tau = tau[alive, z]
            beliefs = tau / tau.sum(axis=1, keepdims=True)
            modes = modes[alive]
        for t in range(len(path) - 1, -1, -1):
            self.budget.check_time("backing up beliefs")
            changes += self.update(H - t, path[t])
        return changes



def _inverse(rows: np.ndarray, distinct: np.ndarray) -> np.ndarray:
    """For each row of ``rows``, the index of the equal row of ``distinct`` (to 12 decimals)."""
    lookup = {belief_key(b): i for i, b in enumerate(distinct)}
    return np.array([lookup[belief_key(b)] for b in rows], dtype=np.int64)


def _excess_threshold(eps: float, gamma: float, t: int) -> float:
    """HSVI's target width at depth ``t``: ``eps gamma^{-t}`` (``inf`` past the first step at 0)."""
    if gamma == 0.0:
        return eps if t == 0 else np.inf
    with np.errstate(over="ignore"):
        return float(eps * gamma ** (-t))
