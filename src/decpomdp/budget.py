"""Work, time and memory budgets for long computations (planners, bounds, sweeps; SPEC 10).

A :class:`Budget` is made when a computation starts (:func:`resolve_budget`, the one
resolver every planner calls) and checked inside its loops: :meth:`Budget.spend`
counts units of the algorithm's own work (expansions, backups, evaluations,
iterations) against ``work_limit``; :meth:`Budget.check_time` reads the clock;
:meth:`Budget.reserve` is called before every large allocation, with the size
estimated first, e.g. by :func:`array_bytes`. When one runs out it raises
:class:`BudgetExceeded`, which the computation catches at the level where it
still holds its best result so far, and returns that result marked non-optimal
with the name of the budget that ended it (``"work"``, ``"time"`` or ``"memory"``).

**Work is deterministic, time is not.** The same model, settings, seed and work
limit give the same result on any machine and under any load, so every number
that goes into a table, a cache or the docs is computed under a work budget;
time and memory are safety stops, and a result one of them stopped says so
(:func:`is_complete` is False for it) and is never cached as complete.

The memory budget counts the process's resident memory now plus what the
allocation would add, against ``memory_limit`` bytes (default: half of this
machine's physical memory), so that nothing drives the machine into the
kernel's out-of-memory killer.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from decpomdp.errors import ConfigError, DecPOMDPError

__all__ = [
    "Budget",
    "BudgetExceeded",
    "array_bytes",
    "machine_memory",
    "resident_memory",
    "default_memory_limit",
    "parse_memory",
    "resolve_budget",
    "budget_record",
    "is_complete",
    "SAFETY_STOPS",
]

BudgetName = Literal["work", "time", "memory"]

#: The budgets that are safety stops: a result they ended depends on the machine and its load.
SAFETY_STOPS = ("time", "memory")


def is_complete(budget: str | None) -> bool:
    """Whether a result that ``budget`` ended (``None``: none did) is a function of its inputs.

    True for ``None`` and ``"work"`` (deterministic), False for the safety stops
    ``"time"`` and ``"memory"``: such a result is reported but never cached as complete.
    """
    return budget not in SAFETY_STOPS


class BudgetExceeded(DecPOMDPError):
    """A work, time or memory budget ran out; ``budget`` says which, ``message`` what was asked."""

    def __init__(self, budget: BudgetName, message: str):
        self.budget, self.message = budget, message
        super().__init__(f"{budget} budget exhausted: {message}")

    def __reduce__(self):
        return (type(self), (self.budget, self.message))


def machine_memory() -> int:
    """Physical memory of this machine in bytes."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 8 * 2**30


def default_memory_limit() -> int:
    """Half of this machine's physical memory: the default memory budget."""
    return machine_memory() // 2


def resident_memory() -> int:
    """This process's resident set size in bytes (0 where it cannot be read)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):  # pragma: no cover - non-Linux
        try:
            import resource

            return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024
        except Exception:
            return 0


def array_bytes(shape: int | tuple[int, ...], dtype: np.dtype | type = np.float64) -> int:
    """Bytes an array of ``shape`` and ``dtype`` would take (Python ints: no overflow)."""
    if isinstance(shape, int | np.integer):
        shape = (int(shape),)
    n = 1
    for d in shape:
        n *= int(d)
    return n * np.dtype(dtype).itemsize


_UNITS = {"": 1, "b": 1, "k": 2**10, "kb": 2**10, "m": 2**20, "mb": 2**20, "g": 2**30, "gb": 2**30}


def parse_memory(text: str | int | float) -> int:
    """Bytes from ``'4G'``, ``'512M'``, ``'1.5GB'`` or a plain number of bytes."""
    if isinstance(text, int | float):
        value = float(text)
    else:
        s = text.strip().lower().replace("i", "")
        num = s.rstrip("bkmg")
        unit = s[len(num) :]
        if unit not in _UNITS:
            raise ConfigError(f"memory size {text!r}: unit must be one of K, M, G")
        try:
            value = float(num) * _UNITS[unit]
        except ValueError:
            raise ConfigError(
                f"memory size {text!r} is not a number with a unit (4G, 512M)"
            ) from None
    if not value > 0:
        raise ConfigError(f"memory size must be positive, got {text!r}")
    return int(value)


def _clock() -> float:
    """The budgets' clock (tests replace it to make a machine look slower)."""
    return time.perf_counter()


@dataclass
class Budget:
    """A work limit (units), a time limit (seconds) and a memory limit (bytes); ``None``: none.

    Attributes
    ----------
    time_limit : wall-clock seconds from ``start``; ``None`` for no limit.
    memory_limit : bytes of resident memory the process may reach; ``None``
        resolves to :func:`default_memory_limit`.
    work_limit : units of the computation's own work it may spend (:meth:`spend`);
        ``None`` for no limit.
    work : units spent so far.
    start : the clock when the budget was made.
    """

    time_limit: float | None = None
    memory_limit: int | None = None
    work_limit: int | None = None
    start: float = field(default_factory=lambda: _clock())
    work: int = 0

    def __post_init__(self) -> None:
        if self.time_limit is not None and not self.time_limit > 0:
            raise ConfigError(f"time_limit must be positive, got {self.time_limit}")
        if self.memory_limit is None:
            self.memory_limit = default_memory_limit()
        elif not self.memory_limit > 0:
            raise ConfigError(f"memory_limit must be positive, got {self.memory_limit}")
        if self.work_limit is not None and (
            isinstance(self.work_limit, bool)
            or not isinstance(self.work_limit, int | np.integer)
            or self.work_limit < 1
        ):
            raise ConfigError(f"work_limit must be an integer >= 1, got {self.work_limit!r}")

    def spend(self, units: int = 1, doing: str = "") -> None:
        """Count ``units`` of work; raise :class:`BudgetExceeded` (``"work"``) past the limit.

        The units are refused (not counted) when they would take the total past
        ``work_limit``, so ``work <= work_limit`` always holds and the stop falls at
        the same place on every machine.
        """
        if self.work_limit is not None and self.work + units > self.work_limit:
            what = f" while {doing}" if doing else ""
            raise BudgetExceeded("work", f"{self.work_limit} work units spent{what}")
        self.work += int(units)

    def work_left(self) -> float:
        """Units of work left (``inf`` without a work limit)."""
        return math.inf if self.work_limit is None else self.work_limit - self.work

    def out_of_work(self) -> bool:
        """Whether the work limit is spent."""
        return self.work_left() <= 0

    def elapsed(self) -> float:
        """Seconds since ``start``."""
        return _clock() - self.start

    def time_left(self) -> float:
        """Seconds left (``inf`` without a time limit; may be negative)."""
        if self.time_limit is None:
            return float("inf")
        return self.time_limit - self.elapsed()

    def out_of_time(self) -> bool:
        """Whether the time limit has passed."""
        return self.time_left() <= 0.0

    def check_time(self, doing: str = "") -> None:
        """Raise :class:`BudgetExceeded` (``"time"``) once the time limit has passed."""
        if self.out_of_time():
            what = f" while {doing}" if doing else ""
            raise BudgetExceeded("time", f"{self.time_limit:g} s limit reached{what}")

    def fits(self, nbytes: int) -> bool:
        """Whether allocating ``nbytes`` more keeps the process within the memory limit."""
        assert self.memory_limit is not None
        return resident_memory() + int(nbytes) <= self.memory_limit

    def reserve(self, nbytes: int, what: str = "an array") -> None:
        """Raise :class:`BudgetExceeded` (``"memory"``) if ``nbytes`` more would not fit."""
        if not self.fits(nbytes):
            assert self.memory_limit is not None
            raise BudgetExceeded(
                "memory",
                f"{what} needs {nbytes / 2**30:.2f} GiB with {resident_memory() / 2**30:.2f} "
                f"GiB in use and a limit of {self.memory_limit / 2**30:.2f} GiB",
            )

    def check(self, doing: str = "") -> None:
        """Check the time limit and that the process is still within its memory limit."""
        self.check_time(doing)
        self.reserve(0, doing or "the computation so far")


def resolve_budget(
    budget: Budget | None = None,
    time_limit: float | None = None,
    memory_limit: int | str | None = None,
    work_limit: int | None = None,
    *,
    default_work: int | None = None,
) -> Budget:
    """The one budget resolver: ``budget`` if given, else a new :class:`Budget` of the limits.

    Parameters
    ----------
    budget : a ready budget (then none of the limits may be given).
    time_limit : seconds (> 0), a safety stop.
    memory_limit : bytes or a size such as ``"4G"`` (default: half of the machine's memory).
    work_limit : units of work (>= 1).
    default_work : the work limit used when neither ``budget`` nor ``work_limit`` is given
        (a planner's default, so that its numbers are reproducible by default).

    Raises
    ------
    ConfigError
        A non-positive or non-finite limit, or ``budget`` together with a limit.
    """
    if budget is not None:
        if time_limit is not None or memory_limit is not None or work_limit is not None:
            raise ConfigError(
                "give either budget or time_limit / memory_limit / work_limit, not both"
            )
        if not isinstance(budget, Budget):
            raise ConfigError(f"budget must be a decpomdp.budget.Budget, got {budget!r}")
        return budget
    if time_limit is not None:
        try:
            ok = float(time_limit) > 0 and math.isfinite(float(time_limit))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ConfigError(
                f"time_limit must be a positive number of seconds, got {time_limit!r}"
            )
    if isinstance(memory_limit, str):
        memory_limit = parse_memory(memory_limit)
    if memory_limit is not None and not int(memory_limit) > 0:
        raise ConfigError(f"memory_limit must be a positive number of bytes, got {memory_limit}")
    if work_limit is None:
        work_limit = default_work
    return Budget(
        None if time_limit is None else float(time_limit),
        None if memory_limit is None else int(memory_limit),
        work_limit,
    )


def budget_record(budget: Budget, ended: str | None, unit: str) -> dict[str, Any]:
    """The JSON keys that say how a budget was set and used (``work``, ``work_limit``, ...)."""
    return {
        "budget": ended,
        "complete": is_complete(ended),
        "work": int(budget.work),
        "work_unit": unit,
        "work_limit": budget.work_limit,
        "time_limit": budget.time_limit,
    }

