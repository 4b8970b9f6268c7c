"""MBDP and the centralized POMDP bound across the bundled suite, beside the known exact optima.

For each bundled problem (the syntax-only ``example`` and the 2,025-state
``fireFighting_2_4_3`` left out unless named), each horizon and each discount it runs
MBDP (``max_trees`` trees) and the centralized POMDP bound, each under a work budget (its
numbers are the same on any machine) with a time limit as a safety stop, and prints one
Markdown table: MBDP's exact value, the bound's
``[lower, upper]`` bracket and whether it reached its 1% target, the MMDP value, the
exact optimum where a published one is known (``tests/planning/golden_values.csv`` and the
reach table of ``docs/planners.md``), and the seconds of each.

Run::

    .venv/bin/python benchmarks/bench_references.py                       # the whole table
    .venv/bin/python benchmarks/bench_references.py --problems dectiger --horizons 10
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path

import decpomdp
from decpomdp.planning import solve_mmdp_finite
from decpomdp.planning.mbdp.planner import mbdp
from decpomdp.planning.relaxations.pomdp import pomdp_bound

ROOT = Path(__file__).resolve().parents[1]
SKIP = ("example", "fireFighting_2_4_3")
#: Published optima at the longer horizons (masplan's table; docs/planners.md, reach table).
PUBLISHED = {
    ("broadcastChannel", 1.0, 20): 18.313228,
    ("broadcastChannel", 1.0, 50): 45.501604,
    ("dectiger", 1.0, 7): 9.993500,
    ("dectiger", 1.0, 8): 12.217000,
}


def known_optima() -> dict[tuple[str, float, int], float]:
    out = dict(PUBLISHED)
    path = ROOT / "tests" / "planning" / "golden_values.csv"
    if path.exists():
        with open(path) as handle:
            for row in csv.DictReader(line for line in handle if not line.startswith("#")):
                try:
                    out[(row["problem"], round(float(row["discount"]), 6), int(row["horizon"]))] = (
                        float(row["value"])
                    )
                except (KeyError, ValueError):
                    continue
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problems", nargs="+", default=None)
    parser.add_argument("--horizons", nargs="+", type=int, default=[10, 20, 50])
    parser.add_argument("--discounts", nargs="+", type=float, default=[0.95, 1.0])
    parser.add_argument("--max-trees", type=int, default=3)
    parser.add_argument("--mbdp-work-limit", type=int, default=None,
                        help="belief backups per MBDP run (default: none)")
    parser.add_argument("--mbdp-time-limit", type=float, default=300.0, help="safety stop")
    parser.add_argument("--bound-work-limit", type=int, default=1_000_000,
                        help="point backups per bound run")
    parser.add_argument("--bound-time-limit", type=float, default=300.0, help="safety stop")
    parser.add_argument("--memory-limit", default="3G")
    args = parser.parse_args(argv)
    from decpomdp.budget import parse_memory

    memory = parse_memory(args.memory_limit)
    names = args.problems or [n for n in decpomdp.available() if n not in SKIP]
    optima = known_optima()
    print(f"MBDP ({args.max_trees} trees, work limit {args.mbdp_work_limit}) and the centralized "
          f"POMDP bound ({args.bound_work_limit} point backups, 1% target) per case; a budget "
          f"that stopped a run is named beside it; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f} at start\n")
    print("| problem | H | gamma | MBDP value | s | POMDP bound [lower, upper] | 1% | s "
          "| MMDP | exact optimum |")
    print("|---|---:|---:|---:|---:|---:|:-:|---:|---:|---:|")
    for name in names:
        model = decpomdp.load(name).flatten()
        for gamma in args.discounts:
            for H in args.horizons:
                start = time.perf_counter()
                try:
                    plan = mbdp(model, H, discount=gamma, max_trees=args.max_trees, seed=0,
                                work_limit=args.mbdp_work_limit,
                                time_limit=args.mbdp_time_limit, memory_limit=memory)
                    mb = f"{plan.value:.4f}" + (f" ({plan.budget})" if plan.budget else "")
                except decpomdp.DecPOMDPError as error:
                    mb = f"n/a ({type(error).__name__})"
                t_mb = time.perf_counter() - start
                start = time.perf_counter()
                try:
                    bound = pomdp_bound(model, H, discount=gamma,
                                        work_limit=args.bound_work_limit,
                                        time_limit=args.bound_time_limit,
                                        memory_limit=memory, seed=0)
                    br = f"[{bound.value:.4f}, {bound.upper:.4f}]" + (
                        f" ({bound.budget})" if bound.budget else "")
                    ok = "yes" if bound.extra.converged else "no"
                except decpomdp.DecPOMDPError as error:
                    br, ok = f"n/a ({type(error).__name__})", "-"
                t_b = time.perf_counter() - start
                mmdp = solve_mmdp_finite(model, H, gamma).value
                exact = optima.get((name, round(gamma, 6), H))
                print(f"| {name} | {H} | {gamma:g} | {mb} | {t_mb:.1f} | {br} | {ok} | "
                      f"{t_b:.1f} | {mmdp:.4f} | {'—' if exact is None else f'{exact:.6f}'} |",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
