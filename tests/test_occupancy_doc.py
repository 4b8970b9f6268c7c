"""docs/planners.md's FB-HSVI tables are the benchmark's rendering of its committed record,
and the record says what the page claims of it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RECORD = json.loads((ROOT / "docs" / "data" / "occupancy.json").read_text())
TABLE1 = ROOT / "docs" / "data" / "table1.json"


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


def _gap(entry: dict) -> float:
    return (entry["upper"] - entry["value"]) / abs(entry["upper"])


def test_what_the_page_says_of_the_record():
    tiger7, tiger8 = _case("dectiger", 7), _case("dectiger", 8)
    assert tiger7["optimal"] and abs(tiger7["value"] - 9.9935) < 1e-4
    assert tiger8["recursion"] == 7 and abs(tiger8["value"] - 12.217) < 1e-3
    assert tiger8["budget"] is None and _gap(tiger8) <= 1e-4 and tiger8["seconds"] < 600
    for horizon in (5, 6):
        found = _case("GridSmall", horizon)
        assert found["optimal"] and found["recursion"] == 4
    grid7, grid8 = _case("GridSmall", 7), _case("GridSmall", 8)
    assert grid7["budget"] is None and _gap(grid7) <= 1e-4 and grid7["seconds"] < 600
    assert grid7["upper"] < 4.4657 + 0.01 and grid7["value"] > 4.4657  # above masplan's
    assert grid8["value"] > 5.2319 and not grid8["optimal"] and grid8["budget"] == "time"
    assert _gap(grid8) > 1e-4
    tiger, grid = (next(e for e in RECORD["paper"] if e["problem"] == p)
                   for p in ("dectiger", "paper-grid"))
    for row in (tiger, grid):  # between the best decentralized policy and the centralized bound
        assert row["best_decentralized"][0] <= row["upper"] <= row["centralized"][1]
    assert tiger["upper"] < tiger["centralized"][0] / 1.5  # far tighter on Dec-Tiger


def test_the_prose_numbers_are_the_recorded_measurements():
    notes = json.loads((ROOT / "docs" / "data" / "docs_numbers.json").read_text())[
        "docs/planners.md"]["fbhsvi_notes"]
    tiger = notes["tiger50"]
    tiger7 = _case("dectiger", 7)
    text = " ".join((ROOT / "docs" / "planners.md").read_text().split())
    for quote in (
        f"({tiger7['value']:.6f}, the published {tiger7['published']:.4f})",
        f"the stage-{tiger['stage']} Bayesian games already have about {tiger['max_types']} "
        "types per agent",
    ):
        assert quote in text, quote
    paper_tiger = next(e for e in RECORD["paper"] if e["problem"] == "dectiger")
    assert paper_tiger["work"] == tiger["bg_solutions"]  # the same 13 games the record shows


def test_the_recursion_prose_is_the_record_and_the_recorded_runs():
    notes = json.loads((ROOT / "docs" / "data" / "docs_numbers.json").read_text())[
        "docs/planners.md"]["fbhsvi_notes"]["recursion"]
    text = " ".join((ROOT / "docs" / "planners.md").read_text().split())
    tiger7, tiger8 = _case("dectiger", 7), _case("dectiger", 8)
    grid6, grid7 = _case("GridSmall", 6), _case("GridSmall", 7)
    plain, exact = notes["tiger8_plain"], notes["tiger8_exact"]
    depth, nine, saw = notes["gridsmall6_depth"], notes["tiger9"], notes["sawtooth"]
    assert exact["optimal"] and exact["value"] == exact["upper"]
    for quote in (
        f"in {tiger7['seconds']:.1f} s and h8 ({tiger8['value']:.6f}, the published "
        f"{tiger8['published']:g}) to the 1e-4 gap in {tiger8['seconds']:.1f} s",
        f"({exact['value']:.6f} in {exact['seconds']:.1f} s, {exact['bg_solutions']:,} BG "
        "solutions)",
        f"after 600 s at [{plain['value']:.6f}, {plain['upper']:.6f}]",
        f"h6 in {grid6['seconds']:.1f} s) and to the 1e-4 gap at h7, in "
        f"{grid7['seconds']:.1f} s",
        f"`K = 5` took {depth['seconds']['5']:.1f} s against `K = 4`'s "
        f"{depth['seconds']['4']:.1f} s, with {depth['nested_searches']['5']:,} nested "
        f"searches against {depth['nested_searches']['4']:,}",
        f"[{nine['lower']['8']:.6f}, {nine['upper']['8']:.6f}] with `K = 8` and "
        f"[{nine['lower']['6']:.6f}, {nine['upper']['6']:.6f}] with `K = 6`",
        f"lies in [{grid7['value']:.6f}, {grid7['upper']:.6f}]",
        f"root's upper bound at {saw['upper_with']:.6f} against {saw['upper_without']:.6f}",
        f"none of its {saw['reevaluations']:,} evaluations",
        f"initial bound of {saw['new_states_tighter']} of {saw['new_states']} new states",
    ):
        assert quote in text, quote
    eight = notes["gridsmall8_recursive"]
    assert (f"[{eight['lower']['4']:.6f}, {eight['upper']['4']:.6f}] with `K = 4` and "
            f"[{eight['lower']['5']:.6f}, {eight['upper']['5']:.6f}] with `K = 5`") in text
    grid8 = _case("GridSmall", 8)
    assert not grid8["recursion"]  # the row the table shows ran without them
    assert all(eight["upper"][k] - eight["lower"][k] > grid8["upper"] - grid8["value"]
               for k in "45")
    assert saw["tightened"] == 0
    assert depth["optimal"]["4"] and depth["optimal"]["5"]
    assert nine["budget"] == "time" and all(nine["lower"][k] < nine["upper"][k] for k in "68")
    commands = [m["command"] for m in RECORD["merged"]]
    assert any("--problems dectiger --recursion dectiger=7" in c for c in commands)
    assert any("--problems GridSmall --recursion GridSmall=4" in c for c in commands)


def test_the_suite_bullet_counts_what_the_suite_records_hold():
    records = json.loads((ROOT / "docs" / "data" / "suite" / "records.json").read_text())
    paper = [r for r in records["records"] if r["criterion"] == "paper"]
    bound = {r["problem"]: r["upper"] for r in paper
             if r["method"] == "bound" and r.get("upper") is not None}
    dec = {r["problem"]: r["upper"] for r in paper
           if r["method"] == "fbhsvi-bound" and r.get("upper") is not None}
    assert set(dec) == set(bound)
    below = sorted(p for p in dec if dec[p] < bound[p] - 1e-9 * (1 + abs(bound[p])))
    equal = [p for p in dec if abs(dec[p] - bound[p]) <= 1e-9 * (1 + abs(bound[p]))]
    assert len(below) + len(equal) == len(dec)  # never above: the same centralized run
    text = " ".join((ROOT / "docs" / "planners.md").read_text().split())
    assert (f"below the centralized bound on the {len(below)} problems whose beliefs are few "
            f"enough for Q_BG ({', '.join(below)}) and equal to it on the other {len(equal)}"
            ) in text
    table1 = {r["problem"]: r for r in json.loads(TABLE1.read_text())["rows"]}
    assert (f"Table 1's paper-grid column, {table1['paper-grid']['decentralized_upper']:.3f}, "
            "runs that bound to a 1e-3 gap") in text
    assert table1["paper-grid"]["decentralized_upper"] < dec["paper-grid"]
    heuristics = {r["problem"]: r["settings"]["heuristic"] for r in paper
                  if r["method"] == "fbhsvi-bound" and r["status"] == "ok"}
    assert all(heuristics[p] == "qbg" for p in below)


def test_the_committed_gridsmall_policy_is_quoted_from_its_file():
    record = json.loads((ROOT / "tests" / "planning" / "data" / "gridsmall_h7_fbhsvi.json")
                        .read_text())
    text = " ".join((ROOT / "docs" / "planners.md").read_text().split())
    assert f"scores the same {record['value']:.6f} by brute force" in text


def test_a_merged_run_replaces_its_cases_and_inserts_new_ones_in_order(script):
    def entry(problem, horizon, value):
        return {"method": "fbhsvi", "problem": problem, "horizon": horizon, "discount": 1.0,
                "value": value}

    old = {"command": "first", "literature": [entry("a", 2, 1.0), entry("a", 3, 2.0),
                                              entry("b", 2, 3.0)], "paper": []}
    new = {"command": "second", "literature": [entry("a", 3, 9.0), entry("a", 4, 4.0)],
           "paper": []}
    merged = script.merge(old, new)
    assert [(e["problem"], e["horizon"], e["value"]) for e in merged["literature"]] == [
        ("a", 2, 1.0), ("a", 3, 9.0), ("a", 4, 4.0), ("b", 2, 3.0)]
    assert merged["command"] == "first" and merged["merged"] == [{"command": "second"}]
    assert old["literature"][1]["value"] == 2.0  # the record read is not changed


def test_the_benchmark_scripts_row_is_the_record():
    """docs/results.md's row for benchmarks/bench_occupancy.py."""
    tiger8, grid7, grid8 = _case("dectiger", 8), _case("GridSmall", 7), _case("GridSmall", 8)
    assert not grid8["optimal"] and grid8["budget"] == "time"
    text = " ".join((ROOT / "docs" / "results.md").read_text().split())
    assert (f"Dec-Tiger h8 ({tiger8['value']:.4f}) to the 1e-4 gap in {tiger8['seconds']:.1f} s "
            f"and GridSmall h7 in {grid7['seconds']:.1f} s; GridSmall h8 not proven in 600 s"
            ) in text


def test_the_guide_says_the_fbhsvi_bound_rows_budgets():
    from decpomdp.suite import load_suite
    from decpomdp.suite.spec import default_suite_path

    spec = load_suite(default_suite_path())
    row = next(m for m in spec.methods if m.name == "fbhsvi-bound").options
    smaller = {p.name: p.options["fbhsvi-bound"]["bound_work_limit"] for p in spec.problems
               if "fbhsvi-bound" in p.options}
    assert row["work_limit"] == 1 and row["bound_work_limit"] == 10**7 and row["bound_gap"] == 0.01
    assert set(smaller.values()) == {5 * 10**6}
    bound = next(m for m in spec.methods if m.name == "bound").options
    assert bound["work_limit"] == row["bound_work_limit"]  # "the bound row's own run"
    text = " ".join((ROOT / "docs" / "guide" / "benchmarks.md").read_text().split())
    assert (f"| fbhsvi-bound | 1 BG solution; skipped below horizon {row['min_horizon']}; the "
            "centralized bound it starts from (where auto chooses it) at most 10^7 point "
            "backups, 5 × 10^6 where the bound row has that |") in text


def test_the_guides_other_new_rows_are_suite_toml():
    from decpomdp.suite import load_suite
    from decpomdp.suite.spec import default_suite_path

    spec = load_suite(default_suite_path())
    opts = {m.name: m.options for m in spec.methods}
    trials = {p.name: p.trials for p in spec.problems if p.trials}
    assert opts["tuned"]["trials"] == opts["robust"]["trials"] == 200
    assert all(opts[m]["trials"] == 2000 and opts[m]["steps"] == 10**4
               for m in ("factored", "factored-difference"))
    assert opts["fbhsvi"]["work_limit"] == 20000 and opts["fbhsvi"]["max_horizon"] == 10
    assert trials == {p: {"paper": 100, "tuned": 10, "robust": 10}
                      for p in ("fireFighting_2_4_3", "twoCorridors_2")}
    sizes = [decpomdp_states(p) for p in ("fireFighting_2_4_3", "twoCorridors_2")]
    text = " ".join((ROOT / "docs" / "guide" / "benchmarks.md").read_text().split())
    for quote in (
        "| `tuned`, `robust` | 200 trials of the preset's 10^5 environment steps",
        "| `factored`, `factored-difference` | 2,000 trials, 10^4 steps |",
        "| fireFighting_2_4_3, twoCorridors_2 | `paper` 100 trials, `tuned` and `robust` 10 | "
        f"{sizes[0]:,} and {sizes[1]:,} states",
        "| fbhsvi | 20,000 BG solutions at horizon H; skipped beyond horizon 10 |",
    ):
        assert quote in text, quote


def decpomdp_states(name: str) -> int:
    import decpomdp

    return int(decpomdp.load(name).n_states)  # the joint states, without flattening


def test_the_recursion_table_is_the_rendering_of_its_committed_record(load_script):
    """docs/planners.md's "Defaults that prove" table is bench_recursion.py's rendering of
    docs/data/recursion.json, and the record shows what the page says of the default."""
    script = load_script("benchmarks/bench_recursion.py")
    record = json.loads((ROOT / "docs" / "data" / "recursion.json").read_text())
    text = (ROOT / "docs" / "planners.md").read_text()
    start, end = "<!-- recursion-bench:start -->\n", "\n<!-- recursion-bench:end -->"
    assert text.split(start, 1)[1].split(end, 1)[0] == script.render(record)
    runs = {(e["problem"], e["horizon"], e["asked"]): e for e in record["runs"]}
    for case, value in ((("dectiger", 8), 12.21726), (("Mars", 5), 13.26654)):
        auto, off = runs[case + ("auto",)], runs[case + (0,)]
        assert auto["optimal"] and abs(auto["value"] - value) < 1e-4 * value
        assert not off["optimal"]  # proven with the default, not without the recursion
    gridsmall = runs[("GridSmall", 6, "auto")]
    assert gridsmall["recursion"] == 0 and gridsmall["heuristic"] == "bound"


def test_what_the_defaults_section_says_of_the_other_records():
    """"Dec-Tiger h9 and h10 are not proven by the default within 300 s" (the peer record's
    default rows) "nor GridSmall h8 within 600 s" (the occupancy record, recursion off)."""
    peer = json.loads((ROOT / "docs" / "data" / "peer" / "records.json").read_text())
    for case in peer["cases"]:
        if case["problem"] == "dectiger" and case["horizon"] in (9, 10):
            default = case["solves"]["default"]
            assert not default["proven"] and peer["time_limit"] == 300
    gridsmall = _case("GridSmall", 8)
    assert not gridsmall["optimal"] and not gridsmall.get("recursion")
    assert gridsmall["seconds"] >= 600
