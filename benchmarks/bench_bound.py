"""The centralized POMDP bound on the paper's criterion: bracket, gap, time and points per problem.

Run: ``.venv/bin/python benchmarks/bench_bound.py [--problems paper-grid dectiger]
[--horizon 50] [--discount 0.95] [--gap 0.01] [--work-limit N] [--time-limit 300] [--seed 0]
[--json PATH]``.
Prints one row per problem: the lower bound (the exact value of a centralized
policy), the upper bound (on every policy, decentralized ones included), the gap
``(upper - lower) / |upper|`` in percent, the wall time, the work spent (point
backups, deterministic: with ``--work-limit`` the bracket is the same on every
machine), the number of upper-bound belief points, and whether the gap target was
reached (or which budget stopped the run); then the finite-horizon MMDP value beside
it (the fully observable bound the POMDP bound tightens) and the machine's load
average, since the machine may be shared and wall times are noisy.

``--json PATH`` writes the record: the rows, the command, the provenance
(``decpomdp._provenance``, taken as the run starts), the load average before and after and
the seconds of the whole run, the warm-up included (docs/data/bench/bound.json is such a
record; scripts/bench_pages.py renders docs/results.md's Dec-Tiger figure from it).
"""

from __future__ import annotations

import os

# OpenBLAS threads spin on a shared machine (the planner also switches to one thread).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import shlex  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp._provenance import MeasuredRun  # noqa: E402
from decpomdp.planning import solve_mmdp_finite  # noqa: E402
from decpomdp.planning.relaxations.pomdp import pomdp_bound  # noqa: E402


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover - non-POSIX
        return "n/a"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=["paper-grid", "dectiger"])
    parser.add_argument("--horizon", type=int, default=50)
    parser.add_argument("--discount", type=float, default=0.95)
    parser.add_argument("--gap", type=float, default=0.01)
    parser.add_argument("--work-limit", type=int, default=None,
                        help="point backups (deterministic; default: none)")
    parser.add_argument("--time-limit", type=float, default=300.0,
                        help="seconds, a safety stop (0: none)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="write the record (rows, command, provenance) here")
    args = parser.parse_args(argv)
    command = shlex.join([".venv/bin/python", "benchmarks/bench_bound.py",
                          *(sys.argv[1:] if argv is None else argv)])
    measured = MeasuredRun(command)  # the checkout, the clock and the load as it starts
    # warm the compiled sawtooth kernel so that its first compile is not timed
    pomdp_bound(decpomdp.load("dectiger"), 2, discount=1.0, gap=0.0)
    print(f"load average before: {_load()}")
    header = (
        f"{'problem':<12} {'H':>3} {'gamma':>5} {'lower':>11} {'upper':>11} {'gap %':>7} "
        f"{'seconds':>8} {'work':>10} {'points':>7} {'target':>6} {'MMDP':>9}"
    )
    print(header)
    print("-" * len(header))
    rows = []
    for name in args.problems:
        model = decpomdp.load(name).flatten()
        start = time.perf_counter()
        result = pomdp_bound(
            model, args.horizon, discount=args.discount, gap=args.gap,
            work_limit=args.work_limit, time_limit=args.time_limit or None, seed=args.seed,
        )
        seconds = time.perf_counter() - start
        mmdp = solve_mmdp_finite(model, args.horizon, args.discount).value
        print(
            f"{name:<12} {args.horizon:>3} {args.discount:>5g} {result.value:>11.4f} "
            f"{result.upper:>11.4f} {100 * result.gap:>7.3f} {seconds:>8.1f} "
            f"{result.work:>10} {result.extra.n_points:>7} "
            f"{'met' if result.extra.converged else (result.budget or 'no'):>6} {mmdp:>9.3f}",
            flush=True,
        )
        rows.append({"problem": name, "horizon": args.horizon, "discount": args.discount,
                     "lower": result.value, "upper": result.upper, "gap": result.gap,
                     "seconds": round(seconds, 3), "work": int(result.work),
                     "points": int(result.extra.n_points),
                     "converged": bool(result.extra.converged), "budget": result.budget,
                     "mmdp": float(mmdp)})
    print(f"load average after: {_load()}")
    if args.json:
        record = measured.record(**{
            "what": "the centralized POMDP bound per problem: bracket, gap, time, points "
                    "(benchmarks/bench_bound.py)",
            "options": {"gap": args.gap, "work_limit": args.work_limit,
                        "time_limit": args.time_limit, "seed": args.seed},
            "rows": rows,
        })
        measured.write(args.json, record)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
