"""Cells per second of a sweep on the local backend and on Ray, with 1 and 2 workers, in one run.

Usage::

    python benchmarks/bench_sweeps.py [--cells N] [--trials K] [--steps T] [--repeats R]
                                      [--skip-ray] [--json PATH]

The sweep: paper-grid and dectiger at discount 0.95, ``N/2`` values of beta,
``K`` trials of ``T`` steps per cell, tested for 50 steps (the real learner,
compiled engine). For each backend and worker count the table shows:

- ``start s``: starting the backend (the process pool is lazy, so 0; ``ray.init``);
- ``warm-up s``: one cell per worker, which imports the library and loads the
  compiled kernels from Numba's cache in every worker (compiles them if the cache is cold);
- ``cells/s``: the timed sweep of ``N`` fresh cells, after the warm-up;
- ``threads``: Numba threads per cell (local: ``cpus // workers``; Ray: 1 per task);
  local with 1 worker runs twice, with its ``cpus`` threads and with one.

The configurations take turns, ``R`` rounds of all of them (so that a drifting load on a
shared machine falls on each alike); the table gives each one's median, and its cells
per second against local with 1 worker in the same round, as the median of the rounds'
ratios. Every configuration runs the same cells, and the script checks that they all
give the same table, as the sweep's design promises. ``--json PATH`` writes the rows,
every timed run, the command, the provenance (``decpomdp._provenance``), the load
average before and after and the seconds of the whole run (docs/data/bench/sweeps.json
is that record; scripts/bench_pages.py renders docs/sweeps.md's table from it).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shlex
import statistics
import sys
import tempfile
import time
from pathlib import Path

from decpomdp._provenance import MeasuredRun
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


def measure(backend_name: str, workers: int, args, tmp: Path, threads: int | None = None,
            tag: str = "") -> dict:
    """Start a backend, warm it up, then time the benchmark sweep on it (``threads``: Numba
    threads per cell instead of the backend's share)."""
    start = time.perf_counter()
    backend = make_backend(backend_name, workers)
    started = time.perf_counter() - start
    if threads is not None:
        backend.threads_per_task = threads
    name = f"{backend_name}-{workers}-{backend.threads_per_task}{tag}"
    try:
        warm = sweep(2 * workers, trials=4, steps=10, seed=99)  # >= one cell per worker
        t0 = time.perf_counter()
        run_sweep(warm, tmp / f"warm-{name}", backend=backend)
        warmup = time.perf_counter() - t0
        spec = sweep(args.cells, args.trials, args.steps, args.seed)
        t0 = time.perf_counter()
        outcome = run_sweep(spec, tmp / name, backend=backend)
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


def summarise(runs: list[dict]) -> list[dict]:
    """One row per configuration: medians over the rounds, and the median of the ratios of
    its cells per second to local-1's (its ``cpus`` threads) in the same round."""
    base = {r["round"]: r["cells"] / r["seconds"] for r in runs
            if (r["backend"], r["workers"]) == ("local", 1) and r["threads"] == max(
                q["threads"] for q in runs if (q["backend"], q["workers"]) == ("local", 1))}
    rows = []
    keys = list(dict.fromkeys((r["backend"], r["workers"], r["threads"]) for r in runs))
    for backend, workers, threads in keys:
        mine = [r for r in runs if (r["backend"], r["workers"], r["threads"])
                == (backend, workers, threads)]
        rates = [r["cells"] / r["seconds"] for r in mine]
        rows.append({
            "backend": backend, "workers": workers, "threads": threads,
            "start_s": statistics.median(r["start"] for r in mine),
            "warmup_s": statistics.median(r["warmup"] for r in mine),
            "cells_per_s": statistics.median(rates),
            "cells_per_s_range": [min(rates), max(rates)],
            "vs_local_1": statistics.median(r["cells"] / r["seconds"] / base[r["round"]]
                                            for r in mine),
        })
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cells", type=int, default=8, help="cells in the timed sweep")
    parser.add_argument("--trials", type=int, default=50, help="trials per cell")
    parser.add_argument("--steps", type=int, default=2000, help="learning steps per trial")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3,
                        help="rounds of every configuration (the table gives medians)")
    parser.add_argument("--skip-ray", action="store_true", help="local backend only")
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="write the record (rows, runs, command, provenance) here")
    args = parser.parse_args(argv)
    command = shlex.join(["python", "benchmarks/bench_sweeps.py",
                          *(sys.argv[1:] if argv is None else argv)])
    measured = MeasuredRun(command)  # the checkout, the clock and the load as it starts

    cpus = os.cpu_count() or 1
    configs = [("local", 1, None)]
    if cpus > 1:
        configs.append(("local", 1, 1))
    configs.append(("local", 2, None))
    ray = not args.skip_ray and importlib.util.find_spec("ray") is not None
    if not args.skip_ray and not ray:
        print("ray is not installed (pip install 'decpomdp[ray]'): local backend only")
    if ray:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        configs += [("ray", 1, None), ("ray", 2, None)]

    n_cells = len(cells_of(sweep(args.cells, args.trials, args.steps, args.seed)))
    print(f"sweep: {n_cells} cells x {args.trials} trials x {args.steps} steps "
          f"(paper-grid, dectiger), {cpus} CPUs, {args.repeats} rounds, load average "
          f"{measured.load_before[0]:.2f}")
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in range(args.repeats):
            for name, workers, threads in configs:
                run = measure(name, workers, args, Path(tmp), threads, tag=f"-r{round_}")
                runs.append({"round": round_, **run})
    rows = summarise(runs)
    print(f"\n{'backend':8} {'workers':>7} {'threads':>7} {'start s':>8} {'warm-up s':>9} "
          f"{'cells/s':>8} {'range':>13} {'vs local-1':>10}")
    for r in rows:
        low, high = r["cells_per_s_range"]
        print(f"{r['backend']:8} {r['workers']:7d} {r['threads']:7d} {r['start_s']:8.2f} "
              f"{r['warmup_s']:9.2f} {r['cells_per_s']:8.3f} {low:6.3f}-{high:6.3f} "
              f"{r['vs_local_1']:9.2f}x")
    same = all(r["table"] == runs[0]["table"] for r in runs)
    print(f"\nidentical summary tables on every backend and worker count: {same}")
    if args.json:
        record = measured.record(**{
            "what": "cells per second of a sweep, local and Ray, 1 and 2 workers "
                    "(benchmarks/bench_sweeps.py)",
            "sweep": {"problems": ["paper-grid", "dectiger"], "discount": 0.95,
                      "cells": n_cells, "trials": args.trials, "steps": args.steps,
                      "test_steps": 50, "seed": args.seed},
            "repeats": args.repeats,
            "cpus": cpus,
            "identical_tables": same,
            "rows": [{k: (round(v, 4) if isinstance(v, float) else
                          [round(x, 4) for x in v] if isinstance(v, list) else v)
                      for k, v in r.items()} for r in rows],
            "runs": [{k: round(v, 4) if isinstance(v, float) else v
                      for k, v in r.items() if k != "table"} for r in runs],
        })
        measured.write(args.json, record)
        print(f"wrote {args.json}")
    if not same:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
