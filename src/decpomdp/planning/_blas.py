"""Run NumPy's OpenBLAS single-threaded inside the planners.

The planners make many small BLAS/LAPACK calls (a 324x324 solve, (S, S) matrix
products). On a machine shared with other processes, OpenBLAS's worker threads
spin while waiting for cores, and such calls become 20-50 times slower than on
one thread (measured: a 324x324 solve, 79 ms threaded vs 1.6 ms single-threaded
under a load average of 9 on 2 cores). ``OPENBLAS_NUM_THREADS=1`` would fix it,
but only before NumPy is imported, so the thread count is set through the
library's own ``*_set_num_threads`` entry point for the duration of a call and
restored afterwards. Where the library cannot be found this does nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

__all__ = ["single_threaded_blas", "blas_single_threaded"]

F = TypeVar("F", bound=Callable[..., Any])


@functools.lru_cache(maxsize=1)
def _entry_points() -> tuple[Any, Any] | None:
    try:
        import numpy  # noqa: F401  (loads OpenBLAS)

        with open("/proc/self/maps") as maps:
            paths = sorted({line.split()[-1] for line in maps if "openblas" in line.lower()})
        for path in paths:
            lib = ctypes.CDLL(path)
            for prefix in ("scipy_openblas", "openblas"):
                for suffix in ("64_", ""):
                    setter = getattr(lib, f"{prefix}_set_num_threads{suffix}", None)
                    getter = getattr(lib, f"{prefix}_get_num_threads{suffix}", None)
                    if setter is not None and getter is not None:
                        getter.restype = ctypes.c_int
                        return setter, getter
    except (OSError, ValueError, AttributeError):
        return None
    return None


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Within the block, OpenBLAS uses one thread (re-entrant; restores the old count)."""
    points = _entry_points()
    if points is None:
        yield
        return
    setter, getter = points
    before = int(getter())
    setter(1)
    try:
        yield
    finally:
        setter(before)


def blas_single_threaded(function: F) -> F:
    """Decorator form of :func:`single_threaded_blas`."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with single_threaded_blas():
            return function(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
