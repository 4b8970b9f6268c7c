"""Reach of the planners: exact values, wall time and peak memory per problem and horizon.

Run: ``.venv/bin/python benchmarks/bench_planners.py [--time-limit 30] [--horizons 2 3 4 5]``,
or ``--reach`` for the cases of the reach table in docs/planners.md (broadcastChannel 20,
50, 100; GridSmall 7, 8; Dec-Tiger 7, 8; recycling 10, 20; default heuristic, 600 s each,
one after another). Prints one row per (problem, horizon): the exact planner's value
(undiscounted unless ``--discount``), whether it is proven optimal (else the best value,
the remaining upper bound and the budget that ended it), the wall time beside the time
limit, the peak resident memory of the child process that ran the case
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``, read by the child when done) and the
largest BG (types per agent) and policy graph (nodes per agent). Then the
infinite-horizon controllers on ``paper-grid`` and ``dectiger`` at discount 0.95.
"""

from __future__ import annotations

import os

# OpenBLAS threads spin on a shared machine and slow the planners' small BLAS calls
# (the planners also switch to one thread per call; this covers everything else)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import multiprocessing as mp  # noqa: E402
import resource  # noqa: E402
import shlex  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp._provenance import MeasuredRun  # noqa: E402
from decpomdp.budget import parse_memory  # noqa: E402
from decpomdp.planning import gmaa_ice, solve_mmdp_finite  # noqa: E402
from decpomdp.planning.controllers.planner import controllers  # noqa: E402

#: Syntax-only or not flat-loadable in reasonable memory / time for a sweep.
SKIP = {"example"}

#: The reach table's cases and the optimal values published at masplan.org/optimal_values
#: (None: not found there; recycling's long horizons are not listed).
REACH = [
    ("broadcastChannel", 20, 18.313228),
    ("broadcastChannel", 50, 45.501604),
    ("broadcastChannel", 100, 90.760423),
    ("GridSmall", 7, 4.4657),
    ("GridSmall", 8, 5.2319),
    ("dectiger", 7, 9.9935),
    ("dectiger", 8, 12.217),
    ("recycling", 10, None),
    ("recycling", 20, None),
]


def _exact(name: str, horizon: int, discount: float | None, limit: float, memory: int,
           queue) -> None:
    try:
        model = decpomdp.load(name).flatten()
        gamma = 1.0 if discount is None else discount
        result = gmaa_ice(model, horizon, discount=gamma, time_limit=limit, memory_limit=memory)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        queue.put(("ok", result.value, result.upper, result.optimal, result.budget,
                   result.stats["max_types"], result.stats["policy_nodes"], peak))
    except Exception as error:  # noqa: BLE001 - report and keep sweeping
        queue.put(("error", f"{type(error).__name__}: {error}"))


HEADER = (f"{'problem':<26} {'H':>3}  {'value':>12}  {'bound':>13}  {'opt':>5}  {'budget':>6}  "
          f"{'seconds':>8}  {'limit':>6}  {'peak MiB':>8}  types / policy nodes")


def exact_row(name: str, horizon: int, discount: float | None, limit: float,
              memory: int) -> tuple[str, bool, dict]:
    """One table row, whether the case was solved and the row as data (the record's); the
    run happens in a child process (killed only if it overran its time limit by 10% plus
    30 s, which the budgets prevent)."""
    queue: mp.Queue = mp.Queue()
    proc = mp.Process(target=_exact, args=(name, horizon, discount, limit, memory, queue))
    start = time.perf_counter()
    proc.start()
    out = None
    while proc.is_alive() and time.perf_counter() - start < 1.1 * limit + 30:
        try:
            out = queue.get(timeout=1.0)
            break
        except Exception:  # noqa: BLE001 - queue.Empty: keep waiting
            continue
    seconds = time.perf_counter() - start
    proc.join(5)
    if proc.is_alive():
        proc.kill()
        proc.join()
    if out is None and not queue.empty():
        out = queue.get()
    data: dict = {"problem": name, "horizon": horizon, "seconds": round(seconds, 2),
                  "time_limit": limit}
    if out is None:
        return (f"{name:<26} {horizon:>3}  {'killed':>12}  {'':>13}  {'':>5}  {'':>6}  "
                f"{seconds:8.2f}  {limit:6g}"), False, {**data, "status": "killed"}
    if out[0] == "error":
        return (f"{name:<26} {horizon:>3}  {out[1][:70]}", False,
                {**data, "status": "error", "error": out[1]})
    _, value, upper, optimal, budget, types, nodes, peak = out
    data.update(status="ok", value=float(value), upper=float(upper), optimal=bool(optimal),
                budget=budget, max_types=list(types), policy_nodes=list(nodes),
                peak_mib=round(peak / 2**20, 1))
    bound = "" if optimal else f"<= {upper:.6g}"
    row = (f"{name:<26} {horizon:>3}  {value:12.6f}  {bound:>13}  {str(optimal):>5}  "
           f"{budget or '':>6}  {seconds:8.2f}  {limit:6g}  {peak / 2**20:8.0f}  {types} / {nodes}")
    return row, bool(optimal), data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=None,
                        help="seconds per case (default 30; 600 with --reach)")
    parser.add_argument("--memory-limit", default="3G",
                        help="memory budget per case, e.g. 3G (default 3G)")
    parser.add_argument("--horizons", type=int, nargs="+", default=[2, 3, 4, 5])
    parser.add_argument("--discount", type=float, default=None, help="default 1 (undiscounted)")
    parser.add_argument("--problems", nargs="+", default=None)
    parser.add_argument("--reach", action="store_true",
                        help="the reach table's cases (with --problems: only those problems)")
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="with --reach: write the record (rows, command, provenance) here "
                        "(docs/data/bench/planners_reach.json is that record)")
    parser.add_argument("--no-controllers", action="store_true")
    parser.add_argument("--controller-sizes", type=int, nargs="+", default=[2, 3, 4])
    parser.add_argument("--controller-restarts", type=int, default=9)
    parser.add_argument("--controller-work-limit", type=int, default=None,
                        help="evaluations per size (default: none; restarts and iterations "
                        "bound the search, so its numbers are reproducible)")
    parser.add_argument("--controller-time-limit", type=float, default=60.0,
                        help="safety stop, seconds per size (a row it stops says 'time')")
    args = parser.parse_args()
    memory = parse_memory(args.memory_limit)
    if args.json and not args.reach:
        parser.error("--json writes the reach table's record: give --reach with it")
    command = shlex.join([".venv/bin/python", "benchmarks/bench_planners.py", *sys.argv[1:]])
    measured = MeasuredRun(command)  # the checkout, the clock and the load as it starts
    if args.reach:
        limit = 600.0 if args.time_limit is None else args.time_limit
        print(f"exact planner (GMAA*-ICE, default heuristic), reach cases, time limit {limit:g} s, "
              f"memory limit {args.memory_limit} per case; published: masplan.org")
        print(HEADER + "  published")
        rows = []
        for name, horizon, published in REACH:
            if args.problems and name not in args.problems:
                continue
            row, _, data = exact_row(name, horizon, args.discount, limit, memory)
            print(row + ("  " + (str(published) if published is not None else "to confirm")),
                  flush=True)
            rows.append({**data, "published": published})
        if args.json:
            measured.write(args.json, measured.record(
                what="the exact planner (GMAA*-ICE, default heuristic) on the reach table's "
                     "cases, each in a child process (benchmarks/bench_planners.py --reach)",
                discount=1.0 if args.discount is None else args.discount,
                memory_limit=args.memory_limit, rows=rows))
            print(f"wrote {args.json}")
        return
    limit = 30.0 if args.time_limit is None else args.time_limit
    names = args.problems or [p for p in decpomdp.available() if p not in SKIP]
    print(f"exact planner (GMAA*-ICE), time limit {limit:g} s, memory limit "
          f"{args.memory_limit} per case")
    print(HEADER)
    for name in names:
        for horizon in args.horizons:
            row, solved, _ = exact_row(name, horizon, args.discount, limit, memory)
            print(row, flush=True)
            if not solved:
                break  # longer horizons will not do better
    if args.no_controllers:
        return
    print("\nfinite-state controllers, discount 0.95 (value: infinite horizon; score50: 50 steps)")
    print(f"{'problem':<12} {'N':>2}  {'value':>9}  {'score50':>9}  {'MMDP50':>8}  {'work':>7}  "
          f"{'budget':>6}  {'seconds':>8}  {'limit':>6}  {'peak MiB':>8}  "
          "(work: evaluations; peak: this process so far)")
    for name in ("paper-grid", "dectiger"):
        model = decpomdp.load(name).flatten()
        bound = solve_mmdp_finite(model, 50, 0.95).value
        for n in args.controller_sizes:
            # the planner's value at horizon 50 is the controllers' exact 50-step score
            r = controllers(model, 50, discount=0.95, n_nodes=n, restarts=args.controller_restarts,
                            seed=0, work_limit=args.controller_work_limit,
                            time_limit=args.controller_time_limit, memory_limit=memory)
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            print(f"{name:<12} {n:>2}  {r.settings['infinite_horizon_value']:9.3f}  "
                  f"{r.value:9.3f}  {bound:8.3f}  {r.work:7d}  {r.budget or '':>6}  "
                  f"{r.seconds:8.1f}  {args.controller_time_limit:6g}  {peak:8.0f}", flush=True)


if __name__ == "__main__":
    main()
