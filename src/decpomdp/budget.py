"""Time and memory budgets for long computations (planners, bounds, sweeps).

A :class:`Budget` is made when a computation starts and checked inside its
loops (:meth:`Budget.check_time`) and before every large allocation
(:meth:`Budget.reserve`, with the size estimated first, e.g. by
:func:`array_bytes`). When either runs out it raises :class:`BudgetExceeded`,
which the computation catches at the level where it still holds its best
result so far, and returns that result marked non-optimal with the name of the
budget that ended it (``"time"`` or ``"memory"``).

The memory budget counts the process's resident memory now plus what the
allocation would add, against ``memory_limit`` bytes (default: half of this
machine's physical memory), so that nothing drives the machine into the
kernel's out-of-memory killer.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Literal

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
]

BudgetName = Literal["time", "memory"]


class BudgetExceeded(DecPOMDPError):
    """A time or memory budget ran out; ``budget`` says which, ``message`` what was asked."""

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


@dataclass
class Budget:
    """A time limit (seconds, ``None``: none) and a memory limit (bytes, ``None``: default).

    Attributes
    ----------
    time_limit : wall-clock seconds from ``start``; ``None`` for no limit.
    memory_limit : bytes of resident memory the process may reach; ``None``
        resolves to :func:`default_memory_limit`.
    start : ``time.perf_counter()`` when the budget was made.
    """

    time_limit: float | None = None
    memory_limit: int | None = None
    start: float = field(default_factory=time.perf_counter)

    def __post_init__(self) -> None:
        if self.time_limit is not None and not self.time_limit > 0:
            raise ConfigError(f"time_limit must be positive, got {self.time_limit}")
        if self.memory_limit is None:
            self.memory_limit = default_memory_limit()
        elif not self.memory_limit > 0:
            raise ConfigError(f"memory_limit must be positive, got {self.memory_limit}")

    def elapsed(self) -> float:
        """Seconds since ``start``."""
        return time.perf_counter() - self.start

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
