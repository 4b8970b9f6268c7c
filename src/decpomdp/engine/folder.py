"""A results folder: one JSON file per finished cell, written atomically as each arrives.

The sweeps' and the suite's runners share it: :func:`results_folder` locks ``OUT`` (two
runs never write one folder), removes the temp files of a run killed mid-write and makes
the backend; :func:`read_finished` finds the cells already done (their file holds their
key); the runner runs the rest (:func:`cell_failures` names a cell that fails) and
:func:`write_record` writes each record, so that a run killed at any moment (``kill -9``
included) leaves only complete cell files and a rerun finishes the rest.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from decpomdp._atomic import atomic_write_text
from decpomdp._json import to_jsonable
from decpomdp._provenance import git_commit
from decpomdp.engine.backends import Backend, make_backend
from decpomdp.errors import ConfigError, DecPOMDPError, SweepCellError

__all__ = ["locked", "results_folder", "cell_failures", "read_finished", "dump_record",
           "write_record"]


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``OUT/.lock`` so that two runs never write one folder (released even on kill -9)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no advisory locks; run one at a time
        yield
        return
    with open(out / ".lock", "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(f"{out}: another sweep is running in this folder") from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


@contextlib.contextmanager
def results_folder(
    out: Path, backend: str | Backend, workers: int | None, address: str | None
) -> Iterator[tuple[Path, Backend]]:
    """``(OUT/cells, backend)`` for one run writing ``out``: the folder locked, the temp
    files of a run killed mid-write removed, a backend given by name made and closed.

    The checkout's commit is read here, as the run starts, and kept for the process
    (:func:`~decpomdp._provenance.git_commit` is cached): its records name the code that
    ran, not a commit made while it ran."""
    git_commit()
    cells_dir = out / "cells"
    cells_dir.mkdir(parents=True, exist_ok=True)
    with locked(out):
        for stray in cells_dir.glob(".*.tmp"):  # left by a run killed mid-write
            stray.unlink(missing_ok=True)
        runner = make_backend(backend, workers, address) if isinstance(backend, str) else backend
        try:
            yield cells_dir, runner
        finally:
            if isinstance(backend, str):
                runner.close()


@contextlib.contextmanager
def cell_failures(name: str) -> Iterator[None]:
    """A cell's own exception as a :class:`SweepCellError` naming the run (the library's
    errors, which already say what is wrong, pass unchanged)."""
    try:
        yield
    except DecPOMDPError:
        raise
    except Exception as error:
        raise SweepCellError(f"{name}: a cell failed: {type(error).__name__}: "
                             f"{error}") from error


def read_finished(cells_dir: Path, cells: list) -> dict[int, dict[str, Any]]:
    """The records of the cells already finished under ``cells_dir`` (index -> record): each
    cell (anything with ``index``, ``filename`` and ``key``) whose file holds its ``key``."""
    out = {}
    for cell in cells:
        path = cells_dir / cell.filename
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            continue
        except (OSError, ValueError):
            continue  # unreadable: run the cell again and replace the file
        if isinstance(record, dict) and record.get("key") == cell.key:
            out[cell.index] = record
    return out


def dump_record(record: Any) -> str:
    """The text of a record file: indented JSON, no NaN, one final newline."""
    return json.dumps(to_jsonable(record), indent=1, allow_nan=False) + "\n"


def write_record(cells_dir: Path, cell: Any, record: dict[str, Any]) -> dict[str, Any]:
    """Write ``record`` atomically as ``cells_dir / cell.filename``; returns it as a rerun
    will read it back (so a run and its resumption give the same tables)."""
    text = dump_record(record)
    atomic_write_text(cells_dir / cell.filename, text)
    return json.loads(text)

