"""``decpomdp bound PROBLEM --horizon H``: the centralized POMDP bracket on the optimal value.

All agents sharing their observations make one POMDP; :func:`decpomdp.planning.pomdp_bound`
brackets its optimal ``H``-step value from ``b0`` by a lower bound (the exact value of a
centralized policy) and an upper bound (on every policy, decentralized ones included).

``--work-limit`` counts point backups (deterministic: the same numbers on every machine),
``--time-limit`` and ``--memory-limit`` are safety stops. A factored (transition-
independent) model is flattened by the bound itself, after its flat size has been
estimated and reserved: one that does not fit the memory budget is refused at once with
the estimate, and a large one announces its size on stderr before it is built.
"""

from __future__ import annotations

import argparse
import math
import sys

from decpomdp.budget import parse_memory
from decpomdp.commands._common import (
    PlannerProgress,
    add_command,
    add_problem_argument,
    print_json,
)
from decpomdp.errors import ConfigError
from decpomdp.problems import load


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "bound", run,
        help="centralized POMDP bound: lower and upper bounds with free communication",
        description="""Bracket the optimal H-step value of the centralized POMDP (every agent
        sees every observation): a point-based lower bound (the exact value of a centralized
        policy) and a fast-informed/sawtooth upper bound, which bounds every decentralized
        policy from above.""",
    )
    add_problem_argument(p)
    p.add_argument("--horizon", type=int, required=True, help="number of steps H >= 1")
    p.add_argument(
        "--discount",
        type=float,
        default=None,
        help="discount in [0, 1] (default: the file's; 1 is allowed for a finite horizon)",
    )
    p.add_argument(
        "--gap",
        type=float,
        default=0.01,
        help="stop when upper - lower <= GAP * |upper| (default 0.01; 0: until they meet)",
    )
    p.add_argument(
        "--work-limit",
        type=int,
        default=None,
        metavar="N",
        help="stop after N point backups (one-step backups of one belief and joint action; "
        "the fast informed bound and its tightening count S A per stage) with the bounds "
        "reached: deterministic, the same result on every machine",
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="stop after this long with the bounds reached (both stay valid; a safety stop "
        "whose result depends on the machine)",
    )
    p.add_argument(
        "--memory-limit",
        default=None,
        metavar="SIZE",
        help="resident memory the run may reach, e.g. 4G or 512M (default: half the machine's)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated beliefs (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _check_args(args: argparse.Namespace) -> int | None:
    """Semantic checks, each failing with one line (exit code 2); returns the memory limit."""
    if args.horizon < 1:
        raise ConfigError(f"--horizon must be >= 1, got {args.horizon}")
    if args.discount is not None and not (0.0 <= args.discount <= 1.0):
        raise ConfigError(f"--discount must lie in [0, 1], got {args.discount}")
    if not (args.gap >= 0.0 and math.isfinite(args.gap)):
        raise ConfigError(f"--gap must be a number >= 0, got {args.gap}")
    if args.time_limit is not None and not (args.time_limit > 0 and math.isfinite(args.time_limit)):
        raise ConfigError(
            f"--time-limit must be a positive number of seconds, got {args.time_limit}"
        )
    if args.work_limit is not None and args.work_limit < 1:
        raise ConfigError(f"--work-limit must be an integer >= 1, got {args.work_limit}")
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    if args.memory_limit is None:
        return None
    try:
        return parse_memory(args.memory_limit)
    except ValueError as error:
        raise ConfigError(f"--memory-limit: {error}") from None


def run(args: argparse.Namespace) -> int:
    from decpomdp.planning.relaxations.pomdp import pomdp_bound

    memory_limit = _check_args(args)
    # not flattened here: the bound estimates the flat size first and refuses what cannot fit
    model = load(args.problem)
    progress = PlannerProgress("decpomdp bound", f"bound {model.name}", args.quiet)
    try:
        result = pomdp_bound(
            model,
            args.horizon,
            discount=args.discount,
            gap=args.gap,
            work_limit=args.work_limit,
            time_limit=args.time_limit,
            memory_limit=memory_limit,
            seed=args.seed,
            progress=progress.update,
        )
    finally:
        progress.close()
    if result.budget is not None:
        spent = (f"{result.work} {result.work_unit} ({result.seconds:.1f} s)"
                 if result.budget == "work" else f"{result.seconds:.1f} s")
        print(
            f"decpomdp bound: the {result.budget} budget ended the run after "
            f"{spent}; the bounds are valid but the gap "
            f"{100 * result.gap:.3g}% is above the target {100 * args.gap:.3g}%",
            file=sys.stderr,
        )
    elif not result.extra.converged:
        print(
            f"decpomdp bound: exploration found nothing left to improve at a gap of "
            f"{100 * result.gap:.3g}% (target {100 * args.gap:.3g}%)",
            file=sys.stderr,
        )
    if args.json:
        print_json(result.to_dict())
        return 0
    state = "converged" if result.extra.converged else "NOT converged"
    print(
        f"{model.name}: centralized POMDP value in [{result.value:.6f}, {result.upper:.6f}] "
        f"for horizon {result.horizon} (discount {result.discount:g}, gap "
        f"{100 * result.gap:.3g}%, {state}, {result.seconds:.2f} s, {result.extra.n_points} points)"
    )
    return 0
