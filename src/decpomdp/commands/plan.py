"""``decpomdp plan PROBLEM``: any registered planner (SPEC 10), by name.

``--horizon H --method NAME`` runs the planner ``NAME`` of
:data:`decpomdp.planning.PLANNERS` (without ``--method``: FB-HSVI ``fbhsvi``, the best
exact planner, with its defaults; GMAA*-ICE ``exact``, ``jesp``, ``bruteforce``,
``mbdp``, ``controllers``, the centralized ``bound``, the finite-horizon ``mmdp``)
within ``--work-limit`` (deterministic), ``--time-limit`` and ``--memory-limit``
(safety stops); ``--controller-size N`` alone optimises stochastic ``N``-node
controllers for the infinite-horizon discounted problem and reports their value and
their 50-step discounted score. The command is one loop over the registry: each
planner's own options are built from :attr:`Planner.options`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from decpomdp.commands._common import (
    PlannerProgress,
    add_command,
    add_problem_argument,
    print_json,
)
from decpomdp.errors import ConfigError
from decpomdp.planning.registry import DEFAULT_METHOD, OPTIONS, PLANNERS, get_planner
from decpomdp.problems import load

METHODS = tuple(PLANNERS)


def register(sub: argparse._SubParsersAction) -> None:
    lines = "; ".join(f"{p.name}: {p.summary}" for p in PLANNERS.values())
    p = add_command(
        sub, "plan", run,
        help="plan with any registered method: exact (GMAA*-ICE), fbhsvi (occupancy-state "
        "HSVI), jesp, periodic (JESP in periods on the clock), bruteforce, mbdp, controllers, "
        "bound, mmdp",
        description=f"""Finite horizon: --horizon H [--method NAME]. Infinite horizon:
        --controller-size N alone (stochastic finite-state controllers, discount < 1).
        Methods: {lines}.""",
    )
    add_problem_argument(p)
    p.add_argument("--horizon", type=int, default=None, help="number of stages H >= 1")
    p.add_argument("--method", default=None,
                   help=f"one of {', '.join(METHODS)} (default {DEFAULT_METHOD}, the best exact "
                   "planner; controllers when --controller-size is given)")
    p.add_argument(
        "--discount",
        type=float,
        default=None,
        help="discount in [0, 1] (default: the file's; 1: the literature's undiscounted values)",
    )
    p.add_argument(
        "--seed", type=int, default=0,
        help="seed of the randomized planners (JESP and controller restarts, MBDP's belief "
        "sampling, the bound's exploration; default 0)",
    )
    for option in OPTIONS:
        used = [q.name for q in PLANNERS.values() if option in q.options]
        p.add_argument(option.cli_flag, dest=option.dest, type=option.type, default=None,
                       metavar=option.metavar, help=f"{option.help} [{', '.join(used)}]",
                       choices=option.choices or None)
    p.add_argument(
        "--work-limit",
        type=int,
        default=None,
        metavar="UNITS",
        help="deterministic budget in the method's own units of work (BG solutions, "
        "best responses, belief backups, evaluations, ...): the same result on any "
        "machine; when spent, stop with the best policy and bound found",
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="safety stop: after this long, stop with the best policy and bound found (the "
        "result then depends on the machine, and says so)",
    )
    p.add_argument(
        "--memory-limit",
        default=None,
        metavar="SIZE",
        help="memory budget such as 4G or 512M (default: half of this machine's memory); "
        "when reached, stop with the best policy and bound found",
    )
    p.add_argument("--save", default=None, metavar="FILE", help="write the policy as JSON")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _check_args(args: argparse.Namespace) -> None:
    """Semantic checks, each failing with one line (exit code 2)."""
    if args.method is None:
        args.method = DEFAULT_METHOD if args.controller_size is None else "controllers"
    if args.method not in METHODS:
        raise ConfigError(f"--method must be one of {', '.join(METHODS)}, got {args.method!r}")
    planner = PLANNERS[args.method]
    if args.horizon is None and not (planner.infinite_horizon and args.controller_size):
        raise ConfigError("give exactly one of --horizon H or --controller-size N")
    if args.horizon is not None and args.horizon < 1:
        raise ConfigError(f"--horizon must be >= 1, got {args.horizon}")
    if args.discount is not None and not (0.0 <= args.discount <= 1.0):
        raise ConfigError(f"--discount must lie in [0, 1], got {args.discount}")
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    for option in OPTIONS:
        value = getattr(args, option.dest)
        if value is None:
            continue
        if option.type is int and value < 1:
            raise ConfigError(f"{option.cli_flag} must be >= 1, got {value}")
        if option not in planner.options:
            # earlier releases ignored such options silently: say so, and go on
            users = [q.name for q in PLANNERS.values() if option in q.options]
            print(f"decpomdp plan: {option.cli_flag} applies to --method "
                  f"{' or '.join(users)}, not {args.method}; ignored", file=sys.stderr)
            setattr(args, option.dest, None)
            continue
    if args.work_limit is not None and args.work_limit < 1:
        raise ConfigError(f"--work-limit must be >= 1, got {args.work_limit}")
    if args.time_limit is not None and not (args.time_limit > 0 and math.isfinite(args.time_limit)):
        raise ConfigError(
            f"--time-limit must be a positive number of seconds, got {args.time_limit}"
        )
    args.memory_limit_bytes = None
    if args.memory_limit is not None:
        from decpomdp.budget import parse_memory

        try:
            args.memory_limit_bytes = parse_memory(args.memory_limit)
        except ValueError as error:
            raise ConfigError(f"--memory-limit: {error}") from None


def run(args: argparse.Namespace) -> int:
    _check_args(args)
    model = load(args.problem)
    planner = get_planner(args.method)
    options = {o.name: getattr(args, o.dest) for o in planner.options
               if getattr(args, o.dest) is not None}
    progress = PlannerProgress("decpomdp plan", f"plan {model.name} ({planner.name})", args.quiet)
    try:
        result = planner.function(
            model,
            args.horizon,
            discount=args.discount,
            seed=args.seed,
            work_limit=args.work_limit,
            time_limit=args.time_limit,
            memory_limit=args.memory_limit_bytes,
            progress=progress.update,
            **options,
        )
    finally:
        progress.close()
    record: dict[str, Any] = {"problem": model.name, **result.to_dict()}
    record.setdefault("seed", args.seed)
    if args.save:
        _save(args.save, result, record, model)
    _report_budget(result.budget, result.upper)
    if args.json:
        print_json(record)
        return 0
    print(_line(model.name, result))
    if args.save:
        print(f"policy written to {args.save}")
    return 0


def _save(path: str, result: Any, record: dict[str, Any], model: Any) -> None:
    """The policy file: its kind's record (``decpomdp evaluate`` reads it) and the plan keys."""
    from decpomdp._atomic import atomic_write_text
    from decpomdp._json import to_jsonable
    from decpomdp.planning.policies.acting import policy_record

    saved = {**record, **policy_record(result.policy, model)}
    atomic_write_text(path, json.dumps(to_jsonable(saved), indent=1) + "\n")


def _line(name: str, result: Any) -> str:
    """The one line a plan prints."""
    horizon = "the infinite horizon" if result.horizon is None else f"horizon {result.horizon}"
    line = (
        f"{name}: {result.method} value {result.value:.6f} for {horizon} "
        f"(discount {result.discount:g}, {result.seconds:.2f} s"
    )
    upper = result.upper
    if result.optimal:
        return line + ", optimal)"
    if result.budget is not None:
        line += f"); the {result.budget} limit stopped the search: NOT proven optimal"
        return line + (f", the optimum is at most {upper:.6f}" if math.isfinite(upper) else "")
    line += ", not proven optimal"
    if math.isfinite(upper):
        line += f"; the optimum is at most {upper:.6f}"
    return line + ")"


def _report_budget(budget: str | None, upper_bound: float | None) -> None:
    """The one stderr line that says a budget ended the run (the result is still printed)."""
    if budget is None:
        return
    bound = ""
    if upper_bound is not None and math.isfinite(upper_bound):
        bound = f"; the optimum is at most {upper_bound:.6g}"
    print(
        f"decpomdp plan: the {budget} budget ran out; reporting the best policy found so far "
        f"(not proven optimal{bound})",
        file=sys.stderr,
    )
