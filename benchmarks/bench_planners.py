"""Reach of the planners: exact values and times per bundled problem and horizon, and controllers.

Run: ``.venv/bin/python benchmarks/bench_planners.py [--time-limit 30] [--horizons 2 3 4 5]``.
Prints one row per (problem, horizon): the exact planner's value (undiscounted unless
``--discount``), whether it is proven optimal within the time limit (else the best
value and the remaining upper bound), the seconds taken and the largest BG (types
per agent). Then the infinite-horizon controllers on ``paper-grid`` and ``dectiger`` at
discount 0.95: value, exact 50-step score, and the MMDP 50-step bound.
"""

from __future__ import annotations

import os

# OpenBLAS threads spin on a shared machine and slow the planners' small BLAS calls
# (the planners also switch to one thread per call; this covers everything else)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import multiprocessing as mp  # noqa: E402
import time  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp.planning import gmaa_ice, optimize_controllers, solve_mmdp_finite  # noqa: E402

#: Syntax-only or not flat-loadable in reasonable memory / time for a sweep.
SKIP = {"example"}


def _exact(name: str, horizon: int, discount: float | None, limit: float, queue) -> None:
    try:
        model = decpomdp.load(name).flatten()
        gamma = 1.0 if discount is None else discount
        result = gmaa_ice(model, horizon, gamma, time_limit=limit)
        queue.put(("ok", result.value, result.upper_bound, result.optimal, result.seconds,
                   result.stats["max_types"]))
    except Exception as error:  # noqa: BLE001 - report and keep sweeping
        queue.put(("error", f"{type(error).__name__}: {error}"))


def exact_row(name: str, horizon: int, discount: float | None, limit: float) -> str:
    """One table row; the run happens in a child process killed at twice the limit
    (a single heuristic or BG computation is not interruptible)."""
    queue: mp.Queue = mp.Queue()
    proc = mp.Process(target=_exact, args=(name, horizon, discount, limit, queue))
    start = time.perf_counter()
    proc.start()
    proc.join(2 * limit + 10)
    if proc.is_alive():
        proc.kill()
        proc.join()
        seconds = time.perf_counter() - start
        return f"{name:<28} {horizon:>2}  {'killed':>12}  {'':>12}  {'':>5}  {seconds:8.2f}"
    out = queue.get() if not queue.empty() else ("error", "no result")
    if out[0] == "error":
        return f"{name:<28} {horizon:>2}  {out[1][:60]}"
    _, value, upper, optimal, seconds, types = out
    bound = "" if optimal else f"<= {upper:.6g}"
    return (f"{name:<28} {horizon:>2}  {value:12.6f}  {bound:>12}  {str(optimal):>5}  "
            f"{seconds:8.2f}  {types}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=30.0)
    parser.add_argument("--horizons", type=int, nargs="+", default=[2, 3, 4, 5])
    parser.add_argument("--discount", type=float, default=None, help="default 1 (undiscounted)")
    parser.add_argument("--problems", nargs="+", default=None)
    parser.add_argument("--no-controllers", action="store_true")
    parser.add_argument("--controller-sizes", type=int, nargs="+", default=[2, 3, 4])
    parser.add_argument("--controller-restarts", type=int, default=9)
    parser.add_argument("--controller-time-limit", type=float, default=60.0)
    args = parser.parse_args()
    names = args.problems or [p for p in decpomdp.available() if p not in SKIP]
    print(f"exact planner (GMAA*-ICE), time limit {args.time_limit:g} s per case")
    print(f"{'problem':<28} {'H':>2}  {'value':>12}  {'bound':>12}  {'opt':>5}  "
          f"{'seconds':>8}  types")
    for name in names:
        for horizon in args.horizons:
            row = exact_row(name, horizon, args.discount, args.time_limit)
            print(row, flush=True)
            if "True" not in row:
                break  # longer horizons will not do better
    if args.no_controllers:
        return
    print("\nfinite-state controllers, discount 0.95 (value: infinite horizon; score50: 50 steps)")
    print(f"{'problem':<12} {'N':>2}  {'value':>9}  {'score50':>9}  {'MMDP50':>8}  {'seconds':>8}")
    for name in ("paper-grid", "dectiger"):
        model = decpomdp.load(name).flatten()
        bound = solve_mmdp_finite(model, 50, 0.95).value
        for n in args.controller_sizes:
            r = optimize_controllers(model, n, discount=0.95, restarts=args.controller_restarts,
                                     seed=0, time_limit=args.controller_time_limit)
            print(f"{name:<12} {n:>2}  {r.value:9.3f}  {r.score(50):9.3f}  {bound:8.3f}  "
                  f"{r.seconds:8.1f}", flush=True)


if __name__ == "__main__":
    main()
