"""``decpomdp plan PROBLEM``: optimal finite-horizon policies, JESP, MBDP, or controllers.

``--horizon H`` plans a deterministic joint policy for ``H`` stages (``--method
exact`` GMAA*-ICE, ``jesp``, ``bruteforce`` or ``mbdp``), within ``--time-limit`` and
``--memory-limit``; ``--controller-size N`` optimises
stochastic ``N``-node controllers per agent for the infinite-horizon discounted
problem and reports their value and their 50-step discounted score.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from decpomdp.commands._common import add_problem_argument, print_json, use_progress
from decpomdp.errors import ConfigError
from decpomdp.problems import load

METHODS = ("exact", "jesp", "bruteforce", "mbdp")
HEURISTICS = ("auto", "qbg", "qpomdp", "qmdp")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan",
        help="plan: exact finite-horizon policies (GMAA*-ICE), JESP, brute force, MBDP, or "
        "controllers",
        description="Finite horizon: --horizon H [--method exact|jesp|bruteforce|mbdp]. Infinite "
        "horizon: --controller-size N (stochastic finite-state controllers, discount < 1).",
    )
    add_problem_argument(p)
    p.add_argument("--horizon", type=int, default=None, help="number of stages H >= 1")
    p.add_argument(
        "--controller-size",
        type=int,
        default=None,
        metavar="N",
        help="optimise N-node stochastic controllers per agent (infinite horizon) instead",
    )
    p.add_argument("--method", default="exact", help=f"one of {', '.join(METHODS)} (default exact)")
    p.add_argument(
        "--heuristic",
        default="auto",
        help=f"GMAA* heuristic, one of {', '.join(HEURISTICS)} (default auto)",
    )
    p.add_argument(
        "--discount",
        type=float,
        default=None,
        help="discount in [0, 1] (default: the file's; 1: the literature's undiscounted values)",
    )
    p.add_argument(
        "--seed", type=int, default=0,
        help="seed for JESP / controller restarts and MBDP's belief sampling (default 0)",
    )
    p.add_argument("--restarts", type=int, default=None, help="random restarts (JESP, controllers)")
    p.add_argument(
        "--iterations", type=int, default=None, help="gradient steps per controller restart"
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="stop the search after this long with the best policy and bound found",
    )
    p.add_argument(
        "--memory-limit",
        default=None,
        metavar="SIZE",
        help="memory budget such as 4G or 512M (default: half of this machine's memory); "
        "when reached, stop with the best policy and bound found",
    )
    p.add_argument(
        "--max-trees",
        type=int,
        default=5,
        metavar="K",
        help="mbdp: policy trees kept per agent per stage (default 5)",
    )
    p.add_argument(
        "--imbdp-observations",
        type=int,
        default=None,
        metavar="M",
        help="mbdp: search only the M most likely observations per agent (IMBDP; default all)",
    )
    p.add_argument("--save", default=None, metavar="FILE", help="write the policy as JSON")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace) -> None:
    """Semantic checks, each failing with one line (exit code 2)."""
    if (args.horizon is None) == (args.controller_size is None):
        raise ConfigError("give exactly one of --horizon H or --controller-size N")
    if args.horizon is not None and args.horizon < 1:
        raise ConfigError(f"--horizon must be >= 1, got {args.horizon}")
    if args.controller_size is not None and args.controller_size < 1:
        raise ConfigError(f"--controller-size must be >= 1, got {args.controller_size}")
    if args.method not in METHODS:
        raise ConfigError(f"--method must be one of {', '.join(METHODS)}, got {args.method!r}")
    if args.heuristic not in HEURISTICS:
        raise ConfigError(
            f"--heuristic must be one of {', '.join(HEURISTICS)}, got {args.heuristic!r}"
        )
    if args.discount is not None and not (0.0 <= args.discount <= 1.0):
        raise ConfigError(f"--discount must lie in [0, 1], got {args.discount}")
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    for name in ("restarts", "iterations"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise ConfigError(f"--{name} must be >= 1, got {value}")
    if args.time_limit is not None and not (args.time_limit > 0 and math.isfinite(args.time_limit)):
        raise ConfigError(
            f"--time-limit must be a positive number of seconds, got {args.time_limit}"
        )
    if args.max_trees < 1:
        raise ConfigError(f"--max-trees must be >= 1, got {args.max_trees}")
    if args.imbdp_observations is not None and args.imbdp_observations < 1:
        raise ConfigError(f"--imbdp-observations must be >= 1, got {args.imbdp_observations}")
    args.memory_limit_bytes = None
    if args.memory_limit is not None:
        from decpomdp.budget import parse_memory

        try:
            args.memory_limit_bytes = parse_memory(args.memory_limit)
        except ValueError as error:
            raise ConfigError(f"--memory-limit: {error}") from None


class _Progress:
    """A tqdm status line on stderr (only when it is a terminal and --quiet is off)."""

    def __init__(self, enabled: bool, desc: str, total: int | None = None):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, leave=False, dynamic_ncols=True)

    def update(self, info: dict[str, Any]) -> None:
        if self.bar is None:
            return
        if "done" in info:
            self.bar.n = info["done"]
        self.bar.set_postfix(
            {
                k: (f"{v:.4g}" if isinstance(v, float) else v)
                for k, v in info.items()
                if k != "done"
            },
            refresh=True,
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(args: argparse.Namespace) -> int:
    _check_args(args)
    model = load(args.problem).flatten()
    progress = _Progress(use_progress(args.quiet), f"plan {model.name}")
    try:
        if args.controller_size is not None:
            return _run_controllers(args, model, progress)
        return _run_horizon(args, model, progress)
    finally:
        progress.close()


def _run_horizon(args: argparse.Namespace, model, progress: _Progress) -> int:
    from decpomdp.planning import brute_force, gmaa_ice, jesp

    if args.method == "exact":
        result = gmaa_ice(
            model,
            args.horizon,
            args.discount,
            heuristic=args.heuristic,
            time_limit=args.time_limit,
            memory_limit=args.memory_limit_bytes,
            progress=progress.update,
        )
    elif args.method == "jesp":
        result = jesp(
            model,
            args.horizon,
            args.discount,
            restarts=args.restarts or 10,
            rng=args.seed,
            time_limit=args.time_limit,
            memory_limit=args.memory_limit_bytes,
        )
    elif args.method == "mbdp":
        from decpomdp.planning.mbdp import mbdp

        result = mbdp(
            model,
            args.horizon,
            args.discount,
            args.max_trees,
            max_observations=args.imbdp_observations,
            rng=args.seed,
            time_limit=args.time_limit,
            memory_limit=args.memory_limit_bytes,
            progress=progress.update,
        )
    else:
        result = brute_force(
            model,
            args.horizon,
            args.discount,
            time_limit=args.time_limit,
            memory_limit=args.memory_limit_bytes,
        )
    record: dict[str, Any] = {
        "problem": model.name,
        "method": result.method,
        "horizon": result.horizon,
        "discount": result.discount,
        "value": result.value,
        "optimal": result.optimal,
        "upper_bound": result.upper_bound,
        "seconds": result.seconds,
        "budget": result.budget,
    }
    if result.method == "jesp":
        record["restarts"] = result.stats["restarts"]
        record["seed"] = args.seed
    if result.method == "mbdp":
        record["max_trees"] = result.max_trees
        record["max_observations"] = result.max_observations
        record["seed"] = args.seed
    if args.save:
        from decpomdp.planning import save_policy

        save_policy(
            args.save,
            {**record, "model_hash": model.content_hash(), "policy": result.policy.to_dict()},
        )
    _report_budget(result.budget, record.get("upper_bound"))
    if args.json:
        print_json(record)
        return 0
    line = (
        f"{model.name}: {result.method} value {result.value:.6f} for horizon {result.horizon} "
        f"(discount {result.discount:g}, {result.seconds:.2f} s"
    )
    if result.method == "jesp":
        line += f", best of {result.stats['restarts']} restarts, not proven optimal)"
    elif result.method == "mbdp" and result.budget is None:
        line += f", {result.max_trees} trees per agent per stage, not proven optimal)"
    elif result.optimal:
        line += ", optimal)"
    else:
        line += (
            f"); the {result.budget or 'time'} limit stopped the search: NOT proven optimal"
        )
        if math.isfinite(result.upper_bound):
            line += f", the optimum is at most {result.upper_bound:.6f}"
    print(line)
    if args.save:
        print(f"policy written to {args.save}")
    return 0


def _run_controllers(args: argparse.Namespace, model, progress: _Progress) -> int:
    from decpomdp.planning import optimize_controllers

    # TODO(issue 14): drop once planning.controllers raises ConfigError itself (same messages)
    gamma = model.discount if args.discount is None else args.discount
    if not 0.0 <= gamma < 1.0:
        raise ConfigError(
            f"controllers need a discount in [0, 1), got {gamma} (pass --discount 0.95)"
        )
    if model.n_agents != 2:
        raise ConfigError(
            f"finite-state controllers are implemented for two agents; {model.name!r} has "
            f"{model.n_agents}"
        )
    kwargs: dict[str, Any] = {
        "discount": args.discount,
        "seed": args.seed,
        "time_limit": args.time_limit,
        "memory_limit": args.memory_limit_bytes,
    }
    if args.restarts is not None:
        kwargs["restarts"] = args.restarts
    if args.iterations is not None:
        kwargs["iterations"] = args.iterations
    result = optimize_controllers(model, args.controller_size, progress=progress.update, **kwargs)
    record = {
        "problem": model.name,
        "method": "controllers",
        "n_nodes": result.n_nodes,
        "discount": result.discount,
        "value": result.value,
        "score50": result.score(50),
        "restarts": result.restarts,
        "seed": args.seed,
        "seconds": result.seconds,
        "budget": result.budget,
    }
    if args.save:
        from decpomdp.planning import save_policy

        save_policy(
            args.save,
            {**record, "model_hash": model.content_hash(), "controllers": result.to_dict()},
        )
    _report_budget(result.budget, None)
    if args.json:
        print_json(record)
        return 0
    print(
        f"{model.name}: {result.n_nodes}-node controllers, infinite-horizon value "
        f"{result.value:.4f}, 50-step discounted score {record['score50']:.4f} "
        f"(discount {result.discount:g}, best of {result.restarts} restarts, "
        f"{result.seconds:.1f} s)"
    )
    if args.save:
        print(f"controllers written to {args.save}")
    return 0


def _report_budget(budget: str | None, upper_bound: float | None) -> None:
    """The one stderr line that says a budget ended the run (the result is still printed)."""
    if budget is None:
        return
    import sys

    bound = ""
    if upper_bound is not None and math.isfinite(upper_bound):
        bound = f"; the optimum is at most {upper_bound:.6g}"
    print(
        f"decpomdp plan: the {budget} budget ran out; reporting the best policy found so far "
        f"(not proven optimal{bound})",
        file=sys.stderr,
    )
