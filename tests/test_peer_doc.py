"""docs/peer.md's table is benchmarks/peer.py's rendering of its committed record, the
record holds what the page says was run, and the script's measuring pieces do what its
docstring says (on stand-in children: no planner runs here)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RECORD = json.loads((ROOT / "docs" / "data" / "peer" / "records.json").read_text())


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("benchmarks/peer.py")


def test_the_table_is_the_rendering_of_the_committed_record(script):
    assert script.quoted((ROOT / "docs" / "peer.md").read_text()) == script.render(RECORD)


def test_the_record_ran_what_the_page_says(script):
    assert RECORD["peer"]["commit"] == "90b33e7"
    assert [(c["problem"], c["horizon"]) for c in RECORD["cases"]] == [
        script.parse_case(c) for c in script.DEFAULT_CASES]
    # the first run's commit, where `decpomdp plan` without a method ran GMAA*-ICE
    first = RECORD["merged"][0]["ours"] if "merged" in RECORD else RECORD["ours"]["commit"]
    for case in RECORD["cases"]:
        problem, horizon = case["problem"], case["horizon"]
        solves = case["solves"]
        assert list(solves) == ["peer", "default", "exact", "fbhsvi"]
        limit = f"--time-limit {RECORD['time_limit']:g}"
        assert solves["peer"]["command"].endswith(
            f"peer_driver.py {RECORD['peer']['path']} {script.PEER_SCRIPTS[problem]} {horizon}")
        for name in ("default", "exact", "fbhsvi"):
            command = solves[name]["command"]
            assert f"-m decpomdp plan {problem} --horizon {horizon} --discount 1 --json" in command
            assert limit in command
        assert "--method" not in solves["default"]["command"]
        assert solves["default"]["ours_commit"] != first
        exact = solves["exact"]
        assert "--method exact" in exact["command"] or (
            exact["ours_commit"] == first and "--method" not in exact["command"])
        recursion = {"dectiger": horizon - 1, "Mars": 3}.get(problem)
        fbhsvi = solves["fbhsvi"]["command"]
        assert fbhsvi.endswith(f"--method fbhsvi --recursion {recursion}" if recursion
                               else "--method fbhsvi")


def test_the_page_is_written_between_its_markers(script, tmp_path):
    start, end = script.MARKERS
    page = tmp_path / "page.md"
    page.write_text(f"# Title\n\n{start}\n{end}\n\nAfter.\n")
    script.write_page(page, "| a |\n|---|")
    script.write_page(page, "| b |\n|---|")  # again, over a table already there
    assert page.read_text() == f"# Title\n\n{start}\n| b |\n|---|\n{end}\n\nAfter.\n"
    assert script.quoted(page.read_text()) == "| b |\n|---|"


def test_a_proven_value_is_the_published_optimum_where_there_is_one():
    for case in RECORD["cases"]:
        if case["published"] is None:
            continue
        for solve in case["solves"].values():
            if solve["proven"]:  # optima.csv holds some values to 3-4 decimals only
                assert solve["value"] == pytest.approx(case["published"], abs=1e-3)


def test_a_child_is_measured_and_killed_past_its_limit(script):
    env = dict(os.environ)
    done = script.run_child([sys.executable, "-c", "x = bytearray(64 << 20); print('ok')"],
                            60, ROOT, env)
    assert done["stdout"] == "ok\n" and not done["killed"] and done["returncode"] == 0
    assert done["peak_kib"] >= 64 << 10  # ru_maxrss in KiB, this child's own
    slow = script.run_child([sys.executable, "-c", "import time; time.sleep(60)"], 0.5, ROOT,
                            env)
    assert slow["killed"] and slow["wall_seconds"] < 30 and slow["returncode"] < 0


def _child(stdout: str, killed: bool = False) -> dict:
    return {"stdout": stdout, "stderr": "", "wall_seconds": 1.0, "peak_kib": 1024,
            "returncode": 0, "killed": killed}


def test_the_peers_output_is_read(script):
    solved = script.measure("peer", _child(
        "heuristic computation time: 0.1\nPlanning Time: 1.6103s | Exp. Value: 9.9936\n"
        'PEER_RESULT {"value": 9.99356765625}\n'), 300)
    assert solved["status"] == "ok" and solved["proven"] and solved["value"] == 9.99356765625
    assert solved["solver_seconds"] == 1.6103
    box = script.measure("peer", _child('Time (solving): 0.128s\nPEER_RESULT {"value": 66.081}\n'),
                         300)
    assert box["solver_seconds"] == 0.128 and box["proven"]
    memory = script.measure("peer", _child('Result: MO\nPEER_RESULT {"value": "MO"}\n'), 300)
    assert memory["status"] == "memory" and not memory["proven"]
    killed = script.measure("peer", _child("--- Planning Phase (H: 9) ---\n", killed=True), 300)
    assert killed["status"] == "timeout" and killed["value"] is None
    late = script.measure("peer", _child('Planning Time: 301.0s\nPEER_RESULT {"value": 1.0}\n'),
                          300)
    assert late["status"] == "timeout" and not late["proven"]


def test_ours_stopped_at_its_limit_is_a_timeout_with_its_bounds(script):
    result = {"value": 13.2, "upper": 14.3, "optimal": False, "seconds": 300.0, "budget": "time",
              "work": 376}
    entry = script.measure("exact", _child(json.dumps(result)), 300)
    assert entry["status"] == "timeout" and (entry["value"], entry["upper"]) == (13.2, 14.3)


def test_the_model_check_flags_a_difference(script):
    def solve(value, proven=True):
        return {"value": value, "proven": proven}

    same = script.model_check({"peer": solve(1.0), "exact": solve(1.0 + 1e-9),
                               "fbhsvi": solve(0.5, proven=False)})
    assert same["agree"] and same["against"] == ["exact"]
    assert not script.model_check({"peer": solve(1.0), "exact": solve(1.1)})["agree"]
    assert script.model_check({"peer": solve(None, proven=False), "exact": solve(1.0)}) is None


def test_the_bounds_check_brackets_the_peers_value(script):
    peer = {"value": 15.5724375, "proven": True}
    inside = {"value": 13.28, "upper": 16.01, "proven": False}
    below = {"value": 10.0, "upper": 15.0, "proven": False}
    killed = {"value": None, "upper": None, "proven": False}
    assert script.bounds_check({"peer": peer, "exact": inside, "fbhsvi": killed}) == {
        "against": ["exact"], "within": True}
    assert not script.bounds_check({"peer": peer, "exact": below})["within"]
    assert script.bounds_check({"peer": peer, "exact": {**inside, "proven": True}}) is None


def test_the_committed_checks_are_those_of_its_solves(script):
    for case in RECORD["cases"]:
        assert case["model_check"] == script.model_check(case["solves"])
        assert case["bounds_check"] == script.bounds_check(case["solves"])
        assert case["model_check"] is None or case["model_check"]["agree"]


def test_a_merge_over_some_cases_keeps_the_others_in_order(script):
    """--merge with --cases: the cases rerun replace theirs, the others stay as they were,
    all in the record's order."""
    def case(problem, horizon, tag):
        return {"problem": problem, "horizon": horizon, "tag": tag}

    rerun = {"cases": [case("Mars", 5, "new"), case("dectiger", 6, "new")], "x": 1}
    untouched = [case("boxPushingUAI07", 4, "old"), case("dectiger", 8, "old"),
                 case("Mars", 4, "old")]
    merged = script._with(rerun, untouched)
    assert [(c["problem"], c["horizon"], c["tag"]) for c in merged["cases"]] == [
        ("dectiger", 6, "new"), ("dectiger", 8, "old"), ("Mars", 4, "old"),
        ("Mars", 5, "new"), ("boxPushingUAI07", 4, "old")]
    assert merged["x"] == 1 and rerun["cases"][0]["tag"] == "new"
