"""How the planners use :mod:`decpomdp.budget`: one budget per call, checked cheaply in loops.

Every planner takes ``time_limit`` (seconds), ``memory_limit`` (bytes) or a ready
``budget``; :func:`resolve_budget` turns them into one :class:`~decpomdp.budget.Budget`.
Inner loops call :meth:`Meter.tick`, which checks the clock every call and the
process's resident memory every ``every`` calls (reading it costs a file read);
large allocations call ``budget.reserve(array_bytes(...))`` first. Both raise
:class:`~decpomdp.budget.BudgetExceeded`, which each planner catches where it still
holds its best policy; :func:`guarded` also turns a stray ``MemoryError`` into a
memory ``BudgetExceeded`` so that none escapes.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from decpomdp.budget import Budget, BudgetExceeded
from decpomdp.errors import ConfigError

__all__ = ["resolve_budget", "Meter", "guarded"]


def resolve_budget(
    budget: Budget | None, time_limit: float | None, memory_limit: int | None
) -> Budget:
    """``budget`` if given (then no ``time_limit`` / ``memory_limit``), else a new Budget.

    Raises :class:`~decpomdp.errors.ConfigError` (a ``ValueError``) for a non-positive
    limit or for both forms at once.
    """
    if budget is not None:
        if time_limit is not None or memory_limit is not None:
            raise ConfigError("give either budget or time_limit / memory_limit, not both")
        return budget
    if time_limit is not None and not float(time_limit) > 0:
        raise ConfigError(f"time_limit must be a positive number of seconds, got {time_limit}")
    if memory_limit is not None and not int(memory_limit) > 0:
        raise ConfigError(f"memory_limit must be a positive number of bytes, got {memory_limit}")
    return Budget(
        None if time_limit is None else float(time_limit),
        None if memory_limit is None else int(memory_limit),
    )


class Meter:
    """Checks ``budget`` in a loop: the time on every tick, the memory every ``every`` ticks."""

    __slots__ = ("budget", "every", "count")

    def __init__(self, budget: Budget | None, every: int = 256):
        self.budget, self.every, self.count = budget, int(every), 0

    def tick(self, doing: str = "") -> None:
        """Raise :class:`BudgetExceeded` when time is up or (now and then) memory is full."""
        if self.budget is None:
            return
        self.budget.check_time(doing)
        self.count += 1
        if self.count % self.every == 0:
            self.budget.reserve(0, doing or "the computation so far")


@contextlib.contextmanager
def guarded(doing: str) -> Iterator[None]:
    """Re-raise a ``MemoryError`` inside the block as a memory :class:`BudgetExceeded`."""
    try:
        yield
    except MemoryError as error:
        raise BudgetExceeded("memory", f"out of memory while {doing}: {error}") from None
