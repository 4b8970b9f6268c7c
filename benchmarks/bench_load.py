"""Reference numbers under load: the same commands on an idle machine and beside CPU burners.

SPEC 10 asks that every number that goes into a table be a function of the model, the
settings and the seed only. This script runs each command twice, first alone and then with
``--burners`` CPU-bound processes running beside it (by default twice the cores), and
compares the JSON records with their timing keys (``seconds`` and the ``*_seconds``
diagnostics) removed. It prints one Markdown table: the command, whether the digits are
identical, and the seconds of each run.

Run::

    .venv/bin/python benchmarks/bench_load.py            # the issue's three commands
    .venv/bin/python benchmarks/bench_load.py --quick    # Dec-Tiger only (about a minute)
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent / "decpomdp"


def commands(quick: bool, out: str) -> list[list[str]]:
    """The commands whose JSON must not move with the machine's load."""
    problem = "dectiger" if quick else "paper-grid"
    trials = ["--trials", "20", "--steps", "100"] if quick else ["--trials", "100", "--steps",
                                                                 "500"]
    return [
        ["plan", problem, "--method", "mbdp", "--horizon", "50", "--discount", "0.95", "--json",
         "--quiet"],
        ["bound", problem, "--horizon", "50", "--discount", "0.95", "--json", "--quiet"],
        ["reproduce", *trials, "--problems", problem, "--no-cache", "--json", "--quiet",
         "--force", "--no-record-curves", "--out", out],
    ]


def _burn(stop) -> None:
    x = 0
    while not stop.is_set():
        for i in range(100_000):
            x += i * i


def strip_timings(value):
    """``value`` without the keys that measure time (they may differ; nothing else may)."""
    if isinstance(value, dict):
        return {k: strip_timings(v) for k, v in value.items()
                if k != "seconds" and not k.endswith("_seconds")}
    if isinstance(value, list):
        return [strip_timings(v) for v in value]
    return value


def run(argv: list[str]) -> tuple[dict, float]:
    start = time.perf_counter()
    done = subprocess.run([str(BIN), *argv], capture_output=True, text=True, check=True)
    return json.loads(done.stdout), time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="Dec-Tiger only")
    parser.add_argument("--burners", type=int, default=2 * (os.cpu_count() or 1),
                        help="CPU-bound processes beside the loaded run")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as out:
        cases = commands(args.quick, out)
        print(f"{len(cases)} commands, alone and beside {args.burners} CPU burners on "
              f"{os.cpu_count()} cores\n")
        print("| command | identical JSON (timings removed) | s alone | s loaded |")
        print("|---|:-:|---:|---:|")
        same_all = True
        for case in cases:
            idle, t_idle = run(case)
            stop = multiprocessing.Event()
            burners = [multiprocessing.Process(target=_burn, args=(stop,))
                       for _ in range(args.burners)]
            for p in burners:
                p.start()
            try:
                loaded, t_loaded = run(case)
            finally:
                stop.set()
                for p in burners:
                    p.join()
            same = strip_timings(idle) == strip_timings(loaded)
            same_all &= same
            shown = " ".join(a for a in case if not a.startswith("/"))
            print(f"| `decpomdp {shown}` | {'yes' if same else 'NO'} | {t_idle:.1f} | "
                  f"{t_loaded:.1f} |", flush=True)
    return 0 if same_all else 1


if __name__ == "__main__":
    sys.exit(main())
