"""Locality of interaction at scale (issue 12): the factored learner on robot-grid, n = 2 .. 32.

Two parts, each printing a Markdown table:

- speed (default): agent-steps per second and peak memory of the compiled factored learner
  for ``n = 2, 4, 8, 16, 32`` side by side, each ``n`` in its own process (so that its peak
  resident memory is its own), and the joint learner (SPEC 4) for the ``n`` where its flat
  model fits (2 robots; 3 robots' flat model is already 0.5 GB, 4 robots' 10^10 entries);
- ``--scores``: the 50-step discounted test score (SPEC 6, one test run per trial) against
  ``n`` for the learner and its baselines on the same seeds: the factored learner (shared
  team reward, the paper's; and each robot's own reward share, beyond the paper), the
  same without interaction terms (independent learners), the untrained initialisation,
  uniform random policies, and the sum of the robots' single-agent optima (an upper
  bound); writes ``docs/figures/locality.png``.

The machine may be shared: the load average is printed with every run, and wall times are
noisy; ratios come from one run. The CPU time per agent-step (both threads, the fastest
run) is less sensitive to other work on the machine than the wall time.

Run::

    .venv/bin/python benchmarks/bench_locality.py                        # speed, ~4 min
    .venv/bin/python benchmarks/bench_locality.py --scores --trials 32 --steps 5000
    .venv/bin/python benchmarks/bench_locality.py --scores --agents 8 --trials 64 --steps 20000
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def peak_mb() -> float:
    """Peak resident memory of this process in MB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def one_speed(n: int, trials: int, steps: int, learner: str, repeat: int = 1) -> dict:
    """Learn ``repeat`` times after a warm-up (that compiles or loads the cache); keep the
    fastest run (the machine is shared: the others were slowed by other work)."""
    import decpomdp
    from decpomdp.learning.factored import FactoredConfig, learn_factored

    model = decpomdp.load("robot-grid", agents=n)
    if learner == "joint":
        from decpomdp.learning import LearnerConfig, learn

        ti = model.ti()
        learn(ti, LearnerConfig(), steps=5, trials=2)
        runs, cpus = [], []
        for _ in range(repeat):
            cpu = time.process_time()
            runs.append(learn(ti, LearnerConfig(), steps=steps, trials=trials, seed=0).seconds)
            cpus.append(time.process_time() - cpu)
        params = ti.n_states * ti.n_joint_actions
    else:
        learn_factored(model, FactoredConfig(), steps=5, trials=2)
        runs, cpus = [], []
        for _ in range(repeat):
            cpu = time.process_time()
            result = learn_factored(model, FactoredConfig(), steps=steps, trials=trials, seed=0)
            cpus.append(time.process_time() - cpu - result.test_seconds)
            runs.append(result.seconds)
        params = result.theta_loc[0, 0].size + result.theta_pair[0, 0].size
    seconds = min(runs)
    rate = n * trials * steps / seconds
    return {"n": n, "learner": learner, "trials": trials, "steps": steps, "seconds": seconds,
            "runs": runs, "agent_steps_per_s": rate, "us_per_agent_step": 1e6 / rate,
            "cpu_us_per_agent_step": 1e6 * min(cpus) / (n * trials * steps),
            "peak_mb": peak_mb(), "params_per_agent": int(params)}


def speed(args: argparse.Namespace) -> int:
    load0 = os.getloadavg()[0]
    rows = []
    runs = [(n, "factored") for n in args.agents] + [(2, "joint")]
    for n, learner in runs:
        cmd = [sys.executable, __file__, "--one", str(n), "--learner", learner,
               "--trials", str(args.trials), "--steps", str(args.steps),
               "--repeat", str(args.repeat)]
        out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        if out.returncode != 0:
            rows.append({"n": n, "learner": learner, "error": out.stderr.strip().splitlines()[-1]})
            continue
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    base = next(r for r in rows if r["learner"] == "factored" and "error" not in r)
    print(f"factored learner on robot-grid:agents=n, {args.trials} trials x {args.steps} steps, "
          f"compiled engine, fastest of {args.repeat} runs per row, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f} at the end ({load0:.1f} at the start)\n")
    print("| learner | n | parameters per agent | agent-steps/s | µs per agent-step "
          "| × n=2 | CPU µs per agent-step | × n=2 | peak memory |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        if "error" in r:
            print(f"| {r['learner']} | {r['n']} | | failed: {r['error']} | | | | | |")
            continue
        ratio = r["us_per_agent_step"] / base["us_per_agent_step"]
        cpu_ratio = r["cpu_us_per_agent_step"] / base["cpu_us_per_agent_step"]
        print(f"| {r['learner']} | {r['n']} | {r['params_per_agent']:,} | "
              f"{r['agent_steps_per_s']:,.0f} | {r['us_per_agent_step']:.2f} | "
              f"{ratio:.2f} | {r['cpu_us_per_agent_step']:.2f} | {cpu_ratio:.2f} | "
              f"{r['peak_mb']:.0f} MB |")
    return 0


def scores(args: argparse.Namespace) -> int:
    import decpomdp
    from decpomdp.evaluation.statistics import Summary
    from decpomdp.learning.factored import FactoredConfig, learn_factored, upper_bound

    variants = {
        "factored, shared reward (paper)": (FactoredConfig(), args.steps),
        "factored, own reward share": (FactoredConfig(reward_signal="own"), args.steps),
        "independent, own reward share": (
            FactoredConfig(reward_signal="own", interactions=False), args.steps),
        "independent, shared reward": (FactoredConfig(interactions=False), args.steps),
        "untrained initialisation": (FactoredConfig(), 0),
        "uniform random": (FactoredConfig(init="zero"), 0),
    }
    if args.skip:
        variants = {k: v for k, v in variants.items() if not any(s in k for s in args.skip)}
    table: dict[str, dict[int, Summary]] = {k: {} for k in variants}
    bounds, seconds = {}, {}
    start = time.perf_counter()
    for n in args.agents:
        model = decpomdp.load("robot-grid", agents=n)
        bounds[n] = upper_bound(model)
        for label, (config, steps) in variants.items():
            t = time.perf_counter()
            result = learn_factored(model, config, steps=steps, trials=args.trials,
                                    seed=args.seed)
            table[label][n] = Summary.of(result.scores)
            seconds[(label, n)] = time.perf_counter() - t
            print(f"  n={n} {label}: {table[label][n]} ({seconds[(label, n)]:.0f} s)",
                  file=sys.stderr, flush=True)
    print(f"robot-grid:agents=n, 50-step discounted test score (gamma 0.95), mean ± s.e. "
          f"[95% CI] over {args.trials} trials of {args.steps} learning steps, seed "
          f"{args.seed}; {time.perf_counter() - start:.0f} s in all, load average "
          f"{os.getloadavg()[0]:.1f}\n")
    print("| | " + " | ".join(f"n = {n}" for n in args.agents) + " |")
    print("|---|" + "---:|" * len(args.agents))
    for label, row in table.items():
        cells = [f"{s.mean:.1f} ± {s.stderr:.1f} [{s.ci95[0]:.1f}, {s.ci95[1]:.1f}]"
                 for s in (row[n] for n in args.agents)]
        print(f"| {label} | " + " | ".join(cells) + " |")
    print("| upper bound: Σ single-agent optima | "
          + " | ".join(f"{bounds[n]:.1f}" for n in args.agents) + " |")
    if args.figure:
        figure(args, table, bounds)
    return 0


def figure(args, table, bounds) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = np.array(args.agents)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, row in table.items():
        mean = np.array([row[n].mean for n in ns]) / ns
        half = np.array([row[n].ci95[1] - row[n].mean for n in ns]) / ns
        ax.errorbar(ns, mean, yerr=half, marker="o", capsize=3, label=label)
    ax.plot(ns, np.array([bounds[n] for n in ns]) / ns, "k--", label="upper bound")
    ax.set_xscale("log", base=2)
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.set_xlabel("robots n")
    ax.set_ylabel("50-step discounted score per robot")
    ax.set_title(f"robot-grid: {args.trials} trials x {args.steps} steps (95% CI)")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    out = ROOT / args.figure
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    print(f"\nfigure: {args.figure}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", type=int, nargs="+", default=None)
    parser.add_argument("--trials", type=int, default=16)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3, help="speed: timed runs per row")
    parser.add_argument("--scores", action="store_true", help="the score table and figure")
    parser.add_argument("--figure", default="docs/figures/locality.png")
    parser.add_argument("--skip", nargs="*", default=[], help="score rows to leave out")
    parser.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--learner", default="factored", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one is not None:
        print(json.dumps(one_speed(args.one, args.trials, args.steps, args.learner,
                                   args.repeat)))
        return 0
    if args.scores:
        args.agents = args.agents or [2, 4, 8, 16]
        return scores(args)
    args.agents = args.agents or [2, 4, 8, 16, 32]
    return speed(args)


if __name__ == "__main__":
    raise SystemExit(main())
