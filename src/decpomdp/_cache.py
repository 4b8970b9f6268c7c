"""A cache of results that depend only on a model and settings (the reference rows of Table 1).

Entries are JSON files under :func:`cache_dir`, one per (kind, key): the key is a
dict of everything the result depends on (the model's content hash, the
settings, the library version and :data:`SCHEMA`), and the file name is the
SHA-256 of its canonical JSON. Files are written atomically; a file that cannot
be read or whose stored key differs is treated as missing and recomputed, so a
damaged cache never changes a result.

The folder is ``$DECPOMDP_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/decpomdp``,
else ``~/.cache/decpomdp``. Deleting it is always safe.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from decpomdp._atomic import atomic_write_text
from decpomdp._json import to_jsonable
from decpomdp._version import __version__

__all__ = ["cache_dir", "ResultCache", "SCHEMA"]

#: Bumped whenever a cached computation changes its numbers for the same key.
SCHEMA = 1


def cache_dir() -> Path:
    """The folder of the result cache (see the module docstring)."""
    if os.environ.get("DECPOMDP_CACHE_DIR"):
        return Path(os.environ["DECPOMDP_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "decpomdp"


def _canonical(key: dict[str, Any]) -> str:
    return json.dumps(to_jsonable(key), sort_keys=True, separators=(",", ":"))


class ResultCache:
    """JSON results keyed by what they depend on; ``enabled=False`` always recomputes.

    Parameters
    ----------
    enabled : read and write the cache (``False``: compute every time, store nothing).
    folder : where the files live (default :func:`cache_dir`).
    """

    def __init__(self, enabled: bool = True, folder: str | os.PathLike | None = None):
        self.enabled = bool(enabled)
        self.folder = Path(folder) if folder is not None else cache_dir()
        self.hits = 0
        self.misses = 0
        self.incomplete = 0  # computed values not stored: a safety stop ended them

    def _path(self, kind: str, key: dict[str, Any]) -> Path:
        digest = hashlib.sha256(f"{kind}\n{_canonical(key)}".encode()).hexdigest()
        return self.folder / kind / f"{digest[:32]}.json"

    def get(self, kind: str, key: dict[str, Any]) -> Any | None:
        """The stored value for ``(kind, key)``, or ``None``."""
        if not self.enabled:
            return None
        path = self._path(kind, key)
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        if record.get("key") != json.loads(_canonical(key)):
            return None
        return record.get("value")

    def put(self, kind: str, key: dict[str, Any], value: Any) -> None:
        """Store ``value`` (JSON-able) for ``(kind, key)``; a failure to write is not an error."""
        if not self.enabled:
            return
        record = {"kind": kind, "key": json.loads(_canonical(key)), "value": to_jsonable(value)}
        try:
            atomic_write_text(self._path(kind, key), json.dumps(record, indent=1) + "\n")
        except OSError:  # a read-only or full cache folder only costs a recomputation
            pass

    def get_or_compute(
        self,
        kind: str,
        key: dict[str, Any],
        compute: Callable[[], Any],
        complete: Callable[[Any], bool] | None = None,
    ) -> Any:
        """The cached value, or ``compute()`` stored and returned (as its JSON form).

        ``complete(value)`` False (a time or memory safety stop ended the computation, so
        the value depends on the machine) returns the value without storing it: only
        results that are a function of ``key`` are cached.
        """
        key = {**key, "version": __version__, "schema": SCHEMA}
        value = self.get(kind, key)
        if value is not None:
            self.hits += 1
            return value
        self.misses += 1
        value = to_jsonable(compute())
        if complete is None or complete(value):
            self.put(kind, key, value)
        else:
            self.incomplete += 1
        return value
