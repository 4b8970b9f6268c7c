"""Wall time of the default ``decpomdp reproduce`` (issue 4): cold and warm Numba caches.

Runs the command twice in subprocesses sharing one fresh ``NUMBA_CACHE_DIR``:
the first run compiles every kernel (cold), the second loads them (warm). Prints
the wall and CPU time of each, the learner's share, the core count and the load
average (the machine may be shared), and the medians when ``--repeats`` > 1.

Run::

    .venv/bin/python benchmarks/bench_reproduce.py                 # 2,000 trials, the default
    .venv/bin/python benchmarks/bench_reproduce.py --trials 200    # a quicker look
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time


def run_once(args: argparse.Namespace, cache: str, out: str) -> dict:
    cmd = [
        sys.executable,
        "-m",
        "decpomdp",
        "reproduce",
        "--quiet",
        "--json",
        "--force",
        "--out",
        out,
        "--trials",
        str(args.trials),
        "--steps",
        str(args.steps),
    ]
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"decpomdp reproduce failed ({proc.returncode}):\n{proc.stderr}")
    obj = json.loads(proc.stdout)
    learn = sum(r["diagnostics"]["learn_seconds"] for r in obj["rows"])
    planner = sum(
        t["seconds"]
        for r in obj["rows"]
        if r["planner_detail"]
        for t in r["planner_detail"]["tried"]
    )
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return {
        "wall": wall,
        "cpu": cpu,
        "learn": learn,
        "planner": planner,
        "means": [round(r["mean"], 3) for r in obj["rows"]],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=1, help="warm runs (median reported)")
    args = parser.parse_args(argv)
    cores = len(os.sched_getaffinity(0))
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        load = os.getloadavg()[0]
        cold = run_once(args, cache, out)
        warm = [run_once(args, cache, out) for _ in range(args.repeats)]
    print(
        f"decpomdp reproduce, {args.trials} trials x {args.steps} steps per problem, "
        f"{cores} cores, load average {load:.1f} at start"
    )
    print(f"{'run':<8}{'wall s':>9}{'cpu s':>9}{'learn s':>9}{'planner s':>11}  means")
    for name, r in [("cold", cold)] + [(f"warm {i + 1}", r) for i, r in enumerate(warm)]:
        print(
            f"{name:<8}{r['wall']:>9.1f}{r['cpu']:>9.1f}{r['learn']:>9.1f}"
            f"{r['planner']:>11.1f}  {r['means']}"
        )
    median = statistics.median(r["wall"] for r in warm)
    print(f"warm median wall: {median:.1f} s (target: 60 s)")
    same = all(r["means"] == cold["means"] for r in warm)
    print(f"identical tables across runs: {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
