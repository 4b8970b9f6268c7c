"""Shared fixtures: the paper's problems and the path to the shared benchmark files."""

from __future__ import annotations

from pathlib import Path

import pytest

import decpomdp


@pytest.fixture(autouse=True, scope="session")
def _private_result_cache(tmp_path_factory):
    """Tests never read or write the user's result cache (``decpomdp._cache``)."""
    patch = pytest.MonkeyPatch()
    patch.setenv("DECPOMDP_CACHE_DIR", str(tmp_path_factory.mktemp("decpomdp-cache")))
    yield
    patch.undo()

#: ``../shared/problems`` next to the repository (the benchmark files), else the bundled copies.
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "problems"
BUNDLED = Path(decpomdp.__file__).parent / "problems" / "data"
PROBLEMS_DIR = SHARED if SHARED.is_dir() else BUNDLED


@pytest.fixture(scope="session")
def problems_dir() -> Path:
    return PROBLEMS_DIR


@pytest.fixture(scope="session")
def grid():
    return decpomdp.load("paper-grid")


@pytest.fixture(scope="session")
def tiger():
    return decpomdp.load("dectiger", discount=0.95)
