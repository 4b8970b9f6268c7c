"""The benchmark numbers of docs/sweeps.md, docs/learner.md and docs/results.md are
scripts/bench_pages.py's rendering of the committed records in docs/data/bench/, and what
the pages say about them holds in the records."""

from __future__ import annotations

import importlib.util
import json
import shlex
import statistics
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def pages():
    return _module(ROOT / "scripts" / "bench_pages.py")


@pytest.fixture(scope="module")
def sweeps(pages):
    return pages.load("sweeps")


@pytest.fixture(scope="module")
def learner(pages):
    return pages.load("learner")


@pytest.mark.parametrize("name", ["bench-sweeps", "bench-learner", "bench-floor",
                                  "bench-compile", "bench-learner-floor"])
def test_the_blocks_are_the_rendering_of_the_records(pages, name):
    page = pages.BLOCKS[name].read_text()
    assert pages.quoted(page, name) == pages.render(name), (
        f"{pages.BLOCKS[name].name}'s {name} is stale: run scripts/bench_pages.py --write")


@pytest.mark.parametrize("name", ["bench-learner", "bench-sweeps"])
def test_the_results_rows_are_the_rendering_of_the_records(pages, name):
    assert pages.quoted_row(pages.RESULTS.read_text(), name) == pages.row(name)


@pytest.mark.parametrize("name", ["sweeps", "learner"])
def test_each_record_names_its_command_and_provenance(pages, name):
    record = pages.load(name)
    argv = shlex.split(record["command"])
    assert argv[1] == f"benchmarks/bench_{name}.py"
    assert argv[argv.index("--json") + 1] == f"docs/data/bench/{name}.json"
    prov = record["provenance"]
    assert prov["command"] == record["command"]
    assert {"version", "commit", "dependencies", "machine", "date"} <= set(prov)
    assert len(prov["commit"]) == 40, "the run was made at a committed state"
    assert prov["dependencies"]["constraints_match"], "the pinned versions"
    assert record["seconds"] > 0 and len(record["load_average_before"]) == 3


# --- docs/sweeps.md ---

def test_the_sweeps_record_is_the_default_sizes(sweeps):
    """The page says 'default sizes': the command sets none of them."""
    argv = shlex.split(sweeps["command"])
    assert not {"--cells", "--trials", "--steps", "--repeats"} & set(argv)
    assert (sweeps["sweep"]["cells"], sweeps["sweep"]["trials"], sweeps["sweep"]["steps"],
            sweeps["repeats"]) == (8, 50, 2000, 3)
    assert len(sweeps["runs"]) == sweeps["repeats"] * len(sweeps["rows"])


def test_the_sweeps_rows_are_the_medians_of_the_runs(pages, sweeps):
    for key, r in pages.sweeps_rows(sweeps).items():
        rates = [x["cells"] / x["seconds"] for x in sweeps["runs"]
                 if (x["backend"], x["workers"], x["threads"]) == key]
        assert len(rates) == sweeps["repeats"]
        assert r["cells_per_s"] == pytest.approx(statistics.median(rates), rel=1e-3)
        assert r["cells_per_s_range"] == pytest.approx([min(rates), max(rates)], rel=1e-3)
        base = pages.round_ratio(sweeps, key, ("local", 1, sweeps["cpus"]))
        assert r["vs_local_1"] == pytest.approx(statistics.median(base), rel=1e-3)


def test_the_sweeps_claims_hold(pages, sweeps):
    rows = pages.sweeps_rows(sweeps)
    assert {("local", 1, 2), ("local", 1, 1), ("local", 2, 1), ("ray", 1, 1),
            ("ray", 2, 1)} == set(rows)
    # "as fast with one Numba thread per cell as with 2, or faster, in each round"
    assert min(pages.round_ratio(sweeps, ("local", 1, 1), ("local", 1, 2))) >= 1.0
    # "far from the 2 times that two idle cores would allow"
    assert statistics.median(pages.round_ratio(sweeps, ("ray", 2, 1), ("ray", 1, 1))) < 1.5
    # "the rounds' rates of every configuration overlap those of every other"
    lows = [r["cells_per_s_range"][0] for r in rows.values()]
    highs = [r["cells_per_s_range"][1] for r in rows.values()]
    assert max(lows) <= min(highs)
    assert sweeps["identical_tables"]
    page = " ".join(pages.SWEEPS.read_text().split())
    assert "the rounds' rates of every configuration overlap those of every other" in page


# --- docs/learner.md, docs/results.md ---

def test_the_learner_record_is_the_pages_sizes(pages, learner):
    full, one, ref = pages.learner_rows(learner)
    assert "--cold-compile" in shlex.split(learner["command"])
    assert (full["trials"], full["steps"], full["median_of"]) == (2000, 10_000, 3)
    assert (one["trials"], one["steps"], ref["trials"], ref["steps"]) == (200, 10_000, 2, 1000)
    assert learner["problem"] == "paper-grid" and learner["agents"] == 2
    walls = [r["wall"] for r in learner["runs"]]
    assert len(walls) == 3 and full["wall_s"] == pytest.approx(statistics.median(walls))
    agent_steps = full["trials"] * full["steps"] * learner["agents"]
    assert full["agent_steps_per_s"] == pytest.approx(agent_steps / full["wall_s"], rel=1e-4)


def test_the_floor_is_its_own_arithmetic(pages, learner):
    c, ns, floor = learner["count"], learner["ns_per_operation"], learner["floor"]
    full, _, _ = pages.learner_rows(learner)
    total = c["flops"] * ns["flop"] + c["divisions"] * ns["division"] + c["exp"] * ns["exp"]
    assert floor["ns"] == pytest.approx(total, rel=1e-4)
    assert floor["agent_steps_per_s"] == pytest.approx(floor["cores"] / (total * 1e-9), rel=1e-4)
    assert floor["kernel_vs_floor"] == pytest.approx(full["cpu_ns_per_agent_step"] / total,
                                                     rel=1e-4)
    # a floor: the kernel's measured CPU time per agent-step is above it, with both thread counts
    assert all(r["cpu_ns_per_agent_step"] > floor["ns"] for r in learner["rows"]
               if r["engine"] == "compiled")


def test_the_operation_count_is_the_models():
    """The record's count is bench_learner's operation_count of paper-grid at the measured
    support, and the support is the reference trial's (deterministic)."""
    import decpomdp

    bench = _module(ROOT / "benchmarks" / "bench_learner.py")
    record = json.loads((ROOT / "docs" / "data" / "bench" / "learner.json").read_text())
    model = decpomdp.load("paper-grid", discount=0.95)
    support = bench.support_size(model)
    assert support == pytest.approx(record["count"]["support_rows"], rel=1e-5)
    count = bench.operation_count(model, support)
    for key in ("flops", "flops_rows", "flops_belief", "divisions", "exp", "states",
                "joint_actions"):
        assert count[key] == pytest.approx(record["count"][key], rel=1e-5), key
    assert (count["states"], count["joint_actions"], count["exp"]) == (81, 16, 30)


def test_the_learner_claims_hold(pages, learner):
    full, one, ref = pages.learner_rows(learner)
    assert learner["compiled_vs_reference"] == pytest.approx(
        full["agent_steps_per_s"] / ref["agent_steps_per_s"], rel=1e-4)
    assert learner["compiled_vs_reference"] > 100
    floor = learner["floor"]
    # "missed by ... in wall time": the run is slower than the floor's rate
    assert full["agent_steps_per_s"] < floor["agent_steps_per_s"]
    cc = learner["cold_compile_cpu_seconds"]
    assert cc["learn_cpu"] > 0 and cc["evaluate_cpu"] > 0


def test_the_replaced_numbers_are_gone_from_docs_numbers():
    numbers = json.loads((ROOT / "docs" / "data" / "docs_numbers.json").read_text())
    assert "docs/sweeps.md" not in numbers
    assert not {"bench_learner_this_release", "bench_learner_rewrite_run",
                "cpu_per_agent_step_this_release", "arithmetic_floor", "targets",
                "compile_seconds"} & set(numbers["docs/learner.md"])
