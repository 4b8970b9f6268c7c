"""The ``.dpomdp`` reader's reward table and the model maths that turns it into ``R``.

Entries give realized rewards ``r(a, s, s', z)``. The table is held at the least
detail the entries read so far need, ``(A, S)``, ``(A, S, S)`` or ``(A, S, S, Z)``,
and refined only when an entry needs more, so the usual ``R: a : s : * : * : r``
files never allocate ``(A, S, S)`` rewards. At the end of the file the model keeps
``R[a, s] = sum_{s'} T[a, s, s'] sum_z O[a, s', z] r(a, s, s', z)`` (SPEC 1).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from decpomdp.errors import ParseError

__all__ = ["expected_reward", "RewardTable", "FULL", "Index"]

#: ``*`` in an entry: every index of an axis (compared by identity).
FULL = slice(None)
#: A resolved field: an index, ``FULL``, an array of joint indices, or a skip marker. Typed
#: ``Any`` because NumPy's stubs reject such unions as subscripts.
Index = Any


def expected_reward(
    T: np.ndarray,
    O: np.ndarray,
    R_next: np.ndarray | None = None,
    R_obs: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Expected rewards ``(R, R_next)`` from realized ones.

    Args:
        T: (A, S, S) transitions.
        O: (A, S, Z) observations, by end state.
        R_next: (A, S, S) reward by end state, or ``None``.
        R_obs: (A, S, S, Z) reward by end state and joint observation, or ``None``
            (takes precedence over ``R_next``).

    Returns:
        ``R`` (A, S) ``= sum_{s'} T[a,s,s'] R_next[a,s,s']`` and ``R_next``
        (for ``R_obs``: ``R_next[a,s,s'] = sum_z O[a,s',z] R_obs[a,s,s',z]``).

    Raises:
        ValueError: neither ``R_next`` nor ``R_obs`` is given.
    """
    if R_obs is not None:
        R_next = np.einsum("ayz,asyz->asy", O, R_obs)
    if R_next is None:
        raise ValueError("expected_reward needs R_next or R_obs")
    return np.einsum("asy,asy->as", T, R_next), R_next


class RewardTable:
    """The rewards read so far, at the least detail that the entries need.

    Args:
        A, S, Z: numbers of joint actions, states and joint observations.
        max_entries: the largest table the reader may allocate.
        error: ``error(message, line)`` builds the :class:`ParseError` to raise.
    """

    def __init__(
        self, A: int, S: int, Z: int, max_entries: int, error: Callable[[str, int], ParseError]
    ):
        self.A, self.S, self.Z = A, S, Z
        self.max_entries = max_entries
        self.error = error
        self.table: np.ndarray = np.zeros((A, S))  # refined to (A,S,S) / (A,S,S,Z) on demand
        self.pending_end_state: dict[int, float] = {}  # see set

    def set(self, a, s, y, z, value, need: int, line: int) -> None:
        """Set ``r(a, s, y, z) = value`` at detail ``need`` (0: (a,s), 1: +s', 2: +z).

        ``value`` is a scalar, or for ``need == 1`` an array over ``s'``, for
        ``need == 2`` one over ``z`` or ``(s', z)``.
        """
        if (
            need == 1
            and a is FULL
            and s is FULL
            and isinstance(y, int)
            and not np.ndim(value)
            and self.table.ndim == 3
        ):
            # "R: * : * : s' : * : r" (fireFighting: one line per end state): one strided
            # pass over (A, S, S) per line would dominate the read; collect them instead
            self.pending_end_state[y] = value
            return
        self.flush()
        R = self.table
        level = R.ndim - 2
        if need > level:
            A, S, Z = self.A, self.S, self.Z
            if need == 2 and A * S * S * Z > self.max_entries:
                raise self.error(
                    f"rewards that depend on the observation need {A * S * S * Z:,} entries "
                    f"(the reader's limit is {self.max_entries:,}, "
                    "decpomdp.io.dpomdp.MAX_ENTRIES)",
                    line,
                )
            shape = (A, S, S) if need == 1 else (A, S, S, Z)
            finer = np.zeros(shape)  # lazily zeroed pages: cheap when R is still all zero
            if R.any():
                finer[...] = R.reshape(R.shape + (1,) * (need - level))
            R = self.table = finer
            level = need
            if need == 1 and a is FULL and s is FULL and isinstance(y, int):
                self.set(a, s, y, z, value, need, line)
                return
        if level == 0:
            R[a, s] = value
            return
        if level == 2 and need == 1 and np.ndim(value):
            value = np.asarray(value)[:, None]  # a value per s', the same for every z
        index: tuple[Index, ...] = (a, s, y) if level == 1 else (a, s, y, z)
        if level == 2 and isinstance(a, np.ndarray) and isinstance(z, np.ndarray):
            for ai in a:  # two index arrays would pair up, not cross
                R[(ai, s, y, z)] = value
        else:
            R[index] = value

    def flush(self) -> None:
        """Apply the collected ``R: * : * : s' : * : r`` entries (one pass, row by row)."""
        if self.pending_end_state:
            ys = np.fromiter(self.pending_end_state, dtype=np.int64)
            self.table[:, :, ys] = np.fromiter(self.pending_end_state.values(), dtype=float)
            self.pending_end_state.clear()

    def expected(
        self, T: np.ndarray, O: np.ndarray, cost: bool
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """``(R, R_next, R_obs)`` of the model: the expectation and the detail the file gave.

        ``cost``: the file's ``values: cost`` (the table holds costs: negate them).
        """
        self.flush()
        Rtab = -self.table if cost else self.table
        R_next = R_obs = None
        if Rtab.ndim == 2:
            R = Rtab
        elif Rtab.ndim == 3:
            R, R_next = expected_reward(T, O, R_next=Rtab)
        else:
            R_obs = Rtab
            R, R_next = expected_reward(T, O, R_obs=Rtab)
        return R, R_next, R_obs
