"""The run-derived numbers of the findings pages and the benchmark scripts table are data's.

``docs/data/docs_numbers.json`` holds, page by page and measurement by measurement, the
numbers that runs gave (speeds, timings, scores, memory) with the command and the session
that gave them; Table 1's numbers come from ``docs/data/table1.json``, as in
``tests/test_doc_numbers.py``. Every quotation below is built from those files and must
stand in its page as it is, so a number changes in the data first and in the text through
this test. A number that two pages quote is one entry, built once and required in both.
"""

from __future__ import annotations

import datetime
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"
NUMBERS = json.loads((DATA / "docs_numbers.json").read_text())
TABLE1 = {row["problem"]: row for row in json.loads((DATA / "table1.json").read_text())["rows"]}

RESULTS, LEARNER, LOCALITY = "docs/results.md", "docs/learner.md", "docs/locality.md"
MBDP, PLANNERS = "docs/mbdp.md", "docs/planners.md"


def _range(pair) -> str:
    """``[a, b]`` as the pages write a range: ``a-b``."""
    return "-".join(str(x) for x in pair)


# --- the joint learner (docs/learner.md): the Zen 1 machine's profile, the sweep, the grid run ---
# (this machine's speed, floor and compile time are docs/data/bench/learner.json's,
# rendered by scripts/bench_pages.py and checked by tests/test_bench_pages.py)

def _learner() -> list[tuple[str, str]]:
    d = NUMBERS[LEARNER]
    perf = d["perf_profile_zen1"]["perf_percent"]
    rp = d["row_pass_zen1"]["row_pass_cycles"]
    rows = d["row_pass_zen1"]["support_rows"]
    comp = d["compile_zen1"]
    fm, rev = d["fastmath"], d["tried_and_reverted"]
    sweep = d["step_size_sweep"]
    return [
        (LEARNER, f"perf attributed about {perf['row pass']}% of an agent-step to the row "
                  f"pass, {perf['w update']}% to the `w` update and {perf['exp']}% to `exp`"),
        (LEARNER, f"so its {rows} × 8 pairs needed at least {rp['store_bound']:,} cycles, and "
                  f"perf put it at about {rp['perf']:,}"),
        (LEARNER, f"arithmetic bound ({rp['arithmetic_bound']} cycles), about "
                  f"{rp['saving_percent']}% of an agent-step there"),
        (LEARNER, f"about {fm['faster_percent']}% faster (400 × 10,000, two pairs alternated: "
                  f"{fm['fastmath_seconds'][0]} and {fm['fastmath_seconds'][1]} s against "
                  f"{fm['default_seconds'][0]} and {fm['default_seconds'][1]} s)"),
        (LEARNER, f"within the noise, {rev['two_rows_per_loop_percent']}%"),
        (LEARNER, f"{rev['sum_while_writing_slower_percent']}% slower"),
        (LEARNER, f"On the Zen 1 machine the two took about {comp['learn_trials']} s and "
                  f"{_range(comp['evaluate_runs'])} s, against "
                  f"{comp['with_prange']['learn_trials']} s and "
                  f"{comp['with_prange']['evaluate_runs']} s when the kernels were"),
        (LEARNER, f"put {comp['inlining_percent']}% of what remains in Numba's inlining"),
        (LEARNER, f"LLVM (about {comp['llvm_seconds']} s)"),
        (LEARNER, sweep["output"]),
        (LEARNER, f"{sweep['seconds']} s, 2 cores"),
        (LEARNER, "chosen (now the `LearnerConfig` defaults): " +
                  ", ".join(f"{k}={v}" for k, v in sweep["chosen"].items())),
        (LEARNER, f"about {d['impossible_observations']['per_trial']} impossible-observation "
                  f"events per trial (of {d['impossible_observations']['belief_updates_per_trial']}"
                  f" belief updates)"),
    ]


def _learner_scores() -> list[tuple[str, str]]:
    """The 'Measured' table of docs/learner.md is Table 1's learned rows."""
    quotes = []
    for problem, row in TABLE1.items():
        quotes.append((LEARNER, f"| {problem} | {row['paper']:.3f} | {row['mean']:.2f} ± "
                                f"{row['stderr']:.2f} | {row['init_only']:.2f} ± "
                                f"{row['init_only_stderr']:.2f} | {row['random']:.2f} ± "
                                f"{row['random_stderr']:.2f} |"))
    grid = TABLE1["paper-grid"]
    quotes.append((LEARNER, f"its mean is {grid['mean']:.2f} ± {grid['stderr']:.2f}"))
    return quotes


# --- the factored learner (docs/locality.md) ---

def _locality() -> list[tuple[str, str]]:
    """The kernel comparison that has no record; the page's other measurements are
    scripts/locality_page.py's rendering of docs/data/locality/ (tests/test_locality_page.py)."""
    k = NUMBERS[LOCALITY]["kernel_changes"]
    return [(LOCALITY, f"from {k['wall_us_n16']} µs (load average {k['load_average']}) to "
                       f"{_range(k['after_wall_us_n16'])} µs")]


# --- MBDP (docs/mbdp.md; docs/results.md's row) ---

def _mbdp() -> list[tuple[str, str]]:
    """docs/mbdp.md's prose numbers that are not the suite's table (tests/test_docs_tables.py
    checks that one); README's MBDP row, whose seconds range covers the recorded runs."""
    d = NUMBERS[MBDP]
    mc, run = d["dectiger_monte_carlo"], d["targets_run"]
    grid, tiger = TABLE1["paper-grid"], TABLE1["dectiger"]
    low, high = NUMBERS[RESULTS]["bench_mbdp_dectiger_seconds"]["range"]
    runs = [float(line.split()[-1]) for block in (run["output"], d["suite_run"]["output"])
            for line in block.splitlines() if line.split()[:4] == ["dectiger", "50", "0.95", "5"]]
    runs.append(run["earlier_seconds"][1])  # the same case, six minutes earlier
    assert len(runs) == 3 and all(low <= s <= high for s in runs), runs
    return [
        (MBDP, f"With {mc['runs']:,} runs instead of 2,000 the Monte Carlo estimate is "
               f"{mc['mean']:.3f} ± {mc['stderr']:.3f}"),
        (MBDP, f"Monte Carlo {mc['mean']:.3f} ± {mc['stderr']:.3f} over {mc['runs']:,} runs"),
        (MBDP, f"a run takes about {_range(mc['run_seconds'])} s here"),
        (MBDP, f"({d['plain_mbdp_stall']['value']} at gamma 0.95, H = 50, for K = "
               f"{d['plain_mbdp_stall']['max_trees'][0]} to "
               f"{d['plain_mbdp_stall']['max_trees'][1]})"),
        (MBDP, f"Dec-Tiger {tiger['planner']:.3f} >= 10.874"),
        (MBDP, f"paper-grid {grid['planner']:.3f} >= 28"),
        (MBDP, f"Dec-Tiger [{tiger['pomdp_lower']:.3f}, {tiger['pomdp_upper']:.3f}], paper-grid "
               f"[{grid['pomdp_lower']:.3f}, {grid['pomdp_upper']:.3f}]"),
        (RESULTS, f"| Dec-Tiger h = 50: {tiger['planner']:.2f} in {low}-{high} s;"),
    ]


# --- the planners (docs/planners.md; docs/results.md's rows: bench_planners, bench_bound) ---

def _planners() -> list[tuple[str, str]]:
    d = NUMBERS[PLANNERS]
    reach = d["reach"]
    rows = {(r[0], r[1]): r for r in reach["rows"]}
    quotes = [(PLANNERS, "| {} | {} | {} | {} | {} | {} | {:.2f} | {} | {} | {} |".format(*r))
              for r in reach["rows"]]
    quoted = reach["broadcastChannel_seconds_quoted"]  # "about 1", "4-7", "7-18" s
    for horizon in ("20", "50", "100"):
        low, high = quoted[horizon]
        assert low <= rows[("broadcastChannel", int(horizon))][6] <= high, horizon
    quotes += [
        (PLANNERS, "its horizons 20, 50 and 100 are solved in about {:.0f}, {}-{} and {}-{} "
                   "s".format(quoted["20"][1], *quoted["50"], *quoted["100"])),
        (PLANNERS, f"ended the search after {rows[('GridSmall', 8)][6]:.0f} s"),
        (RESULTS, f"| broadcastChannel h = 100 proven in "
                 f"{rows[('broadcastChannel', 100)][6]:.0f} s; see `docs/planners.md` |"),
    ]
    mbdp_suite = NUMBERS[MBDP]["suite_run"]["output"]
    channel = [line for line in mbdp_suite.splitlines()
               if line.startswith("broadcastChannel") and line.split()[1:3] == ["50", "1"]]
    assert len(channel) == 1
    for problem in ("dectiger", "paper-grid"):
        row = TABLE1[problem]
        converged = " (converged)" if problem == "paper-grid" else ""
        quotes.append((PLANNERS, f"| {problem} | 50 | {row['planner']:.4f} | "
                                 f"[{row['pomdp_lower']:.4f}, {row['pomdp_upper']:.4f}]"
                                 f"{converged} | {row['mmdp_bound']:.3f} | unknown |"))
    quotes.append((PLANNERS, f"| broadcastChannel | 50 (undiscounted) | {channel[0].split()[7]}"
                             " | — | — | 45.501604 |"))
    refs = d["references_suite"]["output"]
    tiger50 = [line for line in refs.splitlines() if line.startswith("| dectiger | 50 | 0.95 |")]
    assert len(tiger50) == 1
    quick = float(tiger50[0].split("|")[4])
    quotes += [
        (PLANNERS, f"`{d['references_suite']['command']}` (one run on this 2-core machine, "
                   "load average 0.3-1.5 with one other job;"),
        (PLANNERS, refs),
        (PLANNERS, f"(Dec-Tiger h = 50: {quick:.2f}; at its default 5: "
                   f"{TABLE1['dectiger']['planner']:.2f})"),
        (PLANNERS, f"The six calls take {_range(d['example_seconds']['seconds'])} s together "
                   "here"),
    ]
    cases = d["issue_cases"]
    quotes += [
        (PLANNERS, f"proves the optimum 18.313228 in {cases['search_seconds']} s of search, "
                   f"{cases['command_seconds']} s and {cases['peak_mib']} MiB peak for the "
                   f"whole command (`/usr/bin/time`); horizon 16 takes "
                   f"{cases['horizon_16']['seconds']} s, {cases['horizon_16']['peak_mib']} MiB"),
        (PLANNERS, f"where enumerating all `2^15 x 2^15` joint histories would allocate "
                   f"{cases['before']['old_evaluator_gib_h16']} GiB"),
        (PLANNERS, "(Dec-Tiger horizon 3 takes about "
                   f"{d['brute_force_dectiger_h3_seconds']['seconds']} s)"),
        (PLANNERS, f"made a 324x324 solve {d['openblas_threads']['slower_times']} times slower"),
    ]
    # docs/results.md's bench_bound row for Dec-Tiger: the gap is Table 1's, the seconds bound.md's
    tiger = TABLE1["dectiger"]["pomdp_detail"]
    seconds = NUMBERS[RESULTS]["bench_bound_dectiger"]["seconds"]
    quotes += [
        (RESULTS, f"Dec-Tiger: {tiger['gap'] * 100:.1f}% in {seconds} s (`docs/bound.md`) |"),
    ]
    return quotes


# --- the rows of docs/results.md's benchmarks table without a findings page ---
# (bench_sweeps' row is docs/data/bench/sweeps.json's, tests/test_bench_pages.py)

def _readme() -> list[tuple[str, str]]:
    r = NUMBERS[RESULTS]
    rep, read = r["bench_reproduce"], r["bench_read"]
    return [
        (RESULTS, f"cold Numba cache {rep['cold']['seconds']:.1f} s (learning "
                 f"{rep['cold']['learning']} s with `learn_block`'s compilation, testing "
                 f"{rep['cold']['testing']} s), warm {rep['warm_seconds'][0]:.1f} and "
                 f"{rep['warm_seconds'][1]:.1f} s (learning {_range(rep['warm_learning'])} s;"),
        (RESULTS, f"the previous release on the same day: cold "
                 f"{rep['previous_release']['cold']:.1f} s, warm "
                 f"{rep['previous_release']['warm']:.1f} s."),
        (RESULTS, f"| all < {read['all_below_seconds']} s except fireFighting_2_4_3 "
                 f"({_range(read['fireFighting_2_4_3_cpu_seconds'])} s CPU) |"),
    ]


def _quotes() -> list[tuple[str, str]]:
    return (_learner() + _learner_scores() + _locality() + _mbdp() + _planners()
            + _readme())


def _normalised(text: str) -> str:
    return " ".join(text.split())  # line breaks and alignment are not part of a number


@pytest.mark.parametrize("path,text", _quotes())
def test_the_page_quotes_the_data(path, text):
    page = _normalised((ROOT / path).read_text())
    assert _normalised(text) in page, f"{path} does not say {text!r} (from docs/data)"


def test_every_measurement_says_where_it_comes_from():
    """Each measurement names its command (null where the page gives none) and the commit
    that first wrote it, or the data file it is quoted from."""
    for page, entries in NUMBERS.items():
        if page == "about":
            continue
        assert (ROOT / page).is_file(), page
        for name, entry in entries.items():
            if not isinstance(entry, dict) or entry.get("kind") == "target" or "data" in entry:
                continue
            assert {"command", "commit", "date"} <= set(entry), (page, name)
            assert re.fullmatch("[0-9a-f]{7}", entry["commit"]), (page, name)
            datetime.date.fromisoformat(entry["date"])
            for quoted in entry.get("quoted_in", []):
                assert (ROOT / quoted).is_file(), (page, name, quoted)
