"""Where the default ``decpomdp reproduce`` spends its time: install, compile, learn, references.

Runs the command in subprocesses, each with its own Numba cache and result
cache folders, in this order:

- ``first``: empty Numba cache and empty result cache (a new machine's first run);
- ``cold``: empty Numba cache, the reference rows already cached;
- ``warm``: both caches filled (``--repeats`` runs; the median is reported).

For each it prints the wall and CPU time and, from the run's JSON, the time spent
learning, evaluating the learned policies, computing the reference rows, and the
rest (start-up, Numba compilation outside learning, figures), and the learner's
agent-steps per second. ``--install`` also times a fresh virtual environment set up
with the pinned versions (``constraints.txt``) and no pip cache. ``--src DIR``
runs another checkout's ``src/`` (for a before/after table in one run).
``--result-cache DIR`` uses a result cache that already holds the reference
rows (for example a copy of ``~/.cache/decpomdp``) and skips the ``first`` run,
so that two checkouts are compared without computing the references twice.

Run::

    .venv/bin/python benchmarks/bench_reproduce.py                  # 2,000 trials, the default
    .venv/bin/python benchmarks/bench_reproduce.py --trials 200     # a quicker look
    .venv/bin/python benchmarks/bench_reproduce.py --src /tmp/before/src --repeats 1
    .venv/bin/python benchmarks/bench_reproduce.py --result-cache /tmp/rc   # cold and warm only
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
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_once(args: argparse.Namespace, numba_cache: str, result_cache: str, out: str) -> dict:
    cmd = [sys.executable, "-m", "decpomdp", "reproduce", "--quiet", "--json", "--force",
           "--out", out, "--trials", str(args.trials), "--steps", str(args.steps)]
    env = dict(os.environ, NUMBA_CACHE_DIR=numba_cache, DECPOMDP_CACHE_DIR=result_cache)
    if args.src:
        env["PYTHONPATH"] = str(Path(args.src).resolve())
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"decpomdp reproduce failed ({proc.returncode}):\n{proc.stderr}")
    obj = json.loads(proc.stdout)
    rows = obj["rows"]
    diag = [r["diagnostics"] for r in rows]
    learn = sum(d["learn_seconds"] for d in diag)
    evaluate = sum(d.get("evaluate_seconds", 0.0) for d in diag)
    if all("reference_seconds" in d for d in diag):
        refs = sum(d["reference_seconds"] for d in diag)
    else:  # an older checkout: its rows do not split the time; the planner row it reports
        refs = sum(t["seconds"] for r in rows if r["planner_detail"]
                   for t in r["planner_detail"]["tried"])
    agent_steps = args.trials * args.steps * 2  # both problems have two agents
    return {
        "wall": wall,
        "cpu": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
        "learn": learn,
        "evaluate": evaluate,
        "refs": refs,
        "rest": wall - learn - evaluate - refs,
        "rates": [agent_steps / d["learn_seconds"] for d in diag],
        "means": [round(r["mean"], 3) for r in rows],
    }


def time_install() -> float:
    """Seconds to create a venv and install the pinned versions with no pip cache."""
    with tempfile.TemporaryDirectory() as venv:
        env = dict(os.environ, PIP_NO_CACHE_DIR="1", PIP_CONSTRAINT=str(ROOT / "constraints.txt"))
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "venv", venv], check=True)
        pip = [os.path.join(venv, "bin", "pip"), "install", "--quiet", "-c",
               str(ROOT / "constraints.txt")]
        subprocess.run([*pip, "pip"], check=True, env=env)
        subprocess.run([*pip, "-e", f"{ROOT}[test,envs,ray,dev]"], check=True, env=env)
        return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3, help="warm runs (median reported)")
    parser.add_argument("--src", default=None, help="run this src/ folder instead")
    parser.add_argument("--install", action="store_true", help="also time a fresh install")
    parser.add_argument("--result-cache", default=None, metavar="DIR",
                        help="a result cache holding the reference rows: skip the first run")
    parser.add_argument("--keep", default=None, metavar="DIR",
                        help="write the first run's tables and figures to DIR (kept)")
    args = parser.parse_args(argv)
    cores = len(os.sched_getaffinity(0))
    load = os.getloadavg()[0]
    install = time_install() if args.install else None
    with tempfile.TemporaryDirectory() as tmp:
        def folder(name: str) -> str:
            path = os.path.join(tmp, name)
            os.makedirs(path, exist_ok=True)
            return path

        out = folder("out")
        rc = args.result_cache or folder("rc")
        keep = args.keep or out  # where the first run's tables go
        runs = []
        if args.result_cache is None:
            runs.append(("first", run_once(args, folder("nb1"), rc, keep)))
            keep = out
        runs.append(("cold", run_once(args, folder("nb2"), rc, keep)))
        runs += [(f"warm {i + 1}", run_once(args, folder("nb2"), rc, out))
                 for i in range(args.repeats)]
    print(f"decpomdp reproduce, {args.trials} trials x {args.steps} steps per problem, "
          f"{cores} cores, load average {load:.1f} at start"
          + (f", source {args.src}" if args.src else ""))
    if install is not None:
        print(f"fresh install (pinned versions, no pip cache): {install:.1f} s")
    print("| run | wall s | cpu s | learn s | evaluate s | references s | rest s "
          "| learner agent-steps/s (grid, tiger) | means |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
    for name, r in runs:
        rates = ", ".join(f"{x:,.0f}" for x in r["rates"])
        print(f"| {name} | {r['wall']:.1f} | {r['cpu']:.1f} | {r['learn']:.1f} | "
              f"{r['evaluate']:.1f} | {r['refs']:.1f} | {r['rest']:.1f} | {rates} | "
              f"{r['means']} |")
    warm = [r for name, r in runs if name.startswith("warm")]
    print(f"warm median wall: {statistics.median(r['wall'] for r in warm):.1f} s (target 30 s); "
          f"cold: {dict(runs)['cold']['wall']:.1f} s (target 90 s)")
    same = all(r["means"] == runs[0][1]["means"] for _, r in runs)
    print(f"identical tables across runs: {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
