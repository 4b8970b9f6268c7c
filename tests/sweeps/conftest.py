"""Fixtures for the sweep tests: the stand-in task on the import path, a sweep file to run."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
# `import sweep_standin` must work here, in spawned pool workers (they inherit sys.path) and in
# CLI subprocesses and Ray workers (they inherit PYTHONPATH).
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))
os.environ["PYTHONPATH"] = os.pathsep.join(
    p for p in (str(HERE), os.environ.get("PYTHONPATH", "")) if p
)

from sweep_standin import STANDIN  # noqa: E402  (needs the path set-up above)


@pytest.fixture
def standin_file(tmp_path: Path) -> Path:
    """The stand-in sweep as a file: 2 problems x 6 points (one grid point fails WoLF)."""
    path = tmp_path / "standin.toml"
    path.write_text(STANDIN)
    return path
