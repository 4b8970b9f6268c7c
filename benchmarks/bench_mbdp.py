"""MBDP / IMBDP: exact value and wall time per problem, horizon, discount and ``max_trees``.

Run: ``.venv/bin/python benchmarks/bench_mbdp.py`` (the targets: ``dectiger`` and
``paper-grid`` at horizon 50, gamma 0.95, for a few ``max_trees``), or choose the cases:
``--problems dectiger GridSmall --horizons 10 50 --discounts 1 0.95 --max-trees 3 5
[--imbdp-observations 2] [--passes 3] [--improve-rounds 4] [--plain] [--work-limit N]
[--time-limit 120] [--seed 0] [--monte-carlo N [--monte-carlo-seed 1]] [--json PATH]``.

Prints one row per case: problem, horizon, discount, max_trees, IMBDP's M (``-``: all),
passes, best-response rounds run (``BR``), the exact value of the returned policy
(:func:`decpomdp.planning.mbdp.planner.evaluate_mbdp`), the belief backups spent (the work unit),
the budget that cut it short (``-``: none) and the wall-clock seconds. With
``--monte-carlo N`` it also simulates each policy N times through
:func:`decpomdp.evaluation.evaluate` (mean ± standard error; seed ``--monte-carlo-seed``).
``--plain`` is the paper's MBDP: one pass, no best-response sweeps, joint beliefs only
(``own_belief_probability=0``) and no distinct-tree rule (``distinct=False``).

``--json PATH`` writes the record: the rows, the command, the provenance
(``decpomdp._provenance``, taken as the run starts), the load average before and after and
the seconds of the whole run (docs/data/bench/mbdp_*.json are such records;
scripts/bench_pages.py renders docs/mbdp.md's timings from them).
"""

from __future__ import annotations

import os

# OpenBLAS threads spin on a shared machine and slow the small matrix products
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import shlex  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp._provenance import MeasuredRun  # noqa: E402
from decpomdp.evaluation import evaluate  # noqa: E402
from decpomdp.planning.mbdp.planner import mbdp  # noqa: E402
from decpomdp.statistics import Summary  # noqa: E402

#: The targets (gamma 0.95, horizon 50): the counting controllers' 10.874 on Dec-Tiger,
#: the hand-written belief-threshold policy's 28 on the grid.
TARGETS = {"dectiger": 10.874, "paper-grid": 28.0}
#: The paper's MBDP (``--plain``): the options this implementation adds, switched off.
PLAIN = {"passes": 1, "improve_rounds": 0, "own_belief_probability": 0.0, "distinct": False}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=["dectiger", "paper-grid"])
    parser.add_argument("--horizons", nargs="+", type=int, default=[50])
    parser.add_argument("--discounts", nargs="+", type=float, default=[0.95])
    parser.add_argument("--max-trees", nargs="+", type=int, default=[3, 5, 8])
    parser.add_argument("--imbdp-observations", type=int, default=None)
    parser.add_argument("--passes", type=int, default=None)
    parser.add_argument("--improve-rounds", type=int, default=None)
    parser.add_argument("--plain", action="store_true",
                        help="the paper's MBDP: " + ", ".join(f"{k}={v}" for k, v in PLAIN.items()))
    parser.add_argument("--work-limit", type=int, default=None, metavar="BACKUPS")
    parser.add_argument("--time-limit", type=float, default=120.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--monte-carlo", type=int, default=0, metavar="N")
    parser.add_argument("--monte-carlo-seed", type=int, default=1, metavar="SEED")
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="write the record (rows, command, provenance) here")
    args = parser.parse_args(argv)
    if args.plain and (args.passes is not None or args.improve_rounds is not None):
        parser.error("--plain sets --passes and --improve-rounds")
    command = shlex.join([".venv/bin/python", "benchmarks/bench_mbdp.py",
                          *(sys.argv[1:] if argv is None else argv)])
    measured = MeasuredRun(command)  # the checkout, the clock and the load as it starts
    kwargs = dict(PLAIN) if args.plain else {}
    if args.passes is not None:
        kwargs["passes"] = args.passes
    if args.improve_rounds is not None:
        kwargs["improve_rounds"] = args.improve_rounds

    head = (
        f"{'problem':<18}{'H':>4}{'discount':>9}{'max_trees':>10}{'M':>4}{'passes':>7}{'BR':>4}"
        f"{'value':>12}{'target':>9}{'work':>8}{'budget':>8}{'seconds':>9}"
    )
    print(head)
    rows = []
    for name in args.problems:
        model = decpomdp.load(name)
        for gamma in args.discounts:
            for horizon in args.horizons:
                for K in args.max_trees:
                    started = time.perf_counter()
                    result = mbdp(
                        model,
                        horizon,
                        discount=gamma,
                        max_trees=K,
                        max_observations=args.imbdp_observations,
                        seed=args.seed,
                        work_limit=args.work_limit,
                        time_limit=args.time_limit,
                        **kwargs,
                    )
                    seconds = time.perf_counter() - started
                    target = TARGETS.get(name) if (horizon, gamma) == (50, 0.95) else None
                    M = "-" if args.imbdp_observations is None else args.imbdp_observations
                    passes = len(result.stats["pass_values"])
                    row = (
                        f"{name:<18}{horizon:>4}{gamma:>9g}{K:>10}{M:>4}"
                        f"{passes:>7}{result.stats['improve_rounds']:>4}"
                        f"{result.value:>12.4f}"
                        f"{'-' if target is None else f'{target:g}':>9}"
                        f"{result.work:>8}{result.budget or '-':>8}{seconds:>9.2f}"
                    )
                    record = {"problem": name, "horizon": horizon, "discount": gamma,
                              "max_trees": K, "max_observations": args.imbdp_observations,
                              "passes": passes, "improve_rounds": result.stats["improve_rounds"],
                              "value": result.value, "target": target, "work": result.work,
                              "budget": result.budget, "seconds": round(seconds, 3),
                              "monte_carlo": None}
                    if args.monte_carlo:
                        t = time.perf_counter()
                        scores = evaluate(model, result.policy, test_steps=horizon,
                                          episodes=args.monte_carlo, discount=gamma,
                                          seed=args.monte_carlo_seed)
                        mc = Summary.of(scores)
                        row += f"   MC {mc}"
                        record["monte_carlo"] = {
                            "episodes": args.monte_carlo, "seed": args.monte_carlo_seed,
                            "mean": mc.mean, "stderr": mc.stderr,
                            "seconds": round(time.perf_counter() - t, 3)}
                    rows.append(record)
                    print(row, flush=True)

    if args.json:
        record = measured.record(**{
            "what": "MBDP's exact value and wall time per case (benchmarks/bench_mbdp.py)",
            "options": {"seed": args.seed, "time_limit": args.time_limit,
                        "work_limit": args.work_limit, "plain": args.plain, **kwargs},
            "rows": rows,
        })
        measured.write(args.json, record)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
