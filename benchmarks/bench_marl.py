"""Environment steps per second of BenchMARL's IPPO, MAPPO and QMIX through decpomdp.marl.

Usage (needs the [marl] extra: ``make setup-marl``, then with ``.venv-marl/bin/python``)::

    python benchmarks/bench_marl.py [--frames N] [--problems dectiger,paper-grid] [--write]

Each algorithm trains ``N`` frames (environment steps) per problem at the paper's
criterion (50 steps, gamma 0.95) with the adapter's default settings, one torch thread,
one process at a time; the table gives the seconds and frames per second of training
(BenchMARL's set-up included, no test runs) and the hours that the MARL suite's
cells (``src/decpomdp/suite/marl.toml``: 10^6 frames, 3 seeds) would take at that speed.
``--write`` stores the rows in ``docs/data/marl.json`` (with the machine and its load
average, for the numbers docs/guide/marl.md quotes).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from decpomdp.marl import ALGORITHMS, available, train  # noqa: E402
from decpomdp.problems import load  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=24_000)
    parser.add_argument("--problems", default="dectiger,paper-grid")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    if not available():  # `make bench` runs every script in .venv, which has no torch
        print("bench_marl: skipped, the [marl] extra is not installed (make setup-marl)")
        return
    from decpomdp.marl.experiment import library_versions

    rows = []
    print(f"{'problem':12} {'algorithm':9} {'frames':>7} {'seconds':>8} {'frames/s':>9} "
          f"{'suite cell h':>12}")
    for name in args.problems.split(","):
        model = load(name)
        for algorithm in ALGORITHMS:
            load_before = os.getloadavg()[0]
            start = time.perf_counter()
            result = train(model, algorithm, frames=args.frames, horizon=50, discount=0.95,
                           seed=0)
            wall = time.perf_counter() - start
            rate = result.frames / result.seconds
            cell_hours = 3 * 1_000_000 / rate / 3600
            rows.append({"problem": name, "algorithm": algorithm, "frames": result.frames,
                         "seconds": round(result.seconds, 2), "wall_seconds": round(wall, 2),
                         "frames_per_second": round(rate), "suite_cell_hours": cell_hours,
                         "load_average_before": load_before})
            print(f"{name:12} {algorithm:9} {result.frames:7d} {result.seconds:8.1f} "
                  f"{rate:9.0f} {cell_hours:12.2f}")
    if args.write:
        path = ROOT / "docs" / "data" / "marl.json"
        data = json.loads(path.read_text()) if path.exists() else {}
        data["throughput"] = {
            "command": f"python benchmarks/bench_marl.py --frames {args.frames} "
                       f"--problems {args.problems} --write",
            "versions": library_versions(), "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(), "rows": rows}
        path.write_text(json.dumps(data, indent=1) + "\n")
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
