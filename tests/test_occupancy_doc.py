"""docs/planners.md's FB-HSVI tables are the benchmark's rendering of its committed record,
and the record says what the page claims of it."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RECORD = json.loads((ROOT / "docs" / "data" / "occupancy.json").read_text())


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("benchmarks/bench_occupancy.py")


def test_the_tables_are_the_rendering_of_the_committed_record(script):
    text = (ROOT / "docs" / "planners.md").read_text()
    start, end = "<!-- occupancy-bench:start -->\n", "\n<!-- occupancy-bench:end -->"
    quoted = text.split(start, 1)[1].split(end, 1)[0]
    assert quoted == script.render(RECORD)


def _case(problem: str, horizon: int) -> dict:
    return next(e for e in RECORD["literature"]
                if e["problem"] == problem and e["horizon"] == horizon)


def test_what_the_page_says_of_the_record():
    tiger7 = _case("dectiger", 7)
    assert tiger7["optimal"] and abs(tiger7["value"] - 9.9935) < 1e-4
    for horizon in (7, 8):  # above the values masplan.org lists for GridSmall
        found = _case("GridSmall", horizon)
        assert found["value"] > {7: 4.4657, 8: 5.2319}[horizon]
        assert not found["optimal"] and found["budget"] == "time"
    tiger, grid = (next(e for e in RECORD["paper"] if e["problem"] == p)
                   for p in ("dectiger", "paper-grid"))
    for row in (tiger, grid):  # between the best decentralized policy and the centralized bound
        assert row["best_decentralized"][0] <= row["upper"] <= row["centralized"][1]
    assert tiger["upper"] < tiger["centralized"][0] / 1.5  # far tighter on Dec-Tiger


def test_the_prose_numbers_are_the_recorded_measurements():
    notes = json.loads((ROOT / "docs" / "data" / "docs_numbers.json").read_text())[
        "docs/planners.md"]["fbhsvi_notes"]
    tiger, cut, two = notes["tiger50"], notes["game_cut"], notes["two_stage"]
    tiger7 = _case("dectiger", 7)
    ratio = two["seconds_before"] / (sum(two["seconds_after"]) / len(two["seconds_after"]))
    best = notes["best_two"]
    compiled = statistics.median(best["seconds_before"]) / statistics.median(best["seconds_after"])
    text = " ".join((ROOT / "docs" / "planners.md").read_text().split())
    for quote in (
        f"({tiger7['value']:.6f}, the published {tiger7['published']:.4f})",
        f"the stage-{tiger['stage']} Bayesian games already have about {tiger['max_types']} "
        "types per agent",
        f"after 2^{cut['branchings_log2']} branchings",
        f"grow to {cut['max_types']:,} per agent and no trial completes within "
        f"{cut['seconds']} s",
        f"at a fixed {two['bg_solutions']:,} BG solutions about {ratio:.1f}x faster",
        f"another {compiled:.1f}x faster, median of 3 runs side by side",
        f"its games are solved {best['games_ratio']:.2f}x faster",
    ):
        assert quote in text, quote
    paper_tiger = next(e for e in RECORD["paper"] if e["problem"] == "dectiger")
    assert paper_tiger["work"] == tiger["bg_solutions"]  # the same 13 games the record shows


def test_the_committed_gridsmall_policy_is_quoted_from_its_file():
    record = json.loads((ROOT / "tests" / "planning" / "data" / "gridsmall_h7_fbhsvi.json")
                        .read_text())
    text = " ".join((ROOT / "docs" / "planners.md").read_text().split())
    assert f"scores the same {record['value']:.6f} by brute force" in text
