"""The benchmark numbers of docs/sweeps.md, docs/learner.md, docs/mbdp.md and docs/results.md
are scripts/bench_pages.py's rendering of the committed records in docs/data/bench/, and what
the pages say about them holds in the records."""

from __future__ import annotations

import json
import shlex
import statistics
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pages(load_script):
    return load_script("scripts/bench_pages.py")


@pytest.fixture(scope="module")
def sweeps(pages):
    return pages.load("sweeps")


@pytest.fixture(scope="module")
def learner(pages):
    return pages.load("learner")


@pytest.mark.parametrize("name", ["bench-sweeps", "bench-learner", "bench-floor",
                                  "bench-compile", "bench-learner-floor",
                                  "bench-mbdp-monte-carlo", "bench-mbdp-plain",
                                  "bench-mbdp-times"])
def test_the_blocks_are_the_rendering_of_the_records(pages, name):
    page = pages.BLOCKS[name].read_text()
    assert pages.quoted(page, name) == pages.render(name), (
        f"{pages.BLOCKS[name].name}'s {name} is stale: run scripts/bench_pages.py --write")


@pytest.mark.parametrize("name", ["bench-learner", "bench-sweeps", "bench-read", "bench-mbdp",
                                  "bench-bound", "bench-reproduce"])
def test_the_results_rows_are_the_rendering_of_the_records(pages, name):
    assert pages.quoted_row(pages.RESULTS.read_text(), name) == pages.row(name)


#: Each record of docs/data/bench/, by the benchmark script that wrote it.
SCRIPTS = {"sweeps": "sweeps", "learner": "learner", "read": "read", "bound": "bound",
           "mbdp_targets": "mbdp", "mbdp_suite": "mbdp", "mbdp_monte_carlo": "mbdp",
           "mbdp_plain": "mbdp"}


def test_every_record_is_listed():
    assert {p.stem for p in (ROOT / "docs" / "data" / "bench").glob("*.json")} == set(SCRIPTS)


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_each_record_names_its_command_and_provenance(pages, name):
    record = pages.load(name)
    argv = shlex.split(record["command"])
    assert argv[1] == f"benchmarks/bench_{SCRIPTS[name]}.py"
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


def test_the_operation_count_is_the_models(load_script):
    """The record's count is bench_learner's operation_count of paper-grid at the measured
    support, and the support is the reference trial's (deterministic)."""
    import decpomdp

    bench = load_script("benchmarks/bench_learner.py")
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
    assert "docs/mbdp.md" not in numbers
    assert not {"bench_read", "bench_mbdp_dectiger_seconds", "bench_bound_dectiger"} & set(
        numbers["docs/results.md"])


# --- docs/mbdp.md, docs/results.md's rows of bench_mbdp, bench_read and bench_bound ---

def _options(record: dict) -> dict:
    """The cases a bench_mbdp.py command asks for (its defaults where it names none)."""
    argv = shlex.split(record["command"])[2:]
    out = {"--problems": ["dectiger", "paper-grid"], "--horizons": ["50"],
           "--discounts": ["0.95"], "--max-trees": ["3", "5", "8"]}
    key = None
    for arg in argv:
        if arg.startswith("--"):
            key = arg
            out[key] = []
        elif key is not None:
            out[key].append(arg)
    return out


@pytest.mark.parametrize("name", ["mbdp_targets", "mbdp_suite", "mbdp_monte_carlo",
                                  "mbdp_plain"])
def test_each_mbdp_record_holds_every_case_of_its_command(pages, name):
    record, opts = pages.load(name), _options(pages.load(name))
    cases = [(p, int(h), float(g), int(k)) for p in opts["--problems"]
             for g in opts["--discounts"] for h in opts["--horizons"] for k in opts["--max-trees"]]
    assert list(pages.mbdp_cases(name)) == cases
    assert all(r["budget"] is None for r in record["rows"]), "no case was cut short"
    assert record["options"]["seed"] == 0 and "--seed" not in opts
    if not record["options"]["plain"]:  # "three passes, at most four best-response rounds"
        assert all(r["passes"] == 3 and r["improve_rounds"] <= 4 for r in record["rows"])


def pages_text(name: str) -> str:
    return (ROOT / "docs" / name).read_text()


def _example() -> str:
    """docs/mbdp.md's first example, on one line."""
    return " ".join(pages_text("mbdp.md").split("```python", 1)[1].split("```", 1)[0].split())


def test_the_monte_carlo_record_is_the_pages_example(pages):
    record = pages.load("mbdp_monte_carlo")
    (r,) = record["rows"]
    mc = r["monte_carlo"]
    example = _example()
    # the example: mbdp(tiger, 50, discount=0.95, max_trees=5, seed=0), then 2,000 runs
    assert (f"mbdp(tiger, {r['horizon']}, discount={r['discount']}, max_trees={r['max_trees']}, "
            f"seed={record['options']['seed']})") in example
    assert (f"evaluate(tiger, r.policy, test_steps={r['horizon']}, episodes=2000, "
            f"discount={r['discount']}, seed={mc['seed']})") in example
    assert f">>> round(r.value, 4) # exact, by forward propagation {r['value']:.4f}" in example
    assert not record["options"]["plain"] and mc["episodes"] == 20_000
    # "within one standard error of the exact" value
    assert abs(mc["mean"] - r["value"]) <= mc["stderr"]


def test_the_paper_mbdp_claims_hold(pages, load_script):
    record = pages.load("mbdp_plain")
    assert record["options"]["plain"] and record["options"]["work_limit"] is None
    bench = load_script("benchmarks/bench_mbdp.py")
    assert {k: record["options"][k] for k in bench.PLAIN} == bench.PLAIN
    # the page's definition of plain MBDP is bench_mbdp.py --plain's
    page = " ".join(pages_text("mbdp.md").split())
    assert ("Plain MBDP (`" + ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                       for k, v in bench.PLAIN.items()) + "`;") in page
    rows = sorted(record["rows"], key=lambda r: r["max_trees"])
    assert [r["max_trees"] for r in rows] == list(range(3, 41))
    assert all((r["problem"], r["horizon"], r["discount"]) == ("dectiger", 50, 0.95)
               and (r["passes"], r["improve_rounds"]) == (1, 0) for r in rows)
    stall, other, always = pages.plain_split(record)
    assert f"{always:.2f}" == "-36.92"  # docs/spec.md's always-listen landmark
    # "stalls ... unless K is large": always-listen for K from 3 up to some K, none after it
    assert stall == list(range(3, stall[-1] + 1)) and len(stall) >= 2
    values = {r["max_trees"]: r["value"] for r in rows}
    assert all(values[k] > always + 1e-6 for k in other)
    # "not to reach the counting controllers' value"; the defaults (K = 5) do
    default = pages.load("mbdp_monte_carlo")["rows"][0]
    assert max(values.values()) < rows[0]["target"] < default["value"]


def test_the_mbdp_timings_are_the_suites_values(pages):
    """Where the suite's records hold a case that bench_mbdp.py ran, they hold its value."""
    records = json.loads((ROOT / "docs" / "data" / "suite" / "records.json").read_text())
    suite = {(r["problem"], r["horizon"], r["discount"], r["method"]): r["value"]
             for r in records["records"] if r["method"].startswith("mbdp-k")}
    matched = 0
    for name in ("mbdp_targets", "mbdp_suite", "mbdp_monte_carlo"):
        for (problem, h, g, k), r in pages.mbdp_cases(name).items():
            value = suite.get((problem, h, g, f"mbdp-k{k}"))
            if value is not None:
                matched += 1
                assert r["value"] == pytest.approx(value, abs=1e-9), (name, problem, h, g, k)
    assert matched >= 10
    # docs/results.md's row: the value at K = 5 is Table 1's planner column, in every run
    table1 = {r["problem"]: r for r in json.loads(
        (ROOT / "docs" / "data" / "table1.json").read_text())["rows"]}
    for problem in ("dectiger", "paper-grid"):
        runs = pages.mbdp_runs(problem)
        assert len(runs) >= 2
        assert all(r["value"] == pytest.approx(table1[problem]["planner"], abs=1e-9)
                   for _, r in runs)


def test_the_read_record_reads_every_bundled_file(pages):
    from decpomdp.problems import _bundled

    record = pages.load("read")
    assert [r["problem"] for r in record["rows"]] == sorted(_bundled())
    assert record["repeat"] == 3 and "--repeat" not in record["command"]
    rows = {r["problem"]: r for r in record["rows"]}
    # the row names fireFighting_2_4_3 apart: it is the slowest, by far
    slowest = max(rows.values(), key=lambda r: r["wall_s"])
    assert slowest["problem"] == "fireFighting_2_4_3"
    assert all(r["wall_s"] < slowest["wall_s"] / 10 for r in rows.values() if r is not slowest)


def test_the_bound_record_is_table1s_bracket(pages):
    """Dec-Tiger's bracket from bench_bound.py is Table 1's (both converge before any budget),
    and the grid's figure in the row is the earlier machine's, as the row says."""
    record = pages.load("bound")
    (tiger,) = record["rows"]
    row = next(r for r in json.loads((ROOT / "docs" / "data" / "table1.json").read_text())[
        "rows"] if r["problem"] == "dectiger")
    assert (tiger["problem"], tiger["horizon"], tiger["discount"]) == ("dectiger", 50, 0.95)
    assert tiger["converged"] and tiger["budget"] is None
    assert tiger["lower"] == pytest.approx(row["pomdp_lower"], abs=1e-6)
    assert tiger["upper"] == pytest.approx(row["pomdp_upper"], abs=1e-6)
    assert f"{tiger['gap'] * 100:.1f}" == f"{row['pomdp_detail']['gap'] * 100:.1f}"
    measurements = json.loads((ROOT / "docs" / "data" / "measurements.json").read_text())
    assert "Zen 1" in measurements["about"]
