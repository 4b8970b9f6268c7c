"""FB-HSVI's recursive payoffs: the depth ``recursion="auto"`` picks against fixed depths.

Usage::

    python benchmarks/bench_recursion.py [--cases P:H ...] [--depths auto 0 3 ...]
        [--time-limit S] [--json PATH] [--render PATH]

Runs ``fbhsvi(model, H, discount=1, recursion=K)`` for every case and depth, one after the
other in this process (a work unit, the BG solution, is the same on every machine; the
seconds are this machine's), and prints one row per run: the depth that ran (``auto``
resolved by :func:`decpomdp.planning.occupancy._bound.choose_recursion`), the heuristic,
``[value, upper]``, whether it was proven, BG solutions, nested searches and seconds.
``--json`` writes the record (atomically), ``--render`` prints the Markdown table of a
record (docs/planners.md quotes it; ``tests/test_occupancy_doc.py`` checks it).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp._atomic import atomic_write_text  # noqa: E402
from decpomdp._provenance import provenance  # noqa: E402
from decpomdp.planning.occupancy.search import fbhsvi  # noqa: E402

CASES = ("dectiger:6", "dectiger:7", "dectiger:8", "Mars:4", "Mars:5", "boxPushingUAI07:4",
         "fireFighting_2_3_3:4", "fireFighting_2_3_3:5", "GridSmall:6")
DEPTHS = ("auto", "0")


def run_case(problem: str, horizon: int, depth: int | str, limit: float) -> dict[str, Any]:
    """One search; its numbers."""
    model = decpomdp.load(problem)
    start = time.perf_counter()
    result = fbhsvi(model, horizon, discount=1.0, recursion=depth, time_limit=limit)
    return {"problem": problem, "horizon": horizon, "asked": depth,
            "recursion": int(result.settings["recursion"]),
            "heuristic": result.settings["heuristic"], "value": float(result.value),
            "upper": float(result.upper), "optimal": bool(result.optimal),
            "budget": result.budget, "work": int(result.work),
            "nested": int(result.stats["nested_searches"]),
            "seconds": round(time.perf_counter() - start, 2)}


def render(record: dict[str, Any]) -> str:
    """The Markdown table of a record."""
    lines = ["| problem | H | recursion asked | K ran | heuristic | value | upper | proven "
             "| BG solutions | nested searches | s |",
             "|---|---:|---|---:|---|---:|---:|---|---:|---:|---:|"]
    for e in record["runs"]:
        upper = "=" if e["optimal"] else f"{e['upper']:.6f}"
        proven = "yes" if e["optimal"] else f"no ({e['budget'] or 'stalled'})"
        lines.append(f"| {e['problem']} | {e['horizon']} | {e['asked']} | {e['recursion']} "
                     f"| {e['heuristic']} | {e['value']:.6f} | {upper} | {proven} "
                     f"| {e['work']} | {e['nested']} | {e['seconds']:.1f} |")
    return "\n".join(lines)


def _depth(text: str) -> int | str:
    return text if text == "auto" else int(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=list(CASES), metavar="P:H")
    parser.add_argument("--depths", nargs="+", default=list(DEPTHS), metavar="auto|K")
    parser.add_argument("--time-limit", type=float, default=300.0,
                        help="seconds per search (default 300)")
    parser.add_argument("--json", type=Path, default=None, help="write the record here")
    parser.add_argument("--render", type=Path, default=None, metavar="PATH",
                        help="print the table of this record and exit")
    args = parser.parse_args()
    if args.render is not None:
        print(render(json.loads(args.render.read_text())))
        return
    cases = []
    for case in args.cases:
        problem, _, horizon = case.partition(":")
        if not horizon.isdigit():
            parser.error(f"--cases: expected PROBLEM:H, got {case!r}")
        cases.append((problem, int(horizon)))
    fbhsvi(decpomdp.load("dectiger"), 4, discount=1.0)  # compile before the first timing
    runs = []
    for problem, horizon in cases:
        for depth in args.depths:
            entry = run_case(problem, horizon, _depth(depth), args.time_limit)
            runs.append(entry)
            print(render({"runs": [entry]}).splitlines()[-1], flush=True)
    command = " ".join(["python", "benchmarks/bench_recursion.py"] + sys.argv[1:])
    record = {"command": command, "time_limit": args.time_limit,
              "provenance": provenance(command), "runs": runs}
    print(render(record))
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
