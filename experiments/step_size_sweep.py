"""Choose the learner's step-size defaults (beta, alpha_win, alpha_lose) by a small sweep.

SPEC 4: the defaults are chosen once, on seeds disjoint from the evaluation
seeds (the reproduction evaluates on seed 0; this sweep uses seed 1000 and
up), and are the same for every problem. Each cell learns TRIALS trials of
STEPS steps on paper-grid and on dectiger (discount 0.95) with every other
option at its default, tests each trial once for 50 steps (SPEC 6), and
scores the cell by its mean test score normalised per problem to [0, 1]
over the cells ((mean - worst cell) / (best cell - worst cell)); the chosen
setting has the best average normalised score over the two problems.

Run::

    .venv/bin/python experiments/step_size_sweep.py            # ~10 min on 2 cores
    .venv/bin/python experiments/step_size_sweep.py --trials 20 --steps 2000   # a quick look
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import time

import numpy as np

import decpomdp
from decpomdp.evaluation import evaluate
from decpomdp.learning import LearnerConfig, learn

BETAS = (0.01, 0.05, 0.2)
ALPHA_WINS = (0.001, 0.01, 0.1)
RATIOS = (2.0, 4.0)  # alpha_lose / alpha_win
PROBLEMS = ("paper-grid", "dectiger")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=100, help="trials per cell and problem")
    parser.add_argument("--steps", type=int, default=10_000, help="learning steps per trial")
    parser.add_argument("--seed", type=int, default=1000, help="sweep seed (disjoint from 0)")
    parser.add_argument("--json", metavar="FILE", help="also write the table as JSON")
    args = parser.parse_args(argv)

    models = {name: decpomdp.load(name, discount=0.95) for name in PROBLEMS}
    cells = list(itertools.product(BETAS, ALPHA_WINS, RATIOS))
    rows = []
    start = time.perf_counter()
    for c, (beta, aw, ratio) in enumerate(cells):
        cfg = LearnerConfig(beta=beta, alpha_win=aw, alpha_lose=aw * ratio, discount=0.95)
        row = {"beta": beta, "alpha_win": aw, "alpha_lose": aw * ratio}
        for p, (name, model) in enumerate(models.items()):
            # cell c, problem p gets its own block of trial indices of the sweep seed
            first = (c * len(models) + p) * args.trials
            result = learn(model, cfg, steps=args.steps, trials=args.trials, seed=args.seed,
                           first_trial=first)
            scores = evaluate(model, result)[:, 0]
            row[name] = float(scores.mean())
            row[name + "_se"] = float(scores.std(ddof=1) / np.sqrt(len(scores)))
        rows.append(row)
        print(f"[{c + 1}/{len(cells)}] beta={beta:g} alpha_win={aw:g} alpha_lose={aw * ratio:g}: "
              + ", ".join(f"{n} {row[n]:.2f}" for n in PROBLEMS)
              + f"  ({time.perf_counter() - start:.0f} s)", flush=True)
    for name in PROBLEMS:
        values = np.array([r[name] for r in rows])
        spread = values.max() - values.min()
        for r, v in zip(rows, values):
            r[name + "_norm"] = float((v - values.min()) / spread) if spread > 0 else 1.0
    for r in rows:
        r["score"] = float(np.mean([r[n + "_norm"] for n in PROBLEMS]))
    rows.sort(key=lambda r: -r["score"])

    print(f"\nstep-size sweep: {args.trials} trials x {args.steps} steps per cell and problem, "
          f"seed {args.seed}, discount 0.95, {time.perf_counter() - start:.0f} s, "
          f"{os.cpu_count()} cores\n")
    print("| beta | alpha_win | alpha_lose | paper-grid | dectiger | normalised |")
    print("|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['beta']:g} | {r['alpha_win']:g} | {r['alpha_lose']:g} "
              f"| {r['paper-grid']:.2f} ± {r['paper-grid_se']:.2f} "
              f"| {r['dectiger']:.2f} ± {r['dectiger_se']:.2f} | {r['score']:.3f} |")
    best = rows[0]
    print(f"\nchosen: beta={best['beta']:g}, alpha_win={best['alpha_win']:g}, "
          f"alpha_lose={best['alpha_lose']:g}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump({"args": vars(args), "rows": rows}, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
