"""docs/ctde.md's results are scripts/ctde_page.py's rendering of the committed records."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("scripts/ctde_page.py")


def _studies(script):
    return [s for s in script.STUDIES if (script.DATA / f"{s}.json").exists()]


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


def test_the_planner_start_is_its_record(script, load_script):
    """docs/ctde.md's start from MBDP is the rendering of its record, and the record is the
    study's ``planner`` stage: its configuration, every problem of the suite, the headline's
    seed, trials and budget."""
    study = load_script("experiments/ctde_study.py")
    data = json.loads((script.DATA / "planner.json").read_text())
    assert script.quoted(script.PAGE.read_text(), "planner") == script.render_planner()
    assert data["start"] == study.PLANNER_START
    assert sorted(c["problem"] for c in data["cells"]) == sorted(data["references"])
    assert len(data["cells"]) == 17
    assert len(data["provenance"]["commit"]) == 40, "run at a committed state"
    for c in data["cells"]:
        if c["status"] != "ok":
            assert c["reason"].startswith("planner_init='mbdp' on ")
            continue
        assert (c["seed"], c["trials"], c["steps_per_trial"]) == (
            study.HEADLINE_SEED, study.HEADLINE_TRIALS, study.PLANNER_START["steps"])
        assert c["config"]["planner_init"] == "mbdp" and c["config"]["discount"] == 0.95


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
    registered = {"first": (9400, 200, 10_000), "second": (9401, 100, 100_000),
                  "third": (9402, 100, 100_000)}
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


def test_the_disclosed_exploration_is_its_record(script):
    """The second registration's account of the exploratory runs (seed 777) against their
    record, `python experiments/ctde_study.py explore --study second`."""
    data = json.loads((script.DATA / "exploration.json").read_text())
    assert data["seed"] == 777 and {r["problem"] for r in data["runs"]} == {"dectiger",
                                                                              "paper-grid"}

    def best(group, problem, **fields):
        means = [r["mean"] for r in data["runs"] if r["group"] == group
                 and r["problem"] == problem
                 and all(r["config"][k] == v for k, v in fields.items())]
        assert means, (group, problem, fields)
        return max(means)

    page = " ".join(script.PAGE.read_text().split())
    short, long, entropy = ("counterfactual, 10^4", "counterfactual, 10^5",
                            "counterfactual with entropy, 10^4")
    # "with 10^4 steps no step size brought Dec-Tiger above always-listen (-36.92)"
    assert "no step size brought Dec-Tiger above always-listen (-36.92)" in page
    assert best("state critic, 10^4", "dectiger") < -36.92
    # "at 10^4 steps Dec-Tiger about -18 and the grid about 24 (with q0 at the MMDP's Q*)"
    assert "at 10^4 steps Dec-Tiger about -18 and the grid about 24" in page
    assert round(best(short, "dectiger")) == -18
    assert round(best(short, "paper-grid", critic_init="mmdp")) == 24
    # "at 10^5 steps ..., Dec-Tiger about -3 with K = 3 and the grid about 24"
    assert "Dec-Tiger about -3 with `K = 3` and the grid about 24" in page
    assert round(best(long, "dectiger", window=3)) == -3
    assert round(best(long, "paper-grid")) == 24
    # "starting q0 at the MMDP's Q* helped the grid and hurt Dec-Tiger"
    assert best(short, "paper-grid", critic_init="mmdp") > best(short, "paper-grid",
                                                                 critic_init="zero")
    assert best(short, "dectiger", critic_init="mmdp") < best(short, "dectiger",
                                                              critic_init="zero")
    # "an entropy weight did not help either problem" (each beside its own start of q0)
    assert best(entropy, "dectiger") < best(short, "dectiger", critic_init="zero")
    assert best(entropy, "paper-grid") < best(short, "paper-grid", critic_init="mmdp")


def test_the_learning_curves_the_page_quotes(script):
    data = json.loads((script.DATA / "exploration.json").read_text())
    page = " ".join(script.PAGE.read_text().split())

    def best_curve(problem, init):
        runs = [r for r in data["runs"] if r["group"] == "counterfactual, 10^4"
                and r["problem"] == problem and r["config"]["critic_init"] == init]
        return max(runs, key=lambda r: r["mean"])["returns_by_tenth"]

    tiger, grid = best_curve("dectiger", "zero"), best_curve("paper-grid", "mmdp")
    assert tiger[-1] > tiger[-2] and grid[-1] < grid[-2]
    assert (f"Dec-Tiger's was still rising at the end of its budget ({tiger[-2]:.1f}, then "
            f"{tiger[-1]:.1f} over the last two tenths)") in page
    assert f"the grid's was not ({grid[-3]:.1f}, {grid[-2]:.1f}, {grid[-1]:.1f}" in page


def test_the_third_registrations_prose_matches_its_data(script):
    path = script.DATA / "third.json"
    if not path.exists():
        pytest.skip("the third registration has no record yet")
    report = json.loads(path.read_text())
    second = json.loads((script.DATA / "second.json").read_text())
    verdict = script.judge(report, second)
    head = {c["problem"]: c["mean"] for c in report["headline"]}
    old = {c["problem"]: c["mean"] for c in second["headline"]}
    page = " ".join(script.PAGE.read_text().split())
    assert report["chosen"] == "N31-mirror-b0.03" and "won the pick (31, with the mirror" in page
    assert (f"Dec-Tiger's headline is {head['dectiger']:.3f}, above the second registration's "
            f"{old['dectiger']:.3f}") in page and head["dectiger"] < script.TARGETS["dectiger"]
    assert (f"paper-grid {head['paper-grid']:.3f} against the windows' "
            f"{old['paper-grid']:.3f} (H2), robot-grid {head['robot-grid']:.3f} against "
            f"{old['robot-grid']:.3f}") in page
    assert old["paper-grid"] > head["paper-grid"] and old["robot-grid"] > head["robot-grid"]
    assert len(verdict["above_earlier"]) == 7 and "on 7 of the 17 problems (H6)" in page
    assert len(verdict["within"]) == 5 and "found on 5 (H3)" in page
    assert verdict["H4"] and old["twoCorridors_2"] < report["references"]["twoCorridors_2"][
        "random"]
    rows = [c for c in report["pick"] if c["problem"] == "dectiger"]
    best = {p: max(c["mean"] for c in rows if c["config"]["belief_partner"] == p)
            for p in ("mirror", "uniform")}
    assert best["uniform"] > best["mirror"]


def test_the_third_registrations_candidates_are_the_studys(script):
    """docs/ctde.md's table of the third registration's candidates is
    experiments/ctde_study.py's list (12 configurations)."""
    configs = [cfg for _, cfg, _ in script._study().candidates("third")]
    nodes = sorted({c.nodes for c in configs})
    partners = list(dict.fromkeys(c.belief_partner for c in configs))
    betas = sorted({c.beta for c in configs})
    assert len(configs) == len(nodes) * len(partners) * len(betas) == 12
    row = (f"| {', '.join(map(str, nodes))} | {', '.join(partners)} | "
           f"{', '.join(map(str, betas))} |")
    assert row in script.PAGE.read_text()
    assert {c.memory for c in configs} == {"belief"}
