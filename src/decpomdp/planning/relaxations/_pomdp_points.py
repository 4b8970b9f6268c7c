"""Stage-wise point sets of the centralized POMDP bound (private to
:mod:`~decpomdp.planning.relaxations.pomdp`).

Two stores, one entry per stage ``k`` = steps to go (``k = 0`` is the end of
the horizon, where both bounds are exactly 0):

- :class:`LowerSets`: alpha vectors ``alpha[k] (N_k, S)``, each the *exact*
  value vector of a conditional plan: its first joint action ``action[k][i]``
  and, per joint observation ``z``, the index ``succ[k][i, z]`` of the plan it
  continues with at stage ``k - 1``. Vectors are only appended (or removed by
  :meth:`LowerSets.prune`, which remaps the indices), so the property holds at
  any moment and ``max_i alpha[k][i] . b`` is the value of a policy. :class:`_Plans` is
  their frozen copy in a result (:func:`_reachable`: the plans a policy can reach).
- :class:`UpperSets`: per stage the fast-informed-bound Q-vectors ``fib[k] (S, A)``,
  corner values ``corner[k] (S,)`` and belief points ``(b_i, v_i)`` with
  ``v_i >= V*_k(b_i)``; the upper bound at a belief is the smaller of the FIB
  value and the sawtooth interpolation of the points (Hauskrecht, JAIR 2000,
  sections 4.3 and 5.3; Smith and Simmons, UAI 2004 and 2005).

  The Q-vectors bound the *corner decomposition*: for every belief,
  ``Q*_k(b, a) <= sum_s b(s) [R(a, s) + gamma sum_z V*_{k-1}(tau_{s,a,z})]`` with
  ``tau_{s,a,z}(y) = T[a, s, y] O[a, y, z]``, because ``tau_{b,a,z} = sum_s b(s) tau_{s,a,z}``
  and a convex, positively homogeneous ``V*`` is subadditive. The FIB bounds the
  bracket with ``max_a' tau . Q_{k-1, a'}``; :meth:`UpperSets.tighten_base` takes the
  minimum with the same bracket bounded by the current upper bound of stage
  ``k - 1`` (sawtooth included), which is never looser and stays valid.

Every evaluation is positively homogeneous of degree 1, so it accepts
*unnormalised* beliefs ``tau = P(z | b, a) b^{a,z}`` and returns
``P(z | b, a) V(b^{a,z})`` with no division.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from decpomdp.budget import Budget, array_bytes
from decpomdp.planning.relaxations._pomdp_kernels import (
    prepare,
    sawtooth_prepared,
    sawtooth_reference,
)

__all__ = [
    "LowerSets",
    "UpperSets",
    "distinct_rows",
    "belief_key",
    "fast_informed_backup",
]

_CHUNK_BYTES = 32 * 2**20  # working set of one chunk of the NumPy sawtooth evaluation


def belief_key(b: np.ndarray) -> bytes:
    """A hashable key of a belief, equal for beliefs equal to 12 decimals."""
    return np.round(b, 12).tobytes()


def distinct_rows(x: np.ndarray) -> np.ndarray:
    """Indices of the first occurrence of each distinct row of ``x (K, S)`` (to 12 decimals).

    Rows are compared through two fixed random projections of their rounded
    values, which is much cheaper than sorting rows; a false match needs two
    projections to coincide to the last bit.
    """
    if len(x) <= 1:
        return np.arange(len(x))
    weights = np.random.default_rng(12345).random((x.shape[1], 2))
    keys = np.round(x, 12) @ weights
    _, first = np.unique(keys, axis=0, return_index=True)
    return np.sort(first)


class LowerSets:
    """Alpha vectors of conditional plans per stage (see the module docstring).

    ``alpha[0]`` is the single zero vector. Stage ``k >= 1`` starts with the ``A``
    *blind* plans ("always take joint action ``a``", Hauskrecht 2000, section 4.4):
    ``alpha_k^a = R_a + gamma T_a alpha_{k-1}^a``, so every stage is non-empty.
    """

    def __init__(self, T: np.ndarray, R: np.ndarray, gamma: float, horizon: int, n_obs: int):
        A, S = R.shape
        self.n_states, self.n_actions, self.n_obs = S, A, n_obs
        self.alpha: list[np.ndarray] = [np.zeros((1, S))]
        self.action: list[np.ndarray] = [np.zeros(1, dtype=np.int64)]
        self.succ: list[np.ndarray] = [np.zeros((1, n_obs), dtype=np.int64)]
        prev = np.zeros((A, S))
        for k in range(1, horizon + 1):
            blind = R + gamma * np.einsum("asy,ay->as", T, prev)
            self.alpha.append(blind)
            self.action.append(np.arange(A, dtype=np.int64))
            target = np.zeros(A, dtype=np.int64) if k == 1 else np.arange(A, dtype=np.int64)
            self.succ.append(np.repeat(target[:, None], n_obs, axis=1))
            prev = blind

    def value(self, k: int, beliefs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(max_i alpha[k][i] . b, argmax_i)`` for each row of ``beliefs (M, S)``."""
        scores = beliefs @ self.alpha[k].T
        best = scores.argmax(axis=1)
        return scores[np.arange(len(best)), best], best

    def add(self, k: int, alphas: np.ndarray, actions: np.ndarray, succ: np.ndarray) -> None:
        """Append plans to stage ``k``: ``alphas (m, S)``, ``actions (m,)``, ``succ (m, Z)``."""
        if len(alphas):
            self.alpha[k] = np.concatenate([self.alpha[k], alphas])
            self.action[k] = np.concatenate([self.action[k], actions])
            self.succ[k] = np.concatenate([self.succ[k], succ])

    def size(self) -> int:
        """Number of alpha vectors over all stages."""
        return sum(len(a) for a in self.alpha)

    def prune(self, points: list[np.ndarray]) -> None:
        """Keep at stage ``k`` the blind plans, the best plan at each of ``points[k] (m, S)``
        and every plan a kept plan of stage ``k + 1`` continues with; remap the indices.

        The value at every point and at every kept plan is unchanged (each kept
        vector still is the exact value of its plan, whose continuations are kept).
        """
        H = len(self.alpha) - 1
        needed: np.ndarray | None = None
        maps: list[np.ndarray | None] = [None] * (H + 1)
        for k in range(H, 0, -1):
            n = len(self.alpha[k])
            keep = np.zeros(n, dtype=bool)
            keep[: self.n_actions] = True
            if len(points[k]):
                keep[self.value(k, points[k])[1]] = True
            if needed is not None:
                keep[needed] = True
            index = np.full(n, -1, dtype=np.int64)
            index[keep] = np.arange(int(keep.sum()))
            maps[k] = index
            self.alpha[k] = self.alpha[k][keep]
            self.action[k] = self.action[k][keep]
            self.succ[k] = self.succ[k][keep]
            needed = np.unique(self.succ[k]) if k > 1 else None
        for k in range(H, 1, -1):
            remap = maps[k - 1]
            assert remap is not None
            self.succ[k] = remap[self.succ[k]]


class UpperSets:
    """Fast informed bound per stage plus sawtooth points (see the module docstring).

    ``interpolation`` is ``"fib"`` or ``"corner"`` (:mod:`._pomdp_kernels`); ``engine``
    ``"compiled"`` (the Numba kernel) or ``"reference"`` (its NumPy twin); ``budget``,
    when given, is charged ``S A`` point backups per stage of the fast informed bound
    (one per corner ``e_s`` and action, before the stage) and its clock checked;
    ``progress``, when given, hears each stage with an estimate of the time left.
    """

    def __init__(
        self,
        T: np.ndarray,
        Oz: np.ndarray,
        R: np.ndarray,
        gamma: float,
        horizon: int,
        interpolation: str = "fib",
        engine: str = "compiled",
        budget: Budget | None = None,
        progress: Callable[[dict[str, Any]], None] | None = None,
    ):
        A, S = R.shape
        self.n_states, self.n_actions = S, A
        self.fib_mode = interpolation == "fib"
        self.engine = engine
        self.fib = _fast_informed_bound(T, Oz, R, gamma, horizon, budget, progress)
        self.corner = [q.max(axis=1) for q in self.fib]
        self.points: list[np.ndarray] = [np.zeros((0, S)) for _ in range(horizon + 1)]
        self.values: list[np.ndarray] = [np.zeros(0) for _ in range(horizon + 1)]
        self._prepared: list[tuple] = [
            prepare(self.points[k], self.values[k], self.corner[k], self.fib[k])
            for k in range(horizon + 1)
        ]
        self._keys: list[dict[bytes, int]] = [{} for _ in range(horizon + 1)]

    def value(self, k: int, tau: np.ndarray) -> np.ndarray:
        """Upper bound on ``V*_k`` at each row of ``tau (M, S)`` (unnormalised beliefs)."""
        if k == 0:
            return np.zeros(tau.shape[0])
        if self.engine == "reference":
            return sawtooth_reference(
                tau, self.corner[k], self.fib[k], self.points[k], self.values[k], self.fib_mode,
                _CHUNK_BYTES,
            )
        return sawtooth_prepared(tau, self.corner[k], self.fib[k], self._prepared[k], self.fib_mode)

    def add(self, k: int, beliefs: np.ndarray, values: np.ndarray) -> int:
        """Store points ``(b, v)`` at stage ``k`` that improve on the bound there; returns how many.

        A point equal (to 12 decimals) to a stored one lowers that one's value.
        """
        if k == 0 or len(beliefs) == 0:
            return 0
        current = self.value(k, beliefs)
        tol = 1e-12 * (1.0 + np.abs(current))
        better = values < current - tol
        added = 0
        new_rows: list[np.ndarray] = []
        new_values: list[float] = []
        keys = self._keys[k]
        n_old = len(self.values[k])
        for b, v in zip(beliefs[better], values[better]):
            key = belief_key(b)
            i = keys.get(key)
            if i is None:
                keys[key] = n_old + len(new_rows)
                new_rows.append(b)
                new_values.append(v)
            elif i < n_old:
                self.values[k][i] = min(self.values[k][i], v)
            else:
                new_values[i - n_old] = min(new_values[i - n_old], v)
            added += 1
        if new_rows:
            self.points[k] = np.concatenate([self.points[k], np.array(new_rows)])
            self.values[k] = np.concatenate([self.values[k], np.array(new_values)])
        if added:
            self._prepared[k] = prepare(self.points[k], self.values[k], self.corner[k], self.fib[k])
        return added

    def tighten_base(self, k: int, Q: np.ndarray) -> float:
        """Replace stage ``k``'s fast-informed Q-values by ``min(fib[k], Q)``; returns the decrease.

        ``Q (S, A)`` must bound ``R(a, s) + gamma sum_z V*_{k-1}(tau_{s,a,z})`` from above for
        every ``(s, a)``, as the FIB does; then so does the minimum (module docstring).
        """
        new = np.minimum(self.fib[k], Q)
        drop = float(np.max(self.fib[k] - new))
        if drop > 0.0:
            self.fib[k] = new
            self.corner[k] = new.max(axis=1)
            # a point no lower than the new FIB value at itself can no longer tighten anything
            base = (self.points[k] @ new).max(axis=1) if len(self.points[k]) else np.zeros(0)
            useful = self.values[k] < base - 1e-12 * (1.0 + np.abs(base))
            if not useful.all():
                self.points[k] = self.points[k][useful]
                self.values[k] = self.values[k][useful]
                self._keys[k] = {belief_key(b): i for i, b in enumerate(self.points[k])}
            self._prepared[k] = prepare(self.points[k], self.values[k], self.corner[k], new)
        return drop

    def size(self) -> int:
        """Number of stored points over all stages."""
        return sum(len(v) for v in self.values)

    def nbytes_for(self, m: int, k: int) -> int:
        """Bytes the evaluation of ``m`` rows at stage ``k`` allocates (for ``Budget.reserve``)."""
        if self.engine != "reference":
            return array_bytes((m, self.n_actions + 3))
        n = max(len(self.values[k]), 1)
        width = max(self.n_states, self.n_actions)
        chunk = max(1, _CHUNK_BYTES // (8 * n * width))
        return array_bytes((min(m, chunk), n, width)) * 3 + array_bytes((m, self.n_actions + 3))


def _fast_informed_bound(
    T: np.ndarray,
    Oz: np.ndarray,
    R: np.ndarray,
    gamma: float,
    horizon: int,
    budget: Budget | None,
    progress: Callable[[dict[str, Any]], None] | None,
) -> list[np.ndarray]:
    """The FIB Q-values ``(S, A)`` of stages ``0 .. horizon`` (:func:`fast_informed_backup`).

    Each stage is charged to ``budget`` before it is computed (``S A`` point backups, so a
    work limit stops at a stage boundary on every machine), then the clock is checked.
    ``progress`` hears each stage with the time left estimated from the stages so far
    (every stage costs the same: ``A`` products ``(S, S) @ (S, Z A)``).
    """
    A, S = R.shape
    fib = [np.zeros((S, A))]
    start = time.perf_counter()
    for k in range(1, horizon + 1):
        if budget is not None:
            budget.spend(S * A, "computing the fast informed bound")
            budget.check_time("computing the fast informed bound")
        if progress is not None:
            done = time.perf_counter() - start
            eta = done / (k - 1) * (horizon - k + 1) if k > 1 else None
            left = "" if eta is None else f", about {eta:.0f} s left"
            progress({"building": "fast informed bound", "stage": k, "stages": horizon,
                      "eta_seconds": eta, "text": f"fast informed bound: stage {k} of "
                      f"{horizon} ({A} products (S, S) @ (S, Z A), S = {S}){left}"})
        fib.append(fast_informed_backup(T, Oz, R, gamma, fib[-1]))
    return fib


def fast_informed_backup(
    T: np.ndarray, Oz: np.ndarray, R: np.ndarray, gamma: float, Q: np.ndarray
) -> np.ndarray:
    """One fast-informed-bound backup (Hauskrecht 2000, eq. 14): ``(S, A)`` from ``Q (S, A)``.

    ``Q'(s, a) = R(a, s) + gamma sum_z max_a' sum_y T[a, s, y] O[a, y, z] Q(y, a')``.
    Because ``max`` is taken per ``(s, z)`` rather than per belief, ``max_a b . Q'_a``
    bounds the optimal value from above when ``Q`` does.
    """
    A, S = R.shape
    out = np.empty((S, A))
    for a in range(A):
        # X[y, z, a'] = O[a, y, z] Q(y, a'); then sum over y against T[a, s, y].
        X = Oz[a].T[:, :, None] * Q[:, None, :]
        out[:, a] = R[a] + gamma * (T[a] @ X.reshape(S, -1)).reshape(S, -1, Q.shape[1]).max(
            axis=2
        ).sum(axis=1)
    return out


@dataclass(frozen=True)
class _Plans:
    """The lower bound's conditional plans (a frozen copy of :class:`LowerSets`)."""

    alpha: tuple[np.ndarray, ...]  # alpha[k] (N_k, S), k = steps to go
    action: tuple[np.ndarray, ...]  # action[k] (N_k,) joint action
    succ: tuple[np.ndarray, ...]  # succ[k] (N_k, Z) index into stage k - 1



def _reachable(plans: _Plans, horizon: int, b0: np.ndarray) -> _Plans:
    """The plans that the plan-mode policy can reach from ``b0``'s best plan, renumbered.

    Stage ``H`` keeps the start plan alone (so ``argmax_i alpha_i . b0`` still picks it),
    each stage below the plans a kept plan continues with; ``succ`` is remapped.
    """
    keep = [np.zeros(1, dtype=np.int64) for _ in range(horizon + 1)]
    keep[horizon] = np.array([int(np.argmax(plans.alpha[horizon] @ b0))])
    for k in range(horizon, 1, -1):
        keep[k - 1] = np.unique(plans.succ[k][keep[k]])
    succ = [plans.succ[0][keep[0]]]
    for k in range(1, horizon + 1):
        succ.append(np.searchsorted(keep[k - 1], plans.succ[k][keep[k]]).astype(np.int64))
    return _Plans(
        alpha=tuple(plans.alpha[k][keep[k]] for k in range(horizon + 1)),
        action=tuple(plans.action[k][keep[k]] for k in range(horizon + 1)),
        succ=tuple(succ),
    )
