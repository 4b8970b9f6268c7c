"""docs/marl.md's tables are scripts/marl_page.py's rendering of the committed MARL records.

These tests read JSON only: they run without the [marl] extra.
"""

from __future__ import annotations

import copy
import json

import pytest


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("scripts/marl_page.py")


@pytest.fixture(scope="module")
def quick(script):
    return json.loads(script.QUICK.read_text())


def test_the_page_is_the_rendering_of_the_records(script):
    page = script.PAGE.read_text()
    parts = script.render()
    for part in script.PARTS:
        assert script.quoted(page, part) == parts[part], (
            f"docs/marl.md's {part} is stale: run scripts/marl_page.py --write")


def test_the_page_says_which_records_it_shows(script):
    """Until the full suite's records are committed, the page says that its data are the
    quick suite's machinery check, and it shows the figure the script draws."""
    page = " ".join(script.PAGE.read_text().split())
    assert "figures/marl.png" in page and script.FIGURE.is_file()
    if script.default_records() == script.QUICK:
        assert "These are the quick suite's records, a check of the machinery" in page
        assert "3,000 environment steps (frames) per seed" in page


def test_the_quick_records_are_benchmarls_rows_with_provenance(script, quick):
    assert quick["suite"] == "marl-quick"
    rows = {(r["problem"], r["method"]): r for r in quick["records"] if r["kind"] == "marl"}
    assert set(rows) == {(p, m) for p in ("dectiger", "paper-grid")
                         for m in ("ippo", "mappo", "qmix")}
    for (_, method), r in rows.items():
        assert r["status"] == "ok" and r["criterion"] == "paper" and r["horizon"] == 50
        assert r["algorithm"] == method and r["decentralized"] is True
        assert r["frames_trained"] == [3000] and r["seeds"] == 1 and r["n"] == 100
        assert len(r["per_seed"]) == 1 and r["ci95"][0] <= r["value"] <= r["ci95"][1]
        assert r["library"]["name"] == "BenchMARL"
        assert set(r["library"]["versions"]) == {"benchmarl", "torchrl", "tensordict", "torch"}
        assert all(r["library"]["versions"].values())
        assert set(r["marl_settings"]) == {"experiment", "algorithm", "model"}
        assert r["marl_settings"]["experiment"]["max_n_frames"] == 3000
        assert r["version"]
    runs = json.loads(script.runs_path(script.QUICK).read_text())["runs"]
    assert len(runs) == 1 and runs[0]["ran"] == len(quick["records"])
    provenance = runs[0]["provenance"]
    assert "--marl --quick" in provenance["command"]
    assert len(provenance["commit"].split("+")[0]) == 40 and provenance["machine"]["cores"]


def _synthetic(tmp_path):
    """A default suite of one problem (random 0, bound's upper end 10, paper 5, a planner at
    8, a reward-conditioned learner at 9.5) and MARL records: a trained row of three seeds
    at 4, a refused row, a row that failed a check."""
    def row(method, kind, value, **extra):
        return {"problem": "toy", "criterion": "paper", "horizon": 50, "discount": 0.95,
                "method": method, "kind": kind, "status": "ok", "value": value,
                "decentralized": kind not in ("bound", "mmdp"), "options": {}, **extra}

    suite = {"records": [
        row("random", "random", 0.0, stderr=0.5, sampled=True),
        row("paper", "learner", 5.0, stderr=0.1, steps_per_trial=10_000, n=200, sampled=True,
            learner={"reward_beliefs": False}),
        row("tuned", "learner", 9.5, stderr=0.1, steps_per_trial=100_000, n=200,
            sampled=True, learner={"reward_beliefs": True}),
        row("mbdp-k5", "mbdp", 8.0),
        row("bound", "bound", 9.0, upper=10.0),
        row("mmdp", "mmdp", 12.0, upper=12.0)], "checks": []}
    marl = {"suite": "marl-test", "records": [
        row("ippo", "marl", 4.0, stderr=0.2, options={"frames": 1000, "seeds": 3}, seeds=3,
            per_seed=[3.0, 4.0, 5.0], frames_trained=[1000, 1000, 1000], algorithm="ippo",
            library={"name": "BenchMARL", "versions": {"benchmarl": "9"}}),
        {**row("mappo", "marl", None, options={"frames": 1000, "seeds": 3}),
         "status": "skipped", "reason": "too many states"},
        row("qmix", "marl", -1.0, stderr=0.2, options={"frames": 1000, "seeds": 1}, seeds=1,
            per_seed=[-1.0], frames_trained=[1000], algorithm="qmix")],
        "checks": [{"problem": "toy", "criterion": "paper", "check": "learner > random",
                    "method": "qmix vs random", "passed": False, "detail": "-1 vs 0"},
                   {"problem": "toy", "criterion": "paper", "check": "learner > random",
                    "method": "ippo vs random", "passed": True, "detail": "4 vs 0"}]}
    (tmp_path / "suite.json").write_text(json.dumps(suite))
    (tmp_path / "records.json").write_text(json.dumps(marl))
    return tmp_path / "records.json", tmp_path / "suite.json"


def test_a_synthetic_rendering_has_the_expected_scores_and_reasons(script, tmp_path):
    records, suite = _synthetic(tmp_path)
    table = script.render(records, suite)["table"].splitlines()
    lines = {cells[1]: cells[2:] for cells in
             ([c.strip() for c in line.strip("|").split("|")] for line in table[2:])}
    assert lines["ippo"] == ["4.000 ± 0.200", "0.40", "1,000", "3",
                             "3.000 to 5.000 (s.d. 1.000)", ""]
    assert lines["mappo"] == ["–", "–", "1,000", "3", "–", "skipped: too many states"]
    assert lines["qmix"] == ["-1.000 ± 0.200", "-0.10", "1,000", "1", "one seed",
                             "failed: learner > random"]
    assert lines["paper's learner (`paper`)"][:4] == ["5.000 ± 0.100", "0.50", "10,000", "200"]
    # tuned (9.5) conditions its beliefs on the reward: the best decentralized is MBDP's 8
    assert lines["best decentralized found (`mbdp-k5`)"][:2] == ["8.000", "0.80"]
    assert lines["centralized bound's upper end"][:2] == ["10.000", "1.00"]
    assert table[2].startswith("| `toy` | ippo |") and table[3].startswith("|  | mappo |")
    scores = script.scores(json.loads(records.read_text()), json.loads(suite.read_text()))
    assert scores == {"toy": {"ippo": pytest.approx(0.4), "mappo": None,
                              "qmix": pytest.approx(-0.1), "paper": pytest.approx(0.5),
                              "best decentralized": pytest.approx(0.8)}}


def test_a_row_the_checks_put_above_a_bound_is_not_the_best(script, tmp_path):
    records, suite_path = _synthetic(tmp_path)
    suite = json.loads(suite_path.read_text())
    over = copy.deepcopy(suite)
    over["records"][3]["value"] = 11.0
    over["checks"] = [{"problem": "toy", "criterion": "paper", "method": "mbdp-k5",
                       "check": "decentralized <= upper bounds", "passed": False}]
    suite_path.write_text(json.dumps(over))
    table = script.render(records, suite_path)["table"]
    assert "best decentralized found (`paper`) | 5.000 ± 0.100 | 0.50" in table


def test_a_criterion_other_than_the_suites_is_refused(script, tmp_path):
    records, suite = _synthetic(tmp_path)
    data = json.loads(records.read_text())
    for r in data["records"]:
        r["discount"] = 1.0
    records.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="not the default suite's"):
        script.render(records, suite)


def test_the_figure_is_drawn(script, tmp_path):
    records, suite = _synthetic(tmp_path)
    script.write_figure(records, tmp_path / "marl.png", suite)
    assert (tmp_path / "marl.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_partial_full_suite_says_which_problems_are_missing(script, tmp_path):
    """Records of the full MARL suite that cover some of its problems say so, naming the
    others; the quick suite's and a complete run's say nothing of the kind."""
    records, suite = _synthetic(tmp_path)
    data = json.loads(records.read_text())
    data["suite"] = "marl"
    for r in data["records"]:
        r["problem"] = "dectiger"
    records.write_text(json.dumps(data))
    text = script.render_provenance(data, records)
    assert "- **Coverage**: 1 of the MARL suite's 17 problems so far" in text
    assert "not yet run: 2generals, Grid3x3corners," in text and "dectiger," not in text
    data["suite"] = "marl-test"
    assert "Coverage" not in script.render_provenance(data, records)


def test_the_full_records_train_each_row_a_million_frames_on_three_seeds(script):
    """The committed records of the full MARL suite: on Dec-Tiger and the paper's grid each
    of ippo, mappo and qmix trained 3 seeds of at least 10^6 frames, was tested on the
    suite's trials split between its seeds, and carries BenchMARL's provenance."""
    if not script.FULL.exists():
        pytest.skip("the full MARL suite's records are not committed")
    data = json.loads(script.FULL.read_text())
    assert data["suite"] == "marl"
    rows = {(r["problem"], r["method"]): r for r in data["records"] if r["kind"] == "marl"}
    for problem in ("dectiger", "paper-grid"):
        for method in ("ippo", "mappo", "qmix"):
            r = rows[(problem, method)]
            assert r["status"] == "ok" and r["algorithm"] == method, (problem, method)
            assert r["seeds"] == 3 and len(r["per_seed"]) == 3
            assert len(r["frames_trained"]) == 3 and min(r["frames_trained"]) >= 10**6
            assert r["n"] == 3 * r["test_runs_per_policy"] >= r["trials"]  # 667 each: 2,001
            assert r["ci95"][0] <= r["value"] <= r["ci95"][1]
            assert r["library"]["name"] == "BenchMARL" and r["marl_settings"]
    runs = json.loads(script.runs_path(script.FULL).read_text())["runs"]
    assert runs and all("+dirty" not in run["provenance"]["commit"] for run in runs)


def test_the_reading_compares_the_best_row_with_the_references(script, tmp_path):
    records, suite = _synthetic(tmp_path)
    text = script.render(records, suite)["reading"]
    assert text == ("- **`toy`**: the best MARL row is ippo (4.000, normalised 0.40), below the "
                    "paper's learner (0.50), below the best decentralized value found (mbdp-k5, "
                    "8.000, 0.80: 4.000 or 0.40 normalised apart); the best of the library's "
                    "own learners is paper (5.000, 0.50), above it.")
    data = json.loads(records.read_text())
    data["records"][0]["per_seed"] = [4.0, 4.0, 4.0]
    data["records"][0]["value"] = 9.0
    records.write_text(json.dumps(data))
    text = script.render(records, suite)["reading"]
    assert "ippo (9.000, normalised 0.90), above the paper's learner (0.50), above" in text
    assert "the best of the library's own learners is paper (5.000, 0.50), below it;" in text
    assert text.endswith("; every seed of ippo scored the same (9.000).")


def test_the_cost_counts_each_problems_budget_and_skips(script, tmp_path):
    """The cost paragraph reads each problem's frames (a row's option, updated by the
    problem's options) and leaves out the cells the file skips: 2 problems x 2 rows, one
    cell skipped, 10^6 x 3 + 10^3 x 3 + 10^3 x 2 seed-frames at 1,000 frames a second."""
    suite = tmp_path / "toy.toml"
    suite.write_text("""
[suite]
name = "toy"
[criteria.paper]
horizon = 50
discount = 0.95
[methods.ippo]
kind = "marl"
frames = 1000
seeds = 3
[methods.qmix]
kind = "marl"
frames = 1000
seeds = 2
[problems.dectiger]
options = { ippo = { frames = 1000000 } }
[problems.recycling]
skip = { ippo = "not this one" }
""")
    throughput = tmp_path / "marl.json"
    throughput.write_text(json.dumps({"throughput": {"rows": [
        {"problem": "dectiger", "frames_per_second": 1000}]}}))
    text = " ".join(script.render_cost(suite, throughput).split())
    assert ("has 2 problems × 2 MARL methods: 3 MARL cells to train (1 skipped by the file, "
            "with their reasons), 3 seeds × 1,000,000 frames on dectiger (ippo); 2 seeds × "
            "1,000 frames on dectiger (qmix), recycling (qmix). ") in text
    assert f"about {(3e6 + 2e3 + 2e3) / 1000 / 3600:.1f} core-hours of training" in text


def test_equal_values_read_as_level(script):
    assert script._side(-18.4611, -18.4611) == "level with"
    assert script._side(1.0, 0.5) == "above" and script._side(0.5, 1.0) == "below"


def test_the_guide_states_the_suites_budgets(script):
    """docs/guide/marl.md's sentence on the full suite's budgets is the suite file's."""
    from decpomdp.suite.spec import load_suite

    spec = load_suite(script.SUITES / "marl.toml")
    methods = [m for m in spec.methods if m.kind == "marl"]
    frames = {p.name: {int(p.options_of(m)["frames"]) for m in methods} for p in spec.problems}
    assert frames.pop("dectiger") == frames.pop("paper-grid") == {10**6}
    qmix = {p.name: int(p.options_of(m)["frames"]) for p in spec.problems for m in methods
            if m.name == "qmix" and p.name in frames}
    longer = sorted(name for name, f in qmix.items() if f == 10**6)
    others = {name: {int(p.options_of(m)["frames"]) for m in methods if m.name != "qmix"}
              for p in spec.problems for name in [p.name] if name in frames}
    assert set().union(*others.values()) == {10**5}
    assert {f for name, f in qmix.items() if name not in longer} == {10**5}
    guide = " ".join((script.ROOT / "docs" / "guide" / "marl.md").read_text().split())
    assert ("a MARL suite cell of the paper's two problems (3 seeds of 10^6 steps) takes"
            in guide and "the suite's other problems train 10^5 steps per seed, except "
            f"QMIX on {', '.join(longer[:-1])} and {longer[-1]}, 10^6" in guide)
    assert {int(m.options["seeds"]) for m in methods} == {3}
