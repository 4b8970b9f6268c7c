"""``decpomdp sweep FILE.toml``: run a sweep's unfinished cells, then write its table and figure."""

from __future__ import annotations

import argparse
from typing import Any

from decpomdp.commands._common import add_command, positive_int, print_json, use_progress


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "sweep", run,
        help="run a resumable parameter sweep (local process pool or Ray)",
        description="""Run every unfinished cell (problem x config point) of a sweep file, one
        JSON file per cell, then write summary.csv, summary.md and sensitivity.png. Rerunning
        skips finished cells, so an interrupted sweep resumes. See docs/sweeps.md for the file
        format.""",
    )
    p.add_argument("file", metavar="FILE.toml", help="the sweep file")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: a process pool here (default); ray: a local Ray, or the "
                   "cluster at --address (needs decpomdp[ray])")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="Ray cluster to join (auto, HOST:PORT or ray://HOST:10001); "
                   "default: start a local Ray")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="cells run at once (default: the CPU count; on a cluster: as many as "
                   "it schedules)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="results folder (default: [sweep] out, else results/sweeps/NAME)")
    p.add_argument("--dry-run", action="store_true",
                   help="list the cells, their seeds and whether they are done; run nothing")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from decpomdp.engine import read_finished
    from decpomdp.sweeps import cells_of, default_out, load_sweep, run_sweep

    spec = load_sweep(args.file)
    out = Path(args.out) if args.out else default_out(spec)
    if args.dry_run:
        cells = cells_of(spec)
        done = read_finished(out / "cells", cells)
        rows: list[dict[str, Any]] = [
            {"index": c.index, "problem": c.problem, "point": c.point, "seed": c.task.seed,
             "file": f"cells/{c.filename}", "done": c.index in done}
            for c in cells
        ]
        if args.json:
            print_json({"sweep": spec.name, "out": str(out), "cells": rows})
        else:
            for r in rows:
                point = " ".join(f"{k}={v!r}" for k, v in r["point"].items())
                print(f"{r['index']:4d} {'done' if r['done'] else 'todo'} {r['problem']} {point}"
                      f"  seed {r['seed']}")
            print(f"{len(rows)} cells, {len(done)} done, results in {out}")
        return 0
    outcome = run_sweep(
        spec, out, backend=args.backend, workers=args.workers, address=args.address,
        progress=use_progress(args.quiet),
    )
    if args.json:
        print_json({
            "sweep": spec.name,
            "file": args.file,
            "out": str(outcome.out),
            "backend": args.backend,
            "cells": len(outcome.records),
            "skipped": outcome.skipped,
            "ran": outcome.ran,
            "seconds": outcome.seconds,
            "csv": str(outcome.csv),
            "markdown": str(outcome.markdown),
            "figure": None if outcome.figure is None else str(outcome.figure),
            "results": [
                {k: r[k] for k in ("problem", "point", "mean", "stderr", "ci95", "trials")}
                for r in outcome.records
            ],
        })
        return 0
    print(outcome.markdown.read_text(encoding="utf-8"), end="")
    print(
        f"\n{spec.name}: {len(outcome.records)} cells ({outcome.skipped} already done, "
        f"{outcome.ran} run) in {outcome.seconds:.1f} s on {args.backend}; results in "
        f"{outcome.out} (summary.csv, summary.md"
        + (", sensitivity.png)" if outcome.figure is not None else ")")
    )
    return 0
