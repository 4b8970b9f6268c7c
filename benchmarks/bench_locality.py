"""Locality of interaction at scale: the factored learner on robot-grid, n = 2 .. 32.

Three parts, each printing a Markdown table:

- speed (default): agent-steps per second and peak memory of the compiled factored learner
  for ``n = 2, 4, 8, 16, 32`` side by side, each ``n`` in its own process (so that its peak
  resident memory is its own), and the joint learner (SPEC 4) for the ``n`` where its flat
  model fits (2 robots; 3 robots' flat model is already 0.5 GB, 4 robots' 10^10 entries);
- ``--scores``: the 50-step discounted test score (SPEC 6, one test run per trial) against
  ``n`` for the learner and its baselines on the same seeds: the factored learner (shared
  team reward, the paper's; and each robot's own reward share, beyond the paper), the
  same without interaction terms (independent learners), the untrained initialisation,
  uniform random policies, and the sum of the robots' single-agent optima (an upper
  bound); writes ``docs/figures/locality.png``. With ``--joint`` (and n = 2 among the
  ``--agents``), also the joint learner (SPEC 4), learned and untrained, on
  ``robot-grid:agents=2`` on the same seeds;
- ``--sweep``: the factored learner with the shared reward for a grid of critic and actor
  step sizes (``--betas``, ``--alpha-wins``; ``alpha_lose = 2 alpha_win``) beside its
  untrained initialisation.

``--json PATH`` also writes the run as a record (atomically): the rows of the table, the
command line, the provenance (version, commit, dependencies, machine, date), the seconds
the run took and the load average before and after it. docs/locality.md is
scripts/locality_page.py's rendering of the records in ``docs/data/locality/``.

The machine may be shared: the load average is printed with every run, and wall times are
noisy; ratios come from one run. The CPU time per agent-step (both threads, the fastest
run) is less sensitive to other work on the machine than the wall time.

Run::

    .venv/bin/python benchmarks/bench_locality.py                        # speed
    .venv/bin/python benchmarks/bench_locality.py --scores --trials 32 --steps 5000 --joint
    .venv/bin/python benchmarks/bench_locality.py --scores --agents 8 --trials 64 --steps 20000
    .venv/bin/python benchmarks/bench_locality.py --sweep --agents 8 --trials 16 --steps 20000 \
        --seed 1000

(add ``--json docs/data/locality/NAME.json`` to record a run; the page's commands are in
docs/locality.md).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: The speed table's columns, as docs/locality.md shows them.
SPEED_COLUMNS = ("learner", "n", "params_per_agent", "agent_steps_per_s", "us_per_agent_step",
                 "x_n2", "cpu_us_per_agent_step", "cpu_x_n2", "peak_mb")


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


def _one(n: int, learner: str, trials: int, steps: int, repeat: int) -> dict:
    """``one_speed`` in a process of its own (its peak memory is its own)."""
    cmd = [sys.executable, __file__, "--one", str(n), "--learner", learner,
           "--trials", str(trials), "--steps", str(steps), "--repeat", str(repeat)]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0:
        return {"n": n, "learner": learner, "error": out.stderr.strip().splitlines()[-1]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def speed(args: argparse.Namespace) -> dict:
    load0 = os.getloadavg()[0]
    rows = [_one(n, learner, args.trials, args.steps, args.repeat)
            for n, learner in [(n, "factored") for n in args.agents] + [(2, "joint")]]
    base = next(r for r in rows if r["learner"] == "factored" and "error" not in r)
    for r in rows:
        if "error" not in r:
            r["x_n2"] = r["us_per_agent_step"] / base["us_per_agent_step"]
            r["cpu_x_n2"] = r["cpu_us_per_agent_step"] / base["cpu_us_per_agent_step"]
    memory = None
    if args.memory[1]:
        n, trials, steps = args.memory
        memory = _one(n, "factored", trials, steps, 1)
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
        print(f"| {r['learner']} | {r['n']} | {r['params_per_agent']:,} | "
              f"{r['agent_steps_per_s']:,.0f} | {r['us_per_agent_step']:.2f} | "
              f"{r['x_n2']:.2f} | {r['cpu_us_per_agent_step']:.2f} | {r['cpu_x_n2']:.2f} | "
              f"{r['peak_mb']:.0f} MB |")
    if memory is not None:
        print(f"\npeak memory at n = {memory['n']}, {memory['trials']} trials x "
              f"{memory['steps']} steps: {memory.get('peak_mb', float('nan')):.0f} MB")
    return {"trials": args.trials, "steps": args.steps, "repeat": args.repeat,
            "columns": list(SPEED_COLUMNS), "rows": rows, "memory": memory}


def _cell(summary, seconds: float) -> dict:
    return {"mean": summary.mean, "stderr": summary.stderr, "ci95": list(summary.ci95),
            "trials": summary.n, "seconds": seconds}


def _text(cell: dict) -> str:
    return (f"{cell['mean']:.1f} ± {cell['stderr']:.1f} "
            f"[{cell['ci95'][0]:.1f}, {cell['ci95'][1]:.1f}]")


def scores(args: argparse.Namespace) -> dict:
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
    joint = joint_scores(args) if args.joint and 2 in args.agents else None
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
    if joint is not None:
        print("\njoint learner on robot-grid:agents=2 (SPEC 4), the same trials and seed:\n")
        print("| | n = 2 |\n|---|---:|")
        for label, cell in joint.items():
            print(f"| {label} | {_text(cell)} |")
    if args.figure:
        figure(args, table, bounds)
    return {"agents": args.agents, "trials": args.trials, "steps": args.steps,
            "seed": args.seed,
            "rows": {label: {str(n): _cell(row[n], seconds[(label, n)]) for n in args.agents}
                     for label, row in table.items()},
            "upper_bound": {str(n): bounds[n] for n in args.agents},
            "joint": joint, "figure": args.figure or None}


def joint_scores(args: argparse.Namespace) -> dict:
    """The joint learner (SPEC 4) on robot-grid:agents=2, learned and untrained."""
    import decpomdp
    from decpomdp.evaluation.statistics import Summary
    from decpomdp.learning import LearnerConfig, learn

    ti = decpomdp.load("robot-grid", agents=2).ti()
    out = {}
    for label, steps in [("joint learner", args.steps), ("joint, untrained", 0)]:
        t = time.perf_counter()
        result = learn(ti, LearnerConfig(), steps=steps, trials=args.trials, seed=args.seed)
        scores = decpomdp.evaluate(ti, result)[:, 0]  # one test run per trial (SPEC 6)
        out[label] = _cell(Summary.of(scores), time.perf_counter() - t)
        print(f"  n=2 {label}: {_text(out[label])} ({out[label]['seconds']:.0f} s)",
              file=sys.stderr, flush=True)
    return out


def sweep(args: argparse.Namespace) -> dict:
    """The shared-reward factored learner for each (beta, alpha_win), alpha_lose = 2 alpha_win,
    beside its untrained initialisation, on the same seeds."""
    import decpomdp
    from decpomdp.evaluation.statistics import Summary
    from decpomdp.learning.factored import FactoredConfig, learn_factored

    (n,) = args.agents
    model = decpomdp.load("robot-grid", agents=n)
    t = time.perf_counter()
    init = learn_factored(model, FactoredConfig(), steps=0, trials=args.trials, seed=args.seed)
    initial = _cell(Summary.of(init.scores), time.perf_counter() - t)
    rows = []
    for beta in args.betas:
        for alpha in args.alpha_wins:
            config = FactoredConfig(beta=beta, alpha_win=alpha, alpha_lose=2 * alpha)
            t = time.perf_counter()
            result = learn_factored(model, config, steps=args.steps, trials=args.trials,
                                    seed=args.seed)
            rows.append({"beta": beta, "alpha_win": alpha, "alpha_lose": 2 * alpha,
                         **_cell(Summary.of(result.scores), time.perf_counter() - t)})
            print(f"  beta={beta} alpha_win={alpha}: {_text(rows[-1])} "
                  f"({rows[-1]['seconds']:.0f} s)", file=sys.stderr, flush=True)
    print(f"robot-grid:agents={n}, factored learner with the shared reward, {args.trials} "
          f"trials x {args.steps} steps, seed {args.seed}; untrained initialisation "
          f"{_text(initial)}\n")
    print("| beta | alpha_win | alpha_lose | score |\n|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['beta']:g} | {r['alpha_win']:g} | {r['alpha_lose']:g} | {_text(r)} |")
    return {"n": n, "trials": args.trials, "steps": args.steps, "seed": args.seed,
            "reward_signal": "shared", "initialisation": initial, "rows": rows}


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


def command_line(argv: list[str]) -> str:
    """The command as typed from the repository root (the interpreter relative to it)."""
    python = Path(sys.executable)
    python = (os.path.relpath(python, ROOT) if python.is_relative_to(ROOT)
              else "python")
    return shlex.join([python, os.path.relpath(__file__, ROOT), *argv])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", type=int, nargs="+", default=None)
    parser.add_argument("--trials", type=int, default=16)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3, help="speed: timed runs per row")
    parser.add_argument("--memory", type=int, nargs=3, default=[16, 64, 500],
                        metavar=("N", "TRIALS", "STEPS"),
                        help="speed: also the peak memory of one run of this size "
                             "(TRIALS 0: none)")
    parser.add_argument("--scores", action="store_true", help="the score table and figure")
    parser.add_argument("--joint", action="store_true",
                        help="scores: also the joint learner on robot-grid:agents=2")
    parser.add_argument("--figure", default="docs/figures/locality.png")
    parser.add_argument("--skip", nargs="*", default=[], help="score rows to leave out")
    parser.add_argument("--sweep", action="store_true",
                        help="the shared-reward learner for a grid of step sizes")
    parser.add_argument("--betas", type=float, nargs="+", default=[0.05, 0.01])
    parser.add_argument("--alpha-wins", type=float, nargs="+", default=[1e-4, 3e-4])
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="also write the run's record (rows, command, provenance) here")
    parser.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--learner", default="factored", help=argparse.SUPPRESS)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    if args.one is not None:
        print(json.dumps(one_speed(args.one, args.trials, args.steps, args.learner,
                                   args.repeat)))
        return 0
    if args.scores and args.sweep:
        parser.error("--scores and --sweep are separate runs")
    from decpomdp._provenance import MeasuredRun

    command = command_line(argv)
    measured = MeasuredRun(command)  # the checkout, the clock and the load as it starts
    if args.scores:
        args.agents = args.agents or [2, 4, 8, 16]
        mode, record = "scores", scores(args)
    elif args.sweep:
        args.agents = args.agents or [8]
        if len(args.agents) != 1:
            parser.error("--sweep takes one --agents value")
        mode, record = "sweep", sweep(args)
    else:
        args.agents = args.agents or [2, 4, 8, 16, 32]
        mode, record = "speed", speed(args)
    if args.json:
        measured.write(args.json, measured.record(mode=mode, cores=os.cpu_count(), **record))
        print(f"\nrecord: {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
