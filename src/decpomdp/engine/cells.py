"""What a cell is to the engine: its canonical identity and key, its task, its threads.

A *cell* is one independent unit of an experiment (a sweep's problem and config point, a
suite's problem, criterion and method). Its identity is a JSON-able dict of everything
that determines its result; :func:`cell_key` hashes its canonical JSON, so equal content
gives an equal key on any machine. A *task* is the function a worker calls with the
cell's picklable task object; it is named ``"module:function"`` or given as a callable.
"""

from __future__ import annotations

import hashlib
import importlib
import json
from collections.abc import Callable
from typing import Any

from decpomdp.errors import ConfigError

__all__ = ["canonical_json", "cell_key", "resolve_task", "set_threads", "Task"]

#: ``task(cell_task) -> {result keys}``: what a worker runs for one cell.
Task = Callable[[Any], dict[str, Any]]


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no spaces: equal content, equal text, equal hash."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=True)


def cell_key(identity: dict[str, Any]) -> str:
    """The SHA-256 hex digest of ``identity``'s canonical JSON: the cell's key."""
    return hashlib.sha256(canonical_json(identity).encode()).hexdigest()


def resolve_task(spec: str | Task) -> Task:
    """The function named ``"module:function"`` (a callable is returned as it is)."""
    if callable(spec):
        return spec
    module_name, _, name = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ConfigError(f"task {spec!r}: cannot import {module_name!r} ({error})") from None
    task = getattr(module, name, None)
    if not callable(task):
        raise ConfigError(f"task {spec!r}: {module_name} has no function {name!r}")
    return task


def set_threads(threads: int) -> None:
    """Give the compiled engine ``threads`` threads, so that workers do not oversubscribe CPUs."""
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a core dependency
        return
    most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
    numba.set_num_threads(max(1, min(int(threads), most)))
