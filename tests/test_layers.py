"""The import layers of decpomdp (``.importlinter``): no import from a lower layer to a higher one.

The contract (issue 14) lists the layers, highest first: cli, commands, sweeps, evaluation,
envs, learning, planning, beliefs, simulate/_kernels, problems, io, models, and the
foundation (errors, budget, statistics, ...); a second contract forbids import circles
between the modules of any package. ``lint-imports`` from the repository root gives the
same report.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / ".importlinter"

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("importlinter") is None,
    reason="import-linter is not installed (pip install -e '.[dev]')",
)


def test_the_layers_contract_exists():
    text = CONFIG.read_text(encoding="utf-8")
    assert "type = layers" in text and "type = acyclic_siblings" in text
    assert "decpomdp.cli\n" in text and "decpomdp.models\n" in text


def test_imports_keep_the_layers_and_have_no_circles(capsys):
    from importlinter.cli import lint_imports

    code = lint_imports(config_filename=str(CONFIG), no_cache=True, no_logo=True)
    report = capsys.readouterr().out
    assert code == 0, report
    assert "3 kept, 0 broken" in report, report
