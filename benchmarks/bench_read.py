"""Read time of every bundled model file: median of 3 reads, printed as a table.

Usage: ``python benchmarks/bench_read.py [--repeat N] [NAME ...]``. A read is
:func:`decpomdp.io.read_model` with validation on (off for the syntax-only
``example``), so the time includes building and validating the model.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings

from decpomdp.io import ParseWarning, read_model
from decpomdp.problems import SYNTAX_ONLY, _bundled


def bench(path: os.PathLike, validate: bool, repeat: int) -> tuple[float, object]:
    """Median wall time of ``repeat`` reads of ``path`` (seconds), and the model read."""
    times, model = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ParseWarning)
            model = read_model(path, validate=validate)
        times.append(time.perf_counter() - start)
        del start
    return statistics.median(times), model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="bundled names (default: all)")
    parser.add_argument("--repeat", type=int, default=3, help="reads per file (default 3)")
    args = parser.parse_args()
    files = _bundled()
    names = args.names or sorted(files)
    print(f"{'problem':34s} {'file MB':>8s} {'states':>7s} {'joint a':>7s} {'read s':>8s}")
    for name in names:
        path = files[name]
        member = path if path.exists() else path.with_name(path.name + ".agent0")
        size = (
            sum(p.stat().st_size for p in path.parent.iterdir() if p.name.startswith(path.name))
            if not path.exists()
            else member.stat().st_size
        )
        seconds, model = bench(path, name not in SYNTAX_ONLY, args.repeat)
        print(
            f"{name:34s} {size / 1e6:8.2f} {model.n_states:7d} {model.n_joint_actions:7d} "
            f"{seconds:8.3f}"
        )
        del model


if __name__ == "__main__":
    main()
