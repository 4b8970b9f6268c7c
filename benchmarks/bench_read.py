"""Read time of every bundled model file: median of 3 reads, printed as a table.

Usage: ``python benchmarks/bench_read.py [--repeat N] [--json PATH] [NAME ...]``. A read is
:func:`decpomdp.io.read_model` with validation on (off for the syntax-only
``example``), so the time includes building and validating the model (for
fireFighting_2_4_3 that is most of it: copying and checking its 0.5 GB ``T``
and ``R_next``). ``.toi-dpomdp`` sets are read factored, not flattened.

``--json PATH`` writes the record: the rows, the command, the provenance
(``decpomdp._provenance``, taken as the run starts), the load average before and after and
the seconds of the whole run (docs/data/bench/read.json is that record; scripts/bench_pages.py
renders docs/results.md's row from it).
"""

from __future__ import annotations

import argparse
import os
import shlex
import statistics
import sys
import time
import warnings
from pathlib import Path

from decpomdp._provenance import MeasuredRun
from decpomdp.io import ParseWarning, read_model
from decpomdp.problems import SYNTAX_ONLY, _bundled


def bench(path: os.PathLike, validate: bool, repeat: int) -> tuple[float, float, object]:
    """Median wall and CPU time of ``repeat`` reads of ``path`` (seconds), and the model read.

    CPU time is reported too: on a shared machine it is the steadier number.
    """
    wall, cpu, model = [], [], None
    for _ in range(repeat):
        model = None  # free the previous model first: big ones take gigabytes
        start, start_cpu = time.perf_counter(), time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ParseWarning)
            model = read_model(path, validate=validate)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu), model


def file_size(path: Path) -> int:
    """Bytes on disk: the file, or every member of a ``.toi-dpomdp`` set."""
    if path.exists():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.parent.glob(path.name + ".*"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="bundled names (default: all)")
    parser.add_argument("--repeat", type=int, default=3, help="reads per file (default 3)")
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="write the record (rows, command, provenance) here")
    args = parser.parse_args(argv)
    command = shlex.join([".venv/bin/python", "benchmarks/bench_read.py",
                          *(sys.argv[1:] if argv is None else argv)])
    measured = MeasuredRun(command)  # the checkout, the clock and the load as it starts
    files = _bundled()
    names = args.names or sorted(files)
    heads = ("file MB", "states", "joint a", "wall s", "cpu s")
    print(f"{'problem':34s} " + " ".join(f"{h:>8s}" for h in heads))
    rows = []
    for name in names:
        path = files[name]
        wall, cpu, model = bench(path, name not in SYNTAX_ONLY, args.repeat)
        print(
            f"{name:34s} {file_size(path) / 1e6:8.2f} {model.n_states:8d} "
            f"{model.n_joint_actions:8d} {wall:8.3f} {cpu:8.3f}", flush=True
        )
        rows.append({"problem": name, "file_mb": round(file_size(path) / 1e6, 3),
                     "states": int(model.n_states), "joint_actions": int(model.n_joint_actions),
                     "validated": name not in SYNTAX_ONLY, "wall_s": round(wall, 4),
                     "cpu_s": round(cpu, 4)})
    if args.json:
        record = measured.record(**{
            "what": "the read time of every bundled model file, median of --repeat reads "
                    "(benchmarks/bench_read.py)",
            "repeat": args.repeat,
            "rows": rows,
        })
        measured.write(args.json, record)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
