"""``decpomdp bound PROBLEM --horizon H``: the centralized POMDP bracket on the optimal value.

All agents sharing their observations make one POMDP; :func:`decpomdp.planning.pomdp_bound`
brackets its optimal ``H``-step value from ``b0`` by a lower bound (the exact value of a
centralized policy) and an upper bound (on every policy, decentralized ones included).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from decpomdp.budget import parse_memory
from decpomdp.commands._common import add_problem_argument, print_json, use_progress
from decpomdp.errors import ConfigError
from decpomdp.problems import load


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bound",
        help="centralized POMDP bound: lower and upper bounds with free communication",
        description="Bracket the optimal H-step value of the centralized POMDP (every agent "
        "sees every observation): a point-based lower bound (the exact value of a centralized "
        "policy) and a fast-informed/sawtooth upper bound, which bounds every decentralized "
        "policy from above.",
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
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="stop after this long with the bounds reached (both stay valid)",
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
    p.set_defaults(func=run)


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
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    if args.memory_limit is None:
        return None
    try:
        return parse_memory(args.memory_limit)
    except ValueError as error:
        raise ConfigError(f"--memory-limit: {error}") from None


class _Progress:
    """A tqdm status line on stderr (only on a terminal and without --quiet)."""

    def __init__(self, enabled: bool, desc: str):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(desc=desc, leave=False, dynamic_ncols=True, unit="batch")

    def update(self, info: dict[str, Any]) -> None:
        if self.bar is None:
            return
        self.bar.n = info.get("done", self.bar.n)
        self.bar.set_postfix(
            lower=f"{info['lower']:.4f}", upper=f"{info['upper']:.4f}",
            gap=f"{100 * info['gap']:.2f}%", refresh=True,
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(args: argparse.Namespace) -> int:
    from decpomdp.planning.pomdp import pomdp_bound

    memory_limit = _check_args(args)
    model = load(args.problem).flatten()
    progress = _Progress(use_progress(args.quiet), f"bound {model.name}")
    try:
        result = pomdp_bound(
            model,
            args.horizon,
            args.discount,
            gap=args.gap,
            time_limit=args.time_limit,
            memory_limit=memory_limit,
            seed=args.seed,
            progress=progress.update,
        )
    finally:
        progress.close()
    if result.budget is not None:
        print(
            f"decpomdp bound: the {result.budget} budget ended the run after "
            f"{result.seconds:.1f} s; the bounds are valid but the gap "
            f"{100 * result.gap:.3g}% is above the target {100 * args.gap:.3g}%",
            file=sys.stderr,
        )
    elif not result.converged:
        print(
            f"decpomdp bound: exploration found nothing left to improve at a gap of "
            f"{100 * result.gap:.3g}% (target {100 * args.gap:.3g}%)",
            file=sys.stderr,
        )
    if args.json:
        print_json(result.to_dict())
        return 0
    state = "converged" if result.converged else "NOT converged"
    print(
        f"{model.name}: centralized POMDP value in [{result.lower:.6f}, {result.upper:.6f}] "
        f"for horizon {result.horizon} (discount {result.discount:g}, gap "
        f"{100 * result.gap:.3g}%, {state}, {result.seconds:.2f} s, {result.n_points} points)"
    )
    return 0
