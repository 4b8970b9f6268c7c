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

RESULTS, LEARNER = "docs/results.md", "docs/learner.md"
MBDP, PLANNERS = "docs/mbdp.md", "docs/planners.md"


def _range(pair) -> str:
    """``[a, b]`` as the pages write a range: ``a-b``."""
    return "-".join(str(x) for x in pair)


# --- the joint learner (docs/learner.md): the sweep, the grid run ---
# (this machine's speed, floor and compile time are docs/data/bench/learner.json's,
# rendered by scripts/bench_pages.py and checked by tests/test_bench_pages.py)

def _learner() -> list[tuple[str, str]]:
    d = NUMBERS[LEARNER]
    sweep = d["step_size_sweep"]
    return [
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


# --- MBDP (docs/mbdp.md): Table 1's numbers in its prose ---
# (its Monte Carlo estimate, the paper's MBDP on Dec-Tiger, the time per case and
# docs/results.md's bench_mbdp row are docs/data/bench/mbdp_*.json's, rendered by
# scripts/bench_pages.py and checked by tests/test_bench_pages.py; the suite's table is
# tests/test_docs_tables.py's)

def _mbdp() -> list[tuple[str, str]]:
    grid, tiger = TABLE1["paper-grid"], TABLE1["dectiger"]
    return [
        (MBDP, f"Dec-Tiger {tiger['planner']:.3f} >= 10.874"),
        (MBDP, f"paper-grid {grid['planner']:.3f} >= 28"),
        (MBDP, f"Dec-Tiger [{tiger['pomdp_lower']:.3f}, {tiger['pomdp_upper']:.3f}], paper-grid "
               f"[{grid['pomdp_lower']:.3f}, {grid['pomdp_upper']:.3f}]"),
    ]


# --- the planners (docs/planners.md; docs/results.md's row of bench_planners) ---
# (docs/results.md's bench_bound row is scripts/bench_pages.py's, tests/test_bench_pages.py)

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
    # broadcastChannel's MBDP value is bench_mbdp.py's five-problem run (docs/mbdp.md)
    mbdp_suite = json.loads((DATA / "bench" / "mbdp_suite.json").read_text())["rows"]
    channel = [r for r in mbdp_suite if (r["problem"], r["horizon"], r["discount"],
                                         r["max_trees"]) == ("broadcastChannel", 50, 1.0, 5)]
    assert len(channel) == 1
    for problem in ("dectiger", "paper-grid"):
        row = TABLE1[problem]
        converged = " (converged)" if problem == "paper-grid" else ""
        quotes.append((PLANNERS, f"| {problem} | 50 | {row['planner']:.4f} | "
                                 f"[{row['pomdp_lower']:.4f}, {row['pomdp_upper']:.4f}]"
                                 f"{converged} | {row['mmdp_bound']:.3f} | unknown |"))
    quotes.append((PLANNERS, f"| broadcastChannel | 50 (undiscounted) | {channel[0]['value']:.4f}"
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
    ]
    # arithmetic, not a measurement: one float64 per pair of the agents' 2^15 histories
    gib = 2**15 * 2**15 * 8 / 2**30
    quotes.append((PLANNERS, f"where enumerating all `2^15 x 2^15` joint histories would "
                             f"allocate {gib:.0f} GiB"))
    return quotes


# (docs/results.md's benchmark rows are scripts/bench_pages.py's, tests/test_bench_pages.py)

def _quotes() -> list[tuple[str, str]]:
    return (_learner() + _learner_scores() + _mbdp() + _planners())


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
