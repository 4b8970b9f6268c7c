"""docs/ctde.md's results are scripts/ctde_page.py's rendering of the committed records."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("ctde_page", ROOT / "scripts" / "ctde_page.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _studies(script):
    return [s for s in ("first", "second") if (script.DATA / f"{s}.json").exists()]


def test_the_tables_are_the_rendering_of_the_records(script):
    page = script.PAGE.read_text()
    assert "first" in _studies(script)
    for study in _studies(script):
        assert script.quoted(page, study) == script.render(study), (
            f"docs/ctde.md's {study} tables are stale: run scripts/ctde_page.py --write")
    assert script.quoted(page, "bench") == script.render_bench()
    bench = json.loads((script.DATA / "bench.json").read_text())
    assert {r["learner"] for r in bench["rows"]} >= {"paper"}
    assert all(r["vs_paper"] == 1.0 for r in bench["rows"] if r["learner"] == "paper")


def test_the_first_registrations_prose_matches_its_data(script):
    report = json.loads((script.DATA / "first.json").read_text())
    verdict = script.judge(report)
    page = " ".join(script.PAGE.read_text().split())
    assert "stay far from the planners on all but three small problems" in page
    assert len(verdict["within"]) == 3
    head = {c["problem"]: c["mean"] for c in report["headline"]}
    assert head["dectiger"] < -36.92  # "far below always-listen"
    records = json.loads(script.RECORDS.read_text())["records"]
    init = next(r["value"] for r in records if r["problem"] == "paper-grid"
                and r["criterion"] == "paper" and r["method"] == "init")
    assert head["paper-grid"] < init  # "below the untrained initialisation"


def test_the_records_are_the_registered_runs(script):
    """Seeds, trials and budgets as the registrations fix them; every candidate on every
    problem in the pick, the picked one at seed 0 on every problem."""
    registered = {"first": (9400, 200, 10_000), "second": (9401, 100, 100_000)}
    for study in _studies(script):
        report = json.loads((script.DATA / f"{study}.json").read_text())
        seed, trials, steps = registered[study]
        assert {c["seed"] for c in report["pick"]} == {seed}
        assert {c["trials"] for c in report["pick"]} == {trials}
        assert {c["steps_per_trial"] for c in report["pick"] + report["headline"]} == {steps}
        problems = {c["problem"] for c in report["pick"]}
        assert len(problems) == 17 and len(report["pick"]) == 17 * 12
        assert {(c["seed"], c["trials"], c["cell"]) for c in report["headline"]} == {
            (0, 2000, report["chosen"])}
        assert {c["problem"] for c in report["headline"]} == problems


def test_judge_counts_what_it_says(script):
    refs = {"a": {"random": 0.0, "bound": 10.0, "best": 8.0, "best_method": "x"},
            "dectiger": {"random": -10.0, "bound": 10.0, "best": 5.0, "best_method": "y"},
            "paper-grid": {"random": 0.0, "bound": 30.0, "best": 29.0, "best_method": "z"}}
    head = [{"problem": "a", "mean": 7.6, "normalised": 0.76},
            {"problem": "dectiger", "mean": 11.0, "normalised": 1.05},
            {"problem": "paper-grid", "mean": -1.0, "normalised": -1 / 30}]
    verdict = script.judge({"references": refs, "headline": head})
    assert verdict["H1"] and not verdict["H2"]
    assert verdict["within"] == ["a", "dectiger"]  # 0.80 - 0.76 <= 0.05; paper-grid is not
    assert verdict["below_random"] == ["paper-grid"] and not verdict["H4"]


def test_the_second_registrations_prose_matches_its_data(script):
    path = script.DATA / "second.json"
    if not path.exists():
        pytest.skip("the second registration has no record yet")
    report = json.loads(path.read_text())
    verdict = script.judge(report, json.loads((script.DATA / "first.json").read_text()))
    head = {c["problem"]: c for c in report["headline"]}
    paper = script.paper_rows()
    page = " ".join(script.PAGE.read_text().split())
    assert "score above the paper's learner on 11 of the 17 problems" in page
    assert sum(c["mean"] > paper[p] for p, c in head.items()) == 11
    assert head["dectiger"]["mean"] > -36.92 > paper["dectiger"]
    assert "within 5% (normalised) of the best decentralized value found on 5" in page
    assert len(verdict["within"]) == 5
    assert not verdict["H1"] and not verdict["H2"]
    assert head["paper-grid"]["mean"] < paper["paper-grid"]
    corridors = head["twoCorridors_2"]
    random = report["references"]["twoCorridors_2"]["random"]
    assert 0 < random - corridors["mean"] < corridors["stderr"]  # "by less than one s.e."
    by = {}
    for c in report["pick"]:
        by.setdefault(c["config"]["critic_init"], []).append(c["normalised"])
    assert sum(by["mmdp"]) / len(by["mmdp"]) < sum(by["zero"]) / len(by["zero"])
