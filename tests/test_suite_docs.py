"""docs/benchmarks.md, docs/results.md's suite summary and README's results summary are the
committed data's, and the suite's data agree with Table 1 where the two measure the same
thing."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data" / "suite"


def _script():
    spec = importlib.util.spec_from_file_location("suite_docs", ROOT / "scripts" / "suite_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def data():
    return json.loads((DATA / "records.json").read_text())


def _row(data, problem, criterion, method):
    return next(r for r in data["records"]
                if (r["problem"], r["criterion"], r["method"]) == (problem, criterion, method))


def test_the_page_and_readme_are_generated_from_the_data():
    script = _script()
    data, preamble = script.load()
    assert script.PAGE.read_text() == script.page_text(data, preamble), (
        "docs/benchmarks.md differs from docs/data/suite: run scripts/suite_docs.py")
    assert script.readme_block(data) in script.README.read_text(), (
        "README's results summary differs from docs/data: run scripts/suite_docs.py")
    assert script.results_block(data) in script.RESULTS.read_text(), (
        "docs/results.md's suite summary differs from docs/data/suite: run scripts/suite_docs.py")
    assert script.FIGURE.stat().st_size > 10_000


def test_readmes_summary_is_three_lines_of_the_data(data):
    script = _script()
    block = script.readme_block(data).splitlines()
    assert block[0] == script.START and block[-1] == script.END and len(block) == 5
    table = {r["problem"]: r for r in json.loads(
        (ROOT / "docs" / "data" / "table1.json").read_text())["rows"]}
    grid = table["paper-grid"]
    assert f"{grid['mean']:.3f} ± {grid['stderr']:.3f} on the grid" in block[1]
    assert f"at most {grid['pomdp_upper']:.3f}" in block[1]
    assert f"{sum(c['passed'] for c in data['checks'])} of {len(data['checks'])} checks" in block[2]


def test_the_data_cover_the_default_suite(data):
    from decpomdp.suite import cells_of, default_suite_path, load_suite

    cells = cells_of(load_suite(default_suite_path()))
    assert [r["key"] for r in data["records"]] == [c.key for c in cells]
    timings = json.loads((DATA / "timings.json").read_text())["timings"]
    assert set(timings) == {c.key for c in cells}
    for t in timings.values():  # every record says where it was computed
        assert t["provenance"]["commit"] and t["provenance"]["machine"]["cores"]


def test_planner_rows_end_by_themselves_or_their_work_budget_or_say_otherwise(data):
    """A row its safety time limit stopped depends on the machine: it must say so, in the
    record (complete: false) and on the page (its budget column); there may be few."""
    page = (ROOT / "docs" / "benchmarks.md").read_text()
    stopped = []
    for r in data["records"]:
        if r["status"] == "ok" and not r.get("sampled") and r["budget"] not in (None, "work"):
            assert r["budget"] == "time" and r["complete"] is False
            assert f"| {r['problem']} | {r['method']} | {r['value']:.3f} |" in page
            stopped.append((r["problem"], r["criterion"], r["method"]))
    assert stopped == [("Mars", "paper", "controllers-2")]


def test_the_paper_criterion_repeats_table1(data):
    table = {row["problem"]: row for row in json.loads(
        (ROOT / "docs" / "data" / "table1.json").read_text())["rows"]}
    for problem in ("paper-grid", "dectiger"):
        row = table[problem]
        assert _row(data, problem, "paper", "paper")["value"] == pytest.approx(row["mean"],
                                                                               abs=1e-12)
        assert _row(data, problem, "paper", "random")["value"] == pytest.approx(row["random"],
                                                                                abs=1e-12)
        assert _row(data, problem, "paper", "init")["value"] == pytest.approx(row["init_only"],
                                                                              abs=1e-12)
        bound = _row(data, problem, "paper", "bound")
        assert (bound["value"], bound["upper"]) == pytest.approx(
            (row["pomdp_lower"], row["pomdp_upper"]), abs=1e-12)
        assert _row(data, problem, "paper", "mmdp")["value"] == pytest.approx(
            row["mmdp_bound"], abs=1e-9)
        mbdp = _row(data, problem, "paper", "mbdp-k5")["value"]
        tried = {t["method"]: t["score"] for t in row["planner_detail"]["tried"]}
        assert mbdp == pytest.approx(tried["mbdp"], abs=1e-12)
