"""Two checkouts' learners side by side: bench_learner and bench_locality, runs alternated.

A speed claim on a shared 2-core machine is a ratio measured in one session with the runs
interleaved (before, after, before, after, ...), reported as medians. This script runs the
two benchmarks of the learners from two checkouts, each with its own Python (its own venv),
alternating, and prints the medians and their ratio.

Usage::

    python benchmarks/side_by_side.py OLD_CHECKOUT NEW_CHECKOUT [--rounds 5]

Each checkout must have ``.venv/bin/python``. The learner's row is the compiled engine's
agent-steps per second (``bench_learner.py``); the factored learner's is its CPU µs per
agent-step at the largest ``--agents`` (``bench_locality.py``). Not named ``bench_*``: it
needs two checkouts, so ``make bench`` (which runs every ``bench_*.py`` bare) leaves it out.
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
from pathlib import Path


def _run(checkout: Path, script: str, args: list[str]) -> str:
    python = checkout / ".venv" / "bin" / "python"
    done = subprocess.run([str(python), str(checkout / "benchmarks" / script), *args],
                          cwd=checkout, capture_output=True, text=True, check=True)
    return done.stdout


def learner_rate(text: str) -> float:
    """The compiled engine's agent-steps/s from bench_learner's table."""
    row = re.search(r"^\| compiled \|.*\| ([\d,]+) \|$", text, re.M)
    if row is None:
        raise SystemExit(f"no compiled row in bench_learner's output:\n{text}")
    return float(row.group(1).replace(",", ""))


def locality_cpu(text: str, n: int) -> float:
    """The factored learner's CPU µs per agent-step at ``n`` agents from bench_locality."""
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 7 and cells[0] == "factored" and cells[1] == str(n):
            return float(cells[6].replace(",", ""))
    raise SystemExit(f"no factored n={n} row in bench_locality's output:\n{text}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--agents", type=int, default=8)
    args = parser.parse_args(argv)
    learner = ["--trials", str(args.trials), "--steps", str(args.steps), "--ref-trials", "1",
               "--ref-steps", "200"]
    locality = ["--agents", "2", str(args.agents), "--trials", "8", "--steps", "1000",
                "--repeat", "3"]
    rates: dict[str, list[float]] = {"old": [], "new": []}
    cpus: dict[str, list[float]] = {"old": [], "new": []}
    for round_ in range(args.rounds):
        order = ("old", "new") if round_ % 2 == 0 else ("new", "old")
        for side in order:
            checkout = args.old if side == "old" else args.new
            rates[side].append(learner_rate(_run(checkout, "bench_learner.py", learner)))
            cpus[side].append(locality_cpu(_run(checkout, "bench_locality.py", locality),
                                           args.agents))
        print(f"round {round_ + 1}: learner {rates['old'][-1]:,.0f} / {rates['new'][-1]:,.0f} "
              f"agent-steps/s, factored {cpus['old'][-1]:.2f} / {cpus['new'][-1]:.2f} CPU µs",
              file=sys.stderr)
    r_old, r_new = statistics.median(rates["old"]), statistics.median(rates["new"])
    c_old, c_new = statistics.median(cpus["old"]), statistics.median(cpus["new"])
    print(f"{args.rounds} alternated rounds (medians)")
    print("| benchmark | old | new | new / old |")
    print("|---|---:|---:|---:|")
    print(f"| bench_learner: compiled agent-steps/s | {r_old:,.0f} | {r_new:,.0f} | "
          f"{r_new / r_old:.3f} |")
    print(f"| bench_locality: factored CPU µs per agent-step, n={args.agents} | {c_old:.2f} | "
          f"{c_new:.2f} | {c_new / c_old:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
