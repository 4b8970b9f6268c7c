"""Cost per agent-step of the ctde learner beside the paper's learner, measured side by side.

For each problem, the paper's learner (``decpomdp.learning.learn``, its defaults) and the
two registrations' headline configurations of ctde (docs/ctde.md: the state critic with
windows of 1, and the default, the counterfactual critic with windows of 2) learn the same
number of trials and steps
on the compiled engine, one thread, interleaved run by run; the table gives the median
nanoseconds per agent-step of ``repeats`` runs and each one's ratio to the paper's
learner. Compilation is excluded (one warm-up run each).

Run::

    .venv/bin/python benchmarks/bench_ctde.py                        # print the table
    .venv/bin/python benchmarks/bench_ctde.py --json docs/data/ctde/bench.json
"""

from __future__ import annotations

import argparse
import json
import os

import numba
import numpy as np

import decpomdp
from decpomdp._atomic import atomic_write_text
from decpomdp._provenance import provenance
from decpomdp.learning import LearnerConfig, learn
from decpomdp.learning.ctde import CtdeConfig, learn_ctde

ROWS = {
    "paper": None,
    "ctde, first registration's headline": CtdeConfig(window=1, alpha=0.05, beta=0.05,
                                                      discount=0.95, critic="state",
                                                      reward_scale="none"),
    "ctde, second registration's headline (the default)": CtdeConfig(discount=0.95),
}


def seconds(model, config, trials: int, steps: int) -> float:
    if config is None:
        return learn(model, LearnerConfig(discount=0.95), steps=steps, trials=trials).seconds
    return learn_ctde(model, config, steps=steps, trials=trials, keep_limit=0).seconds


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--problems", default="dectiger,paper-grid")
    p.add_argument("--trials", type=int, default=200)
    p.add_argument("--steps", type=int, default=10_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", default=None, help="write the table's data here")
    args = p.parse_args(argv)
    numba.set_num_threads(1)
    out = []
    for name in args.problems.split(","):
        model = decpomdp.load(name)
        for config in ROWS.values():  # compile, warm
            seconds(model, config, 2, 100)
        times: dict[str, list[float]] = {row: [] for row in ROWS}
        for _ in range(args.repeats):
            for row, config in ROWS.items():
                times[row].append(seconds(model, config, args.trials, args.steps))
        agent_steps = args.trials * args.steps * model.n_agents
        base = float(np.median(times["paper"]))
        for row, values in times.items():
            med = float(np.median(values))
            out.append({"problem": name, "learner": row, "ns_per_agent_step":
                        round(med / agent_steps * 1e9, 1), "vs_paper": round(med / base, 3),
                        "seconds": [round(v, 3) for v in values]})
    print(f"{args.trials} trials x {args.steps} steps, one thread, median of {args.repeats} "
          f"(load average before: {os.getloadavg()[0]:.2f})")
    print("| problem | learner | ns per agent-step | vs the paper's learner |")
    print("|---|---|---:|---:|")
    for r in out:
        print(f"| {r['problem']} | {r['learner']} | {r['ns_per_agent_step']} | "
              f"{r['vs_paper']} |")
    if args.json:
        record = {"provenance": provenance("python benchmarks/bench_ctde.py --json "
                                           + args.json),
                  "trials": args.trials, "steps": args.steps, "repeats": args.repeats,
                  "threads": 1, "load_average_after": round(os.getloadavg()[0], 2),
                  "rows": out}
        atomic_write_text(args.json, json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
