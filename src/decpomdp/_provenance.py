"""Where a result was computed: the command, the package and its dependencies, the machine.

Every record of the suite benchmark carries one of these (SPEC 11), so a number in a
table can be traced to the commit, the pinned versions and the CPU that gave it.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import platform
import subprocess
import sys
import time
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

from decpomdp._version import __version__

__all__ = ["provenance", "machine", "git_commit", "dependency_versions", "MeasuredRun"]

#: The dependencies whose versions can change a number (arrays, compiled kernels, RNG).
DEPENDENCIES = ("numpy", "numba", "llvmlite", "scipy", "tqdm", "matplotlib")


@lru_cache(maxsize=1)
def _repo_root() -> Path | None:
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / ".git").exists():
            return parent
    return None


@lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The checkout's commit (``+dirty`` when tracked files differ), or ``None`` outside git."""
    root = _repo_root()
    if root is None:
        return None
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"],
                                capture_output=True, text=True, timeout=10, check=True).stdout
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return commit.strip() + ("+dirty" if dirty.strip() else "")


@lru_cache(maxsize=1)
def dependency_versions() -> dict[str, Any]:
    """Installed versions of :data:`DEPENDENCIES`, and the hash of ``constraints.txt``
    with whether every installed version is the one it pins."""
    installed = {}
    for name in DEPENDENCIES:
        try:
            installed[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            installed[name] = None
    out: dict[str, Any] = {"installed": installed, "constraints_sha256": None,
                           "constraints_match": None}
    root = _repo_root()
    path = root / "constraints.txt" if root is not None else None
    if path is not None and path.exists():
        text = path.read_text(encoding="utf-8")
        out["constraints_sha256"] = hashlib.sha256(text.encode()).hexdigest()
        pins = {}
        for line in text.splitlines():
            name, sep, version = line.partition("==")
            if sep:
                pins[name.strip().lower()] = version.strip()
        out["constraints_match"] = all(
            pins.get(name) in (None, version) for name, version in installed.items()
        )
    return out


@lru_cache(maxsize=1)
def machine() -> dict[str, Any]:
    """CPU model, cores, memory and Python of this machine."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.partition(":")[2].strip()
                break
    except OSError:
        pass
    memory = None
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (AttributeError, ValueError, OSError):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(),
            "memory_gib": None if memory is None else round(memory, 1),
            "python": platform.python_version(), "platform": sys.platform}


def provenance(command: str | None = None) -> dict[str, Any]:
    """The provenance record: command, version, commit, dependencies, machine, date (UTC)."""
    return {
        "command": command if command is not None else " ".join(
            [Path(sys.argv[0]).name, *sys.argv[1:]]),
        "version": __version__,
        "commit": git_commit(),
        "dependencies": dependency_versions(),
        "machine": machine(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
    }


class MeasuredRun:
    """A benchmark run's record, begun as the run starts: the command, its provenance then
    (the checkout that ran, not one made while it ran), and at :meth:`record` the run's
    seconds and the load average before and after it (the machines are shared: a timing
    without its load cannot be read)."""

    def __init__(self, command: str) -> None:
        self.command = command
        self.provenance = provenance(command)
        self.load_before = os.getloadavg()
        self._began = time.perf_counter()

    def record(self, **fields: Any) -> dict[str, Any]:
        """``fields`` between the command and provenance and the run's seconds and load."""
        return {"command": self.command, "provenance": self.provenance, **fields,
                "load_average_before": [round(x, 2) for x in self.load_before],
                "load_average_after": [round(x, 2) for x in os.getloadavg()],
                "seconds": round(time.perf_counter() - self._began, 1)}

    def write(self, path: str | os.PathLike, record: dict[str, Any]) -> None:
        """``record`` as indented JSON at ``path``, atomically."""
        from decpomdp._atomic import atomic_write_text

        atomic_write_text(path, json.dumps(record, indent=1, ensure_ascii=False) + "\n")
