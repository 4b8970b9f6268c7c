"""Shared fixtures: the paper's problems and the path to the shared benchmark files."""

from __future__ import annotations

from pathlib import Path

import pytest

import decpomdp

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
