"""``decpomdp benchmark [SUITE.toml]``: every bundled problem against every method (SPEC 11)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from decpomdp.commands._common import add_command, positive_int, print_json, use_progress

#: Exit status when the run finished but a check failed (values kept in records.json).
CHECK_FAILED = 3


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "benchmark", run,
        help="run the suite benchmark: every bundled problem against every method",
        description="""Run every unfinished cell (problem x criterion x method) of a suite file
        (default: the shipped suite, every bundled problem at the paper's criterion and the
        literature's), one JSON record per cell, then write records.json (values and checks),
        timings.json (seconds and provenance) and summary.md. Rerunning skips finished cells,
        so an interrupted run resumes. Exit status 3: a check failed (see summary.md). See
        docs/guide/benchmarks.md.""",
    )
    p.add_argument("file", metavar="SUITE.toml", nargs="?", default=None,
                   help="the suite file (default: the shipped suite; --quick: the quick one)")
    p.add_argument("--quick", action="store_true",
                   help="the shipped quick suite (four small problems, small budgets: minutes)")
    p.add_argument("--marl", action="store_true",
                   help="the shipped MARL suite: BenchMARL's IPPO, MAPPO, QMIX on every bundled "
                   "problem (hours; needs decpomdp[marl]); with --quick: Dec-Tiger and the "
                   "grid at a few thousand steps")
    p.add_argument("--problems", default=None, metavar="NAMES",
                   help="run only these of the suite's problems (comma-separated names; "
                   "their cells are the full suite's, so a later full run resumes from them)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="results folder (default: [suite] out, else results/benchmark/NAME)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: a process pool here (default); ray: Ray tasks, a local Ray or "
                   "the cluster at --address (needs decpomdp[ray])")
    p.add_argument("--address", default=None, metavar="ADDR", help="Ray cluster to join")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="cells run at once (default: the CPU count)")
    p.add_argument("--dry-run", action="store_true",
                   help="list the cells, whether each is done or skipped (and why); run nothing")
    p.add_argument("--report", default=None, metavar="DIR",
                   help="run nothing: write the report of the finished run in DIR "
                   "(--markdown, --figure)")
    p.add_argument("--markdown", default=None, metavar="PATH",
                   help="with --report: the page to write (default DIR/benchmarks.md)")
    p.add_argument("--figure", default=None, metavar="PATH",
                   help="with --report: the figure (default: figures/benchmarks.png beside "
                   "the page)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _spec(args: argparse.Namespace):
    from decpomdp.errors import ConfigError
    from decpomdp.suite import default_suite_path, load_suite, marl_suite_path, quick_suite_path

    if (args.quick or args.marl) and args.file:
        raise ConfigError("give a suite file or --quick / --marl, not both")
    if args.marl:
        path = marl_suite_path(quick=args.quick)
    else:
        path = quick_suite_path() if args.quick else Path(args.file or default_suite_path())
    return only_problems(load_suite(path), args.problems)


def only_problems(spec, names: str | None):
    """``spec`` restricted to the comma-separated problem ``names`` (all when ``None``)."""
    import dataclasses

    from decpomdp.errors import ConfigError

    if names is None:
        return spec
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    known = [p.name for p in spec.problems]
    unknown = [n for n in wanted if n not in known]
    if not wanted or unknown:
        raise ConfigError(f"--problems: {', '.join(unknown) or repr(names)} not among the "
                          f"problems of {spec.path} ({', '.join(known)})")
    return dataclasses.replace(spec, problems=tuple(p for p in spec.problems
                                                    if p.name in wanted))


def run(args: argparse.Namespace) -> int:
    if args.report is not None:
        return _report(args)
    from decpomdp.engine import read_finished
    from decpomdp.suite import cells_of, default_out, run_suite

    spec = _spec(args)
    out = Path(args.out) if args.out else default_out(spec)
    if args.dry_run:
        cells = cells_of(spec)
        done = read_finished(out / "cells", cells)
        rows: list[dict[str, Any]] = [
            {"index": c.index, "problem": c.problem, "criterion": c.criterion,
             "method": c.method, "horizon": c.horizon, "discount": c.discount,
             "done": c.index in done, "skipped": c.skipped, "file": f"cells/{c.filename}"}
            for c in cells
        ]
        if args.json:
            print_json({"suite": spec.name, "out": str(out), "cells": rows})
        else:
            for r in rows:
                state = "done" if r["done"] else "skip" if r["skipped"] else "todo"
                why = f"  ({r['skipped']})" if r["skipped"] else ""
                print(f"{r['index']:4d} {state} {r['problem']} {r['criterion']} "
                      f"{r['method']}{why}")
            print(f"{len(rows)} cells, {len(done)} done, "
                  f"{sum(bool(r['skipped']) for r in rows)} skipped; results in {out}")
        return 0
    command = " ".join(["decpomdp", *sys.argv[1:]]) if sys.argv[1:2] == ["benchmark"] else None
    outcome = run_suite(spec, out, backend=args.backend, workers=args.workers,
                        address=args.address, progress=use_progress(args.quiet),
                        command=command)
    failed = outcome.failed_checks
    if args.json:
        print_json({"suite": spec.name, "out": str(outcome.out), "cells": len(outcome.records),
                    "already_done": outcome.skipped, "ran": outcome.ran,
                    "seconds": outcome.seconds, "checks": len(outcome.checks),
                    "failed_checks": failed,
                    "records": str(outcome.out / "records.json"),
                    "summary": str(outcome.out / "summary.md")})
    else:
        from decpomdp.suite.report import headline

        criterion = outcome.records[0]["criterion"] if outcome.records else None
        if criterion is not None:
            print(headline(outcome.records, outcome.checks, criterion))
        skipped = sum(r["status"] == "skipped" for r in outcome.records)
        print(f"{spec.name}: {len(outcome.records)} cells ({outcome.skipped} already done, "
              f"{outcome.ran} run, {skipped} skipped with a reason) in {outcome.seconds:.1f} s; "
              f"{len(outcome.checks) - len(failed)} of {len(outcome.checks)} checks passed; "
              f"results in {outcome.out} (records.json, timings.json, summary.md)")
    for check in failed:
        print(f"decpomdp benchmark: check failed: {check['problem']} {check['criterion']}: "
              f"{check['check']} ({check['method']}): {check['detail']}", file=sys.stderr)
    return CHECK_FAILED if failed else 0


def _report(args: argparse.Namespace) -> int:
    from decpomdp.errors import ConfigError
    from decpomdp.suite.report import runs_preamble, write_report

    folder = Path(args.report)
    try:
        data = json.loads((folder / "records.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{folder}: no records.json (run decpomdp benchmark --out "
                          f"{folder} first)") from None
    except ValueError as error:
        raise ConfigError(f"{folder / 'records.json'}: not JSON ({error})") from None
    markdown = Path(args.markdown) if args.markdown else folder / "benchmarks.md"
    figure = Path(args.figure) if args.figure else markdown.parent / "figures" / "benchmarks.png"
    figure.parent.mkdir(parents=True, exist_ok=True)
    write_report(data, markdown, figure, preamble=runs_preamble(folder))
    if args.json:
        print_json({"markdown": str(markdown), "figure": str(figure)})
    else:
        print(f"wrote {markdown} and {figure}")
    return 0
