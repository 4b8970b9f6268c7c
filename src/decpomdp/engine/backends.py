"""Where cells run: ``local`` (a process pool here) or ``ray`` (a local Ray or a cluster).

A backend maps one function over a list of argument tuples and yields
``(index, result)`` as each finishes, in whatever order they finish. The
runner writes each result as it arrives, so the order never matters: every
cell's result depends only on the cell (its seeds come from its content), not
on the backend, the number of workers or the order of completion.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from decpomdp.errors import ConfigError, DecPOMDPError, SweepCellError

__all__ = ["Backend", "LocalBackend", "RayBackend", "make_backend", "run_cell", "BACKENDS",
           "RAY_EXTRA"]

#: The backends ``decpomdp sweep --backend`` accepts.
BACKENDS = ("local", "ray")
#: What to install when Ray is missing.
RAY_EXTRA = "pip install 'decpomdp[ray]'"


def run_cell(task: Any, cell: Any) -> dict[str, Any]:
    """Run one cell in a worker: resolve ``task`` (a callable or ``"module:function"``), time it."""
    from decpomdp.engine.cells import resolve_task

    start = time.perf_counter()
    try:
        out = dict(resolve_task(task)(cell))
    except Exception as error:
        # Name the cell: the error crosses a process boundary, which loses the traceback.
        kind = "" if isinstance(error, DecPOMDPError) else f"{type(error).__name__}: "
        raise SweepCellError(f"cell {cell.label}: {kind}{error}") from error
    out["seconds"] = time.perf_counter() - start
    return out


class Backend:
    """Runs calls in parallel; a context manager that releases its workers on exit.

    Attributes
    ----------
    name : ``"local"`` or ``"ray"``.
    workers : how many calls run at once.
    threads_per_task : CPU threads each call may use (``CellTask.threads``).
    """

    name = "backend"
    workers = 1
    threads_per_task = 1

    def map_unordered(
        self, fn: Callable[..., Any], calls: Sequence[tuple]
    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(i, fn(*calls[i]))`` for every ``i``, as each call finishes."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LocalBackend(Backend):
    """A ``ProcessPoolExecutor`` of ``workers`` processes, started with ``spawn``.

    ``spawn`` (not ``fork``) so that workers start clean: no inherited Numba
    thread pools or locks, and the same behaviour on Linux, macOS and Windows.
    The CPUs are shared out: each call may use ``cpu_count // workers`` threads.
    """

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        cpus = os.cpu_count() or 1
        self.workers = int(workers) if workers else cpus
        if self.workers < 1:
            raise ConfigError(f"workers must be >= 1, got {workers}")
        self.threads_per_task = max(1, cpus // self.workers)
        self._pool: ProcessPoolExecutor | None = None

    def map_unordered(self, fn, calls):
        if not calls:
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn")
            )
        futures: dict[Future, int] = {
            self._pool.submit(fn, *args): i for i, args in enumerate(calls)
        }
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in sorted(done, key=futures.__getitem__):
                    yield futures[future], future.result()
        finally:
            for future in pending:
                future.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as error:
        raise ConfigError(
            f"the ray backend needs Ray ({error.name or 'ray'} is not installed); "
            f"install it with: {RAY_EXTRA}"
        ) from None
    return ray


class RayBackend(Backend):
    """Ray tasks of one CPU each: a local Ray of ``workers`` CPUs, or the cluster at ``address``.

    If Ray is already initialised in this process, that instance is used and
    left running; otherwise this backend starts it (``ray.init``) and shuts it
    down on :meth:`close`. With ``address`` (``"auto"``, ``"ray://host:10001"``,
    ``"host:6379"``) it joins the cluster and runs at most ``workers`` cells at
    once (``None``: as many as the cluster schedules).
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        self._ray = _import_ray()
        if workers is not None and int(workers) < 1:
            raise ConfigError(f"workers must be >= 1, got {workers}")
        self.address = address
        self._started = False
        if not self._ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": "ERROR",
                                      "log_to_driver": False}
            if address is None:
                kwargs["num_cpus"] = int(workers) if workers else (os.cpu_count() or 1)
            self._ray.init(address=address, **kwargs)
            self._started = True
        cpus = int(self._ray.cluster_resources().get("CPU", 1))
        self.workers = int(workers) if workers else max(1, cpus)
        self.threads_per_task = 1
        self._remote = None

    def map_unordered(self, fn, calls):
        if not calls:
            return
        ray = self._ray
        # Ray's default retries re-run a cell whose worker died (a lost node); a cell's
        # result depends only on the cell, so a retry gives the same result.
        remote = ray.remote(num_cpus=1)(fn)
        queue = list(enumerate(calls))[::-1]
        running: dict[Any, int] = {}
        try:
            while queue or running:
                while queue and len(running) < self.workers:
                    i, args = queue.pop()
                    running[remote.remote(*args)] = i
                done, _ = ray.wait(list(running), num_returns=1)
                for ref in done:
                    yield running.pop(ref), ray.get(ref)
        finally:
            for ref in running:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()
            self._started = False


def make_backend(name: str, workers: int | None = None, address: str | None = None) -> Backend:
    """``local`` or ``ray`` with ``workers`` (default: the CPU count) and, for Ray, ``address``."""
    if name == "local":
        if address is not None:
            raise ConfigError("--address is for the ray backend; the local backend runs here")
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers, address)
    raise ConfigError(f"unknown backend {name!r} (choose from {', '.join(BACKENDS)})")
