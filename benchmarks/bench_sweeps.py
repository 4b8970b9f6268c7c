"""Cells per second of a sweep on the local backend and on Ray, with 1 and 2 workers, in one run.

Usage::

    python benchmarks/bench_sweeps.py [--cells N] [--trials K] [--steps T] [--skip-ray]

The sweep: paper-grid and dectiger at discount 0.95, ``N/2`` values of beta,
``K`` trials of ``T`` steps per cell, tested for 50 steps (the real learner,
compiled engine). For each backend and worker count the table shows:

- ``start s``: starting the backend (the process pool is lazy, so 0; ``ray.init``);
- ``warm-up s``: one cell per worker, which imports the library and loads the
  compiled kernels from Numba's cache in every worker (compiles them if the cache is cold);
- ``cells/s``: the timed sweep of ``N`` fresh cells, after the warm-up;
- ``threads``: Numba threads per cell (local: ``cpus // workers``; Ray: 1 per task).

Every configuration runs the same cells, and the script checks that they all
give the same table, as the sweep's design promises.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import tempfile
import time
from pathlib import Path

from decpomdp.engine import make_backend
from decpomdp.sweeps import cells_of, parse_sweep, run_sweep

SWEEP = """
[sweep]
name = "bench"
problems = ["paper-grid", "dectiger"]
discount = 0.95
seed = {seed}
trials = {trials}
steps = {steps}
test_steps = 50

[config]
alpha_win = 0.001
alpha_lose = 0.004

[grid]
beta = {betas}
"""


def sweep(cells: int, trials: int, steps: int, seed: int):
    """A sweep of ``cells`` cells (``cells // 2`` betas on each of the two problems)."""
    betas = [round(0.01 * (i + 1), 4) for i in range(max(1, cells // 2))]
    text = SWEEP.format(seed=seed, trials=trials, steps=steps, betas=betas)
    return parse_sweep(text, path="bench.toml")


def measure(backend_name: str, workers: int, args, tmp: Path) -> dict:
    """Start a backend, warm it up, then time the benchmark sweep on it."""
    start = time.perf_counter()
    backend = make_backend(backend_name, workers)
    started = time.perf_counter() - start
    try:
        warm = sweep(2 * workers, trials=4, steps=10, seed=99)  # >= one cell per worker
        t0 = time.perf_counter()
        run_sweep(warm, tmp / f"warm-{backend_name}-{workers}", backend=backend)
        warmup = time.perf_counter() - t0
        spec = sweep(args.cells, args.trials, args.steps, args.seed)
        t0 = time.perf_counter()
        outcome = run_sweep(spec, tmp / f"{backend_name}-{workers}", backend=backend)
        seconds = time.perf_counter() - t0
    finally:
        backend.close()
    return {
        "backend": backend_name,
        "workers": workers,
        "threads": backend.threads_per_task,
        "start": started,
        "warmup": warmup,
        "cells": len(outcome.records),
        "seconds": seconds,
        "table": outcome.csv.read_bytes(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cells", type=int, default=8, help="cells in the timed sweep")
    parser.add_argument("--trials", type=int, default=50, help="trials per cell")
    parser.add_argument("--steps", type=int, default=2000, help="learning steps per trial")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--skip-ray", action="store_true", help="local backend only")
    args = parser.parse_args()

    configs = [("local", 1), ("local", 2)]
    if not args.skip_ray:
        if importlib.util.find_spec("ray") is None:
            print("ray is not installed (pip install 'decpomdp[ray]'): local backend only")
        else:
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            configs += [("ray", 1), ("ray", 2)]

    n_cells = len(cells_of(sweep(args.cells, args.trials, args.steps, args.seed)))
    print(f"sweep: {n_cells} cells x {args.trials} trials x {args.steps} steps "
          f"(paper-grid, dectiger), {os.cpu_count()} CPUs")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, workers in configs:
            rows.append(measure(name, workers, args, Path(tmp)))
    base = rows[0]["cells"] / rows[0]["seconds"]
    print(f"\n{'backend':8} {'workers':>7} {'threads':>7} {'start s':>8} {'warm-up s':>9} "
          f"{'cells':>5} {'seconds':>8} {'cells/s':>8} {'vs local-1':>10}")
    for r in rows:
        rate = r["cells"] / r["seconds"]
        print(f"{r['backend']:8} {r['workers']:7d} {r['threads']:7d} {r['start']:8.2f} "
              f"{r['warmup']:9.2f} {r['cells']:5d} {r['seconds']:8.2f} {rate:8.3f} "
              f"{rate / base:9.2f}x")
    same = all(r["table"] == rows[0]["table"] for r in rows)
    print(f"\nidentical summary tables on every backend and worker count: {same}")
    if not same:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
