"""``decpomdp reproduce``: the paper's Table 1 and Figure 3 (SPEC 6), with reference rows."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from decpomdp._atomic import atomic_write_text
from decpomdp.commands._common import (
    add_command,
    add_config_options,
    config_from_args,
    print_json,
    to_jsonable,
    use_progress,
)
from decpomdp.errors import ConfigError

if TYPE_CHECKING:
    from decpomdp.evaluation.report import AblationRow

TABLE_FILES = ("table1.md", "table1.csv", "table1.json", "figure3.png", "learning_curves.png")
ABLATION_FILES = ("ablations.md", "ablations.csv", "ablations.json")


def register(sub: argparse._SubParsersAction) -> None:
    from decpomdp.evaluation.report import ProtocolConfig
    from decpomdp.learning import LearnerConfig

    p = add_command(
        sub, "reproduce", run,
        help="reproduce the paper's Table 1 and Figure 3 on paper-grid and dectiger",
        description="""Run the SPEC 6 protocol: per problem, --trials independent learners of
        --steps steps, each tested once for --test-steps steps; print Table 1 beside the
        paper's values and reference rows, and write tables and figures to --out.""",
    )
    from decpomdp.commands.learn import add_preset_option

    add_config_options(p, ProtocolConfig)
    add_config_options(p, LearnerConfig, exclude=("discount",))
    add_preset_option(p)
    p.add_argument(
        "--problems",
        nargs="+",
        default=["paper-grid", "dectiger"],
        metavar="PROBLEM",
        help="problems to run (default: paper-grid dectiger)",
    )
    p.add_argument("--out", default="results", help="output folder (default: results/)")
    p.add_argument("--force", action="store_true", help="overwrite existing result files")
    p.add_argument(
        "--ablations", action="store_true", help="also run the ablation table on the same seeds"
    )
    p.add_argument(
        "--no-cache",
        action="store_true",
        help="recompute the reference rows instead of reading them from the user's cache "
        "(kept per model and settings under $DECPOMDP_CACHE_DIR or ~/.cache/decpomdp)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def _ablation_line(row: AblationRow) -> str:
    """What the progress lines say of an ablation row: its score and time, or its note."""
    if row.summary is None:
        return row.note
    return f"{row.summary} ({row.note or f'{row.seconds:.1f} s'})"


def run(args: argparse.Namespace) -> int:
    from decpomdp.evaluation import figures, report
    from decpomdp.evaluation.report import ProtocolConfig
    from decpomdp.learning import LearnerConfig
    from decpomdp.suite.ablations import run_ablations
    from decpomdp.suite.table1 import reproduce

    protocol = config_from_args(ProtocolConfig, args)
    learner = config_from_args(LearnerConfig, args, discount=protocol.discount)
    if args.preset is not None:  # the preset's fields, overridden by options given explicitly
        import dataclasses

        from decpomdp.learning.config import get_preset

        preset = get_preset(args.preset)
        given = {f.name: getattr(args, f.name) for f in dataclasses.fields(LearnerConfig)
                 if f.name != "discount" and getattr(args, f.name, None) is not None}
        learner = preset.config.replace(**given, discount=protocol.discount)
        if preset.steps is not None and args.steps is None:
            protocol = dataclasses.replace(protocol, steps=preset.steps)
    out = Path(args.out)
    planned = TABLE_FILES + (ABLATION_FILES if args.ablations else ())
    existing = [name for name in planned if (out / name).exists()]
    if existing and not args.force:
        raise ConfigError(
            f"{out}/ already holds {', '.join(existing)}; pass --force to overwrite "
            "or choose another --out"
        )
    progress = use_progress(args.quiet)
    say = (lambda msg: None) if (args.quiet or args.json) else (lambda msg: print(msg, flush=True))
    say(
        f"Reproducing Table 1: {protocol.trials} trials x {protocol.steps} steps per problem, "
        f"seed {protocol.seed}, gamma {protocol.discount}"
    )

    from decpomdp._cache import ResultCache

    rep = reproduce(
        protocol,
        learner,
        problems=args.problems,
        progress=progress,
        on_row=lambda r: say(f"  {r.problem}: {r.learned} ({r.seconds:.1f} s)"),
        cache=ResultCache(enabled=not args.no_cache),
        say=lambda msg: say(f"  computing reference rows, {msg} (cached for later runs)"),
    )
    ablations = None
    if args.ablations:
        say("Ablations (same seeds) ...")
        ablations = run_ablations(
            protocol,
            learner,
            problems=args.problems,
            progress=progress,
            reuse={row.problem: row.scores for row in rep.rows},
            on_row=lambda r: say(f"  {r.problem}, {r.label}: {_ablation_line(r)}"),
        )

    atomic_write_text(out / "table1.md", report.table1_markdown(rep))
    atomic_write_text(out / "table1.csv", report.table1_csv(rep))
    atomic_write_text(out / "table1.json", report.table1_json(rep))
    figures.figure3(rep, out / "figure3.png")
    if protocol.record_curves:
        figures.learning_curves(rep, out / "learning_curves.png")
    if ablations is not None:
        atomic_write_text(out / "ablations.md", report.ablations_markdown(ablations, args.problems))
        atomic_write_text(out / "ablations.csv", report.ablations_csv(ablations))
        atomic_write_text(
            out / "ablations.json",
            json.dumps(to_jsonable([a.to_dict() for a in ablations]), indent=2) + "\n",
        )

    if args.json:
        obj = json.loads(report.table1_json(rep))
        if ablations is not None:
            obj["ablations"] = [a.to_dict() for a in ablations]
        print_json(obj)
        return 0
    print()
    print(report.table1_markdown(rep))
    if ablations is not None:
        print("Ablations (mean ± s.e. [95% CI]):\n")
        print(report.ablations_markdown(ablations, args.problems))
    print(
        f"Wrote {', '.join(str(out / n) for n in planned if (out / n).exists())} "
        f"in {rep.seconds:.1f} s."
    )
    return 0
