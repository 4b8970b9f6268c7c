"""decpomdp.suite.runner and ``decpomdp benchmark``: records equal the library's own calls,
a killed run resumes to the same data, failed checks exit non-zero, the report is the data's."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

import decpomdp
from decpomdp.suite import load_suite, parse_suite, quick_suite_path, run_suite

TINY = """
[suite]
name = "tiny"
seed = 5
trials = 40
time_limit = 120
memory_limit = "1G"
[criteria.short]
horizon = 4
discount = 0.9
[criteria.literature]
per_problem = true
[methods.random]
[methods.paper]
kind = "learner"
preset = "paper"
steps = 500
[methods.mbdp-k2]
kind = "mbdp"
max_trees = 2
work_limit = 100000
[methods.exact]
work_limit = 1000
[methods.jesp]
restarts = 2
work_limit = 200
max_tree_nodes = 10
[methods.bound]
work_limit = 100000
[methods.fbhsvi-bound]
kind = "fbhsvi"
work_limit = 1
min_horizon = 4
heuristic = "bound"
bound_work_limit = 3000
[methods.mmdp]
[problems.dectiger]
literature = { horizon = 3, discount = 1.0 }
[problems.recycling]
literature = "none given"
"""


def _cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "decpomdp", "benchmark", *args],
                          capture_output=True, text=True, **kwargs)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tiny")
    spec = parse_suite(TINY, path=str(folder / "tiny.toml"))
    return spec, run_suite(spec, folder / "out", workers=1)


def _by(outcome, problem, criterion, method):
    return next(r for r in outcome.records if (r["problem"], r["criterion"], r["method"])
                == (problem, criterion, method))


def test_records_are_what_the_library_computes(tiny):
    from decpomdp.evaluation import evaluate
    from decpomdp.learning import LearnerConfig, learn
    from decpomdp.planning import plan

    spec, outcome = tiny
    tiger = decpomdp.load("dectiger")
    learned = learn(tiger, config=LearnerConfig(discount=0.9), steps=500, trials=40, seed=5)
    scores = evaluate(tiger, learned, test_steps=4, discount=0.9)
    paper = _by(outcome, "dectiger", "short", "paper")
    assert paper["value"] == pytest.approx(float(np.mean(scores)), abs=1e-12)
    assert paper["n"] == 40 and paper["steps_per_trial"] == 500 and paper["sampled"]
    mbdp = plan(tiger.flatten(), 4, "mbdp", discount=0.9, seed=5, max_trees=2,
                work_limit=100000)
    row = _by(outcome, "dectiger", "short", "mbdp-k2")
    assert row["value"] == mbdp.value and row["work"] == mbdp.work and row["budget"] is None
    bound = plan(tiger.flatten(), 4, "fbhsvi", discount=0.9, seed=5, work_limit=1,
                 heuristic="bound", bound_work_limit=3000)
    row = _by(outcome, "dectiger", "short", "fbhsvi-bound")
    assert row["upper"] == bound.upper and row["work"] == 1 and row["budget"] == "work"
    assert row["settings"]["bound_work_limit"] == 3000
    exact = _by(outcome, "dectiger", "literature", "exact")
    assert exact["optimal"] and exact["longest_proven"] == 3
    assert exact["proven"] == [[1, -2.0], [2, -4.0], [3, pytest.approx(5.1908125)]]
    assert exact["published"] == pytest.approx(5.1908125)


def test_skips_say_why_and_every_cell_has_a_record(tiny):
    spec, outcome = tiny
    assert len(outcome.records) == 2 * 2 * len(spec.methods)
    jesp = _by(outcome, "dectiger", "short", "jesp")
    assert jesp["status"] == "skipped" and "max_tree_nodes 10" in jesp["reason"]
    short = _by(outcome, "dectiger", "literature", "fbhsvi-bound")
    assert short["status"] == "skipped" and "below this row's min_horizon 4" in short["reason"]
    none = _by(outcome, "recycling", "literature", "mbdp-k2")
    assert none["status"] == "skipped" and none["reason"] == "criterion literature: none given"
    for record in outcome.records:
        assert record["status"] in ("ok", "skipped")
        assert (record["reason"] is None) == (record["status"] == "ok")


def test_outputs_separate_values_from_timings(tiny):
    spec, outcome = tiny
    data = json.loads((outcome.out / "records.json").read_text())
    assert len(data["records"]) == len(outcome.records) and data["checks"] == outcome.checks
    assert all("seconds" not in r and "provenance" not in r for r in data["records"])
    timings = json.loads((outcome.out / "timings.json").read_text())["timings"]
    assert set(timings) == {r["key"] for r in outcome.records}
    some = next(iter(timings.values()))["provenance"]
    assert {"command", "version", "commit", "dependencies", "machine"} <= set(some)
    assert some["machine"]["cores"] == os.cpu_count()
    assert some["dependencies"]["installed"]["numpy"] == np.__version__
    assert outcome.checks and not outcome.failed_checks


def test_a_rerun_runs_nothing_and_writes_the_same_records(tiny):
    spec, outcome = tiny
    before = (outcome.out / "records.json").read_bytes()
    again = run_suite(spec, outcome.out, workers=1)
    assert again.ran == 0 and again.skipped == len(outcome.records)
    assert (outcome.out / "records.json").read_bytes() == before
    runs = json.loads((outcome.out / "runs.json").read_text())["runs"]
    assert [r["ran"] for r in runs[-2:]] == [outcome.ran, 0]


def test_report_is_made_from_the_records(tiny, tmp_path):
    spec, outcome = tiny
    page, figure = tmp_path / "bench.md", tmp_path / "figures" / "bench.png"
    done = _cli("--report", str(outcome.out), "--markdown", str(page), "--figure", str(figure))
    assert done.returncode == 0, done.stderr
    text = page.read_text()
    assert figure.stat().st_size > 1000 and "figures/bench.png" in text
    mbdp = _by(outcome, "dectiger", "short", "mbdp-k2")
    assert f"{mbdp['value']:.3f} (mbdp-k2)" in text
    assert "Made by these runs" in text and "## Criterion `literature`" in text
    missing = _cli("--report", str(tmp_path))
    assert missing.returncode == 2 and "no records.json" in missing.stderr


def test_a_failed_check_fails_the_command(tmp_path):
    suite = tmp_path / "bad.toml"
    # a "learner" that does not learn and starts from theta = 0 is uniform random: not above it
    suite.write_text(TINY.replace('steps = 500', 'steps = 0\nconfig = { init = "zero" }'))
    done = _cli(str(suite), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet")
    assert done.returncode == 3, done.stderr
    assert "check failed: dectiger short: learner > random (paper vs random)" in done.stderr
    assert "failed" in (tmp_path / "out" / "summary.md").read_text()


def test_a_cell_the_library_refuses_is_an_error_record_and_the_run_goes_on(tmp_path):
    text = TINY.replace('steps = 500', 'steps = 10\nconfig = { tracking = "independent" }')
    outcome = run_suite(parse_suite(text, path="t.toml"), tmp_path / "out", workers=1)
    row = _by(outcome, "dectiger", "short", "paper")
    assert row["status"] == "error" and row["value"] is None
    assert row["reason"].startswith("ConfigError: ") and "independent" in row["reason"]
    assert _by(outcome, "dectiger", "short", "mbdp-k2")["status"] == "ok"
    assert not any(c["method"].startswith("paper") for c in outcome.checks)


def test_dry_run_lists_cells_without_running(tmp_path):
    done = _cli("--quick", "--dry-run", "--json", "--out", str(tmp_path / "q"))
    assert done.returncode == 0, done.stderr
    cells = json.loads(done.stdout)["cells"]
    assert len(cells) == len(load_suite(quick_suite_path()).methods) * 4 * 2
    assert not any(c["done"] for c in cells) and not (tmp_path / "q").exists()
    both = _cli("--quick", str(quick_suite_path()))
    assert both.returncode == 2 and "not both" in both.stderr


def test_problems_option_keeps_the_full_suites_cells(tmp_path):
    """--problems runs a subset whose cells are the full suite's (same keys and files)."""
    full = json.loads(_cli("--quick", "--dry-run", "--json", "--out", str(tmp_path)).stdout)
    some = _cli("--quick", "--dry-run", "--json", "--out", str(tmp_path),
                "--problems", "dectiger, recycling")
    assert some.returncode == 0, some.stderr
    cells = json.loads(some.stdout)["cells"]
    assert {c["problem"] for c in cells} == {"dectiger", "recycling"}
    expected = [(c["problem"], c["criterion"], c["method"], c["file"]) for c in full["cells"]
                if c["problem"] in ("dectiger", "recycling")]
    assert [(c["problem"], c["criterion"], c["method"], c["file"]) for c in cells] == expected
    bad = _cli("--quick", "--dry-run", "--problems", "dectiger,nowhere")
    assert bad.returncode == 2 and "nowhere" in bad.stderr and "--problems" in bad.stderr


def test_killed_quick_suite_resumes_to_the_same_data(tmp_path, kill_when_written):
    """kill -9 the command mid-run; the resumed run's records.json equals an uninterrupted one."""
    reference = tmp_path / "reference"
    done = _cli("--quick", "--out", str(reference), "--workers", "2", "--quiet")
    assert done.returncode == 0, done.stderr
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "decpomdp", "benchmark", "--quick", "--out",
                             str(out), "--workers", "1", "--quiet"], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    kill_when_written(proc, out / "cells", 40)  # the skipped cells come first
    assert proc.returncode == -signal.SIGKILL
    written = len(list((out / "cells").glob("*.json")))
    total = len(list((reference / "cells").glob("*.json")))
    assert written < total and not (out / "records.json").exists()
    resumed = _cli("--quick", "--out", str(out), "--workers", "2", "--json")
    assert resumed.returncode == 0, resumed.stderr
    report = json.loads(resumed.stdout)
    assert report["already_done"] >= 40 and report["ran"] > 0
    assert (out / "records.json").read_bytes() == (reference / "records.json").read_bytes()


def test_ray_backend_gives_the_same_records(tiny, tmp_path):
    pytest.importorskip("ray")
    spec, outcome = tiny
    ray = run_suite(spec, tmp_path / "ray", backend="ray", workers=2)
    assert (tmp_path / "ray" / "records.json").read_bytes() == (
        outcome.out / "records.json").read_bytes()
    assert ray.ran == outcome.ran


def test_a_suite_that_gained_a_method_reuses_its_cells_at_their_new_places(tiny, tmp_path):
    """Adding a method before others moves the later cells; the cells already run are read
    back (nothing runs again but the new ones) and records.json numbers them by position."""
    import shutil

    spec, outcome = tiny
    out = tmp_path / "out"
    shutil.copytree(outcome.out, out, ignore=shutil.ignore_patterns(".lock"))
    text = TINY.replace("[methods.mbdp-k2]", "[methods.init]\npreset = \"paper\"\n"
                        "[methods.mbdp-k2]")
    again = run_suite(parse_suite(text, path="grown.toml"), out, workers=1)
    assert again.skipped == len(outcome.records)  # every earlier cell read back, none rerun
    assert len(again.records) > len(outcome.records)
    data = json.loads((out / "records.json").read_text())
    assert [r["index"] for r in data["records"]] == list(range(len(data["records"])))
    old = {r["key"]: r for r in outcome.records}
    moved = [r for r in again.records if r["key"] in old and r["index"] != old[r["key"]]["index"]]
    assert moved  # the inserted method did move later cells
    assert all(r["value"] == old[r["key"]]["value"] for r in moved)
