"""How the planners use :mod:`decpomdp.budget`: one budget per call, checked cheaply in loops.

Every planner takes ``work_limit`` (units of its own work), ``time_limit`` (seconds),
``memory_limit`` (bytes) or a ready ``budget``; :func:`decpomdp.budget.resolve_budget`
turns them into one :class:`~decpomdp.budget.Budget`. Inner loops call
:meth:`Meter.tick`, which spends one unit of work (when the meter counts work), checks
the clock every call and the process's resident memory every ``every`` calls (reading
it costs a file read);
large allocations call ``budget.reserve(array_bytes(...))`` first. Both raise
:class:`~decpomdp.budget.BudgetExceeded`, which each planner catches where it still
holds its best policy; :func:`guarded` also turns a stray ``MemoryError`` into a
memory ``BudgetExceeded`` so that none escapes.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from decpomdp.budget import Budget, BudgetExceeded, resolve_budget

__all__ = ["resolve_budget", "Meter", "guarded"]


class Meter:
    """Checks ``budget`` in a loop: ``work`` units spent and the time on every tick, the
    memory every ``every`` ticks.

    ``work`` is the units of the algorithm's work one tick stands for (0: the loop is not
    the one the work budget counts); work is checked before time, so that a run that
    a work budget ends stops at the same tick on every machine.
    """

    __slots__ = ("budget", "every", "count", "work")

    def __init__(self, budget: Budget | None, every: int = 256, work: int = 0):
        self.budget, self.every, self.count, self.work = budget, int(every), 0, int(work)

    def tick(self, doing: str = "") -> None:
        """Raise :class:`BudgetExceeded` when work or time is up or (now and then) memory is
        full."""
        if self.budget is None:
            return
        if self.work:
            self.budget.spend(self.work, doing)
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
