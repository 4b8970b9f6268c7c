"""docs/locality.md's measured blocks are scripts/locality_page.py's rendering of the records
in docs/data/locality/ (written by benchmarks/bench_locality.py --json), and the page's
claims about them hold in those records."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("scripts/locality_page.py")


@pytest.fixture(scope="module")
def recs(script):
    return script.records()


def _flat(text: str) -> str:
    return " ".join(text.split())


def test_the_blocks_are_the_rendering_of_the_records(script, recs):
    page = script.PAGE.read_text()
    for block in script.BLOCKS:
        assert script.quoted(page, block) == script.render(block, recs), (
            f"docs/locality.md's {block} block is stale: run scripts/locality_page.py --write")


def test_results_quotes_the_speed_record(script, recs):
    results = script.RESULTS.read_text()
    assert script.results_row(recs["speed"]) in results.splitlines()
    assert script.results_sentence(recs["speed"]) in results
    assert script.write_results(results) == results


def test_the_records_are_the_pages_runs(script, recs):
    """Each record is the run of the command it names, made from committed code."""
    speed, scores, n8, sweep = (recs[name] for name in script.RECORDS)
    expected = {"speed": ("speed", ""),
                "scores": ("scores", "--scores --trials 32 --steps 5000 --joint"),
                "scores_n8": ("scores", "--scores --agents 8 --trials 64 --steps 20000"),
                "sweep": ("sweep", "--sweep --agents 8 --trials 16 --steps 20000 --seed 1000")}
    for name, (mode, flags) in expected.items():
        record = recs[name]
        assert record["mode"] == mode
        assert record["command"] == record["provenance"]["command"]
        assert record["command"].startswith(".venv/bin/python benchmarks/bench_locality.py "
                                            + flags)
        assert record["command"].endswith(f"--json docs/data/locality/{name}.json")
        assert not record["provenance"]["commit"].endswith("+dirty"), name
        assert record["seconds"] > 0 and len(record["load_average_before"]) == 3
    assert [r["n"] for r in speed["rows"]] == [2, 4, 8, 16, 32, 2]
    assert [r["learner"] for r in speed["rows"]] == ["factored"] * 5 + ["joint"]
    assert not any("error" in r for r in speed["rows"])
    assert scores["agents"] == [2, 4, 8, 16] and n8["agents"] == [8]
    assert (scores["seed"], n8["seed"], sweep["seed"]) == (0, 0, 1000)
    assert all(c["trials"] == rec["trials"] for rec in (scores, n8)
               for row in rec["rows"].values() for c in row.values())
    assert set(n8["rows"]) == set(scores["rows"]) - {script.INDEPENDENT_SHARED}
    assert scores["upper_bound"]["8"] == n8["upper_bound"]["8"]
    assert {(r["beta"], r["alpha_win"], r["alpha_lose"]) for r in sweep["rows"]} == {
        (b, a, 2 * a) for b in (0.05, 0.01) for a in (1e-4, 3e-4)}


def test_the_speed_claims_hold(script, recs):
    speed, scores = recs["speed"], recs["scores"]
    fac = {n: r for (learner, n), r in script.speed_rows(speed).items() if learner == "factored"}
    cpu = {n: r["cpu_us_per_agent_step"] for n, r in fac.items()}
    # the work per agent-step grows with the mean number of candidates (1, 3, 4, 4.5 at
    # n = 2 .. 16) and no longer from 16 to 32 robots (4.5 to 4.75)
    assert [script.candidates(n) for n in (2, 4, 8, 16, 32)] == [1, 3, 4, 4.5, 4.75]
    assert cpu[2] < cpu[4] < cpu[8] < cpu[16]
    assert cpu[32] / cpu[16] == pytest.approx(1, abs=0.1)
    # with the machine's other work, about one of the two threads ran at a time
    assert all(0.8 <= script.cpu_wall(r) <= 1.2 for r in fac.values())
    # the factored parameters per agent stop growing once an agent has all 5 candidates
    assert [fac[n]["params_per_agent"] for n in (2, 4, 8, 16, 32)] == [
        36 + k * 324 for k in (1, 3, 5, 5, 5)]
    assert script.speed_rows(speed)[("joint", 2)]["params_per_agent"] == 81 * 16
    # the pairwise terms take most of the learning time at n = 16
    pair = script.pairwise(scores)
    assert min(pair["with"]) > max(pair["without"]) and pair["share"] > 0.5
    # memory stays far below the target
    assert fac[16]["peak_mb"] < script.TARGET_MB / 4
    assert speed["memory"]["peak_mb"] < script.TARGET_MB / 4
    assert (speed["memory"]["n"], speed["memory"]["trials"]) == (16, 64)


def test_the_score_claims_hold(script, recs):
    scores, n8, sweep = recs["scores"], recs["scores_n8"], recs["sweep"]
    mean = lambda rec, label, n: script.cell(rec, label, n)["mean"]  # noqa: E731
    for n in scores["agents"]:
        # own share: learning improves on the initialisation; interaction terms help
        assert mean(scores, script.OWN, n) > mean(scores, script.UNTRAINED, n), n
        assert mean(scores, script.OWN, n) > mean(scores, script.INDEPENDENT, n), n
        # independent learners gain less over the initialisation than the factored ones
        gain = mean(scores, script.INDEPENDENT, n) - mean(scores, script.UNTRAINED, n)
        assert gain < mean(scores, script.OWN, n) - mean(scores, script.UNTRAINED, n), n
        for c in (script.cell(scores, label, n) for label in scores["rows"]):
            assert c["mean"] <= scores["upper_bound"][str(n)]
        if n >= 4:  # the shared reward falls below the initialisation from n = 4 on
            assert mean(scores, script.SHARED, n) < mean(scores, script.UNTRAINED, n), n
    assert mean(n8, script.SHARED, 8) < mean(n8, script.UNTRAINED, 8)
    assert mean(n8, script.OWN, 8) > mean(n8, script.INDEPENDENT, 8)
    # "learning clearly improves at n = 8": the own share above the initialisation by more
    # than 2 standard errors of the difference (unpaired, which overstates it)
    own, init = script.cell(n8, script.OWN, 8), script.cell(n8, script.UNTRAINED, 8)
    assert own["mean"] - init["mean"] > 2 * (own["stderr"] ** 2 + init["stderr"] ** 2) ** 0.5
    # smaller steps only slow the decline: every row below the initialisation, and for each
    # beta the smaller actor step is the higher score
    start = sweep["initialisation"]["mean"]
    assert all(r["mean"] < start for r in sweep["rows"])
    for beta in {r["beta"] for r in sweep["rows"]}:
        rows = sorted((r for r in sweep["rows"] if r["beta"] == beta),
                      key=lambda r: r["alpha_win"])
        assert [r["mean"] for r in rows] == sorted((r["mean"] for r in rows), reverse=True)


def test_the_prose_outside_the_blocks_matches_the_records(script, recs):
    page = _flat(script.PAGE.read_text())
    n8 = recs["scores_n8"]
    assert f"(up to {n8['trials']} trials × {n8['steps']:,} steps)" in page
    # the joint learner learns on robot-grid:agents=2, and stays below the MMDP's optimum
    joint = recs["scores"]["joint"]
    untrained, learned = joint["joint, untrained"]["mean"], joint["joint learner"]["mean"]
    assert untrained < learned < script.mmdp_optimum()


def test_the_formatting_helpers(script):
    assert script.step(1e-4) == "1e-4" and script.step(3e-4) == "3e-4"
    assert script.power(36 ** 8) == "2.8 × 10^12"
    assert script.seconds_range([12.6, 25.4]) == "13-25" and script.seconds_range([3.2]) == "3"
