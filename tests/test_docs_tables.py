"""docs/mbdp.md's and docs/planners.md's suite tables are scripts/docs_tables.py's rendering of
the committed records, and the prose around them says what the records say."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RECORDS = json.loads((ROOT / "docs" / "data" / "suite" / "records.json").read_text())["records"]
TABLE1 = {row["problem"]: row for row in json.loads(
    (ROOT / "docs" / "data" / "table1.json").read_text())["rows"]}


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("scripts/docs_tables.py")


def _record(problem: str, criterion: str, method: str) -> dict:
    return next(r for r in RECORDS
                if (r["problem"], r["criterion"], r["method"]) == (problem, criterion, method))


def _page(name: str) -> str:
    return " ".join((ROOT / "docs" / name).read_text().split())


@pytest.mark.parametrize("name", ["suite-mbdp", "suite-controllers"])
def test_the_tables_are_the_rendering_of_the_records(script, name):
    page, _ = script.TABLES[name]
    assert script.quoted(page.read_text(), name) == script.render(name, RECORDS), (
        f"{page.name}'s {name} table differs from docs/data/suite: run scripts/docs_tables.py")


def test_a_changed_record_changes_the_table(script):
    """The comparison can fail: one value moved in the last digit shows in the table."""
    changed = [dict(r) for r in RECORDS]
    for r in changed:
        if (r["problem"], r["criterion"], r["method"]) == ("paper-grid", "paper", "mbdp-k8"):
            r["value"] += 1e-3
    page = (ROOT / "docs" / "mbdp.md").read_text()
    assert script.quoted(page, "suite-mbdp") != script.render("suite-mbdp", changed)


def test_the_mbdp_prose_is_the_records():
    grid = {k: _record("paper-grid", "paper", f"mbdp-k{k}")["value"] for k in (3, 5, 8)}
    tiger = {k: _record("dectiger", "paper", f"mbdp-k{k}")["value"] for k in (3, 5, 8)}
    bound = TABLE1["paper-grid"]
    assert grid[5] == pytest.approx(bound["planner"], abs=1e-12)  # Table 1's planner column
    assert max(grid.values()) == grid[8]
    text = _page("mbdp.md")
    assert (f"the best MBDP value, {grid[8]:.3f} at K = 8, is within "
            f"{0.5:.1f} of the bound's lower end") in text
    assert 0 < bound["pomdp_lower"] - grid[8] < 0.5
    assert tiger[8] < tiger[5]  # "Dec-Tiger K = 8 < K = 5"
    reached = total = 0
    for r in RECORDS:
        if r["criterion"] == "literature" and r["method"] == "mbdp-k5" and r["horizon"]:
            total += 1
            values = [_record(r["problem"], "literature", m)["value"]
                      for m in ("mbdp-k3", "mbdp-k5", "mbdp-k8", "imbdp")]
            best = max(v for v in values if v is not None)
            assert best <= r["published"] + 1e-9
            reached += best >= r["published"] - 1e-4
    assert (f"MBDP reaches the published optimum on {reached} of the {total} problems "
            "with one") in text


def test_the_controllers_prose_is_the_records():
    def best(problem):
        rows = [_record(problem, "paper", m) for m in ("controllers-2", "controllers-5")]
        return max((r for r in rows if r["status"] == "ok"), key=lambda r: r["value"])

    grid, tiger = best("paper-grid"), best("dectiger")
    text = _page("planners.md")
    assert (f"The best controllers the suite finds score {grid['value']:.3f} on the grid "
            f"(N = {grid['options']['n_nodes']}) and {tiger['value']:.3f} on Dec-Tiger "
            f"(N = {tiger['options']['n_nodes']})") in text
