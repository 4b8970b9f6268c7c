"""Table 1 on docs/results.md is the committed result of a default reproduction, not typed by hand.

``docs/data/table1.json`` and ``table1.md`` are what ``decpomdp reproduce`` wrote at its
defaults (``docs/data/table1.provenance.json`` says when, on which commit and machine).
docs/results.md must show that table verbatim (and the presets' tables), and every number
of the table must be the JSON record's, so that a rerun that changes a number changes the
data file first.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "docs" / "data"
#: The committed reproductions: the default one, the robust preset's and the tuned preset's,
#: with the learning steps per trial each ran.
TABLES = {"table1": 10_000, "table1_robust": 100_000, "table1_tuned": 100_000}


def _record(name: str = "table1"):
    return json.loads((DATA / f"{name}.json").read_text())


@pytest.mark.parametrize("name", TABLES)
def test_the_results_page_shows_the_committed_table_verbatim(name):
    table = (DATA / f"{name}.md").read_text().strip().splitlines()
    page = (ROOT / "docs" / "results.md").read_text()
    for line in table:
        assert line in page, f"docs/results.md lacks this line of docs/data/{name}.md: {line[:80]}"


@pytest.mark.parametrize("name", TABLES)
def test_the_table_is_the_json_record(name):
    record = _record(name)
    lines = [line for line in (DATA / f"{name}.md").read_text().splitlines()
             if line.startswith("| ") and not line.startswith("| Problem")]
    assert len(lines) == len(record["rows"]) >= 2
    for line, row in zip(lines, record["rows"]):
        cells = [c.strip() for c in line.strip("|").split("|")]
        expected = [
            f"{row['paper']:.3f}",
            f"{row['mean']:.3f} ± {row['stderr']:.3f}",
            f"[{row['ci95'][0]:.3f}, {row['ci95'][1]:.3f}]",
            f"{row['init_only']:.3f} ± {row['init_only_stderr']:.3f}",
            f"{row['random']:.3f} ± {row['random_stderr']:.3f}",
            f"{row['mmdp_bound']:.3f}",
            f"[{row['pomdp_lower']:.3f}, {row['pomdp_upper']:.3f}]",
            f"{row['decentralized_upper']:.3f}",
            f"{row['planner']:.3f}",
        ]
        assert cells[1:] == expected, row["problem"]
    assert record["trials"] == 2000 and record["steps"] == TABLES[name] and record["seed"] == 0


@pytest.mark.parametrize("name", TABLES)
def test_the_committed_rows_are_work_budgeted_and_complete(name):
    """Every planner and bound row of the committed run ended by convergence or by its work
    budget, never by a safety stop, so it is what any machine computes."""
    for row in _record(name)["rows"]:
        details = [row["pomdp_detail"], row["decentralized_detail"],
                   *row["planner_detail"]["tried"]]
        for detail in details:
            assert detail["budget"] in (None, "work"), (row["problem"], detail)
        assert re.fullmatch(r"[0-9a-f]{7,40}", json.loads(
            (DATA / f"{name}.provenance.json").read_text())["commit"])


def test_the_prose_on_the_tuned_table_is_its_record():
    """The numbers docs/results.md's tuned paragraph quotes come from the tuned and default
    records."""
    tuned = {r["problem"]: r for r in _record("table1_tuned")["rows"]}
    paper = {r["problem"]: r for r in _record("table1")["rows"]}
    grid, tiger = "paper-grid", "dectiger"
    text = " ".join((ROOT / "docs" / "results.md").read_text().split())
    for quote in (
        f"On the grid, {tuned[grid]['mean']:.2f} is "
        f"{tuned[grid]['mean'] - paper[grid]['mean']:.1f} above `paper`",
        f"centralized bound, {tuned[grid]['pomdp_upper']:.2f}, so no decentralized policy",
        f"On Dec-Tiger, −{-tuned[tiger]['mean']:.2f} is "
        f"{tuned[tiger]['mean'] - paper[tiger]['mean']:.0f} above `paper`",
    ):
        assert quote in text, quote
