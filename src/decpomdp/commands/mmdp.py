"""``decpomdp mmdp PROBLEM``: the optimal value of the underlying fully observable MMDP.

Without ``--horizon``, the infinite-horizon discounted value by value iteration; with
``--horizon H``, the finite-horizon value ``b0 @ V_0`` of backward induction over ``H``
stages (Table 1's MMDP column, :func:`decpomdp.planning.finite_horizon_mmdp`).
"""

from __future__ import annotations

import argparse
import time

from decpomdp.commands._common import add_command, add_problem_argument, print_json
from decpomdp.errors import ConfigError
from decpomdp.planning import solve_mmdp
from decpomdp.problems import load


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "mmdp", run,
        help="value iteration on the underlying MMDP (centralized, fully observable bound)",
        description="""Solve the MMDP (joint state observed by a central controller) by value
        iteration to a sup-norm error below 1e-10 and print b0 @ V*; with --horizon H, by
        backward induction over H stages (the finite-horizon value of Table 1).""",
    )
    add_problem_argument(p)
    p.add_argument(
        "--discount", type=float, default=None,
        help="discount in [0, 1) (default: the file's; [0, 1] with --horizon)",
    )
    p.add_argument(
        "--horizon", type=int, default=None, metavar="H",
        help="finite horizon H >= 1: the value of sum_{t<H} gamma^t r_t (default: infinite)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    model = load(args.problem)
    if args.horizon is not None:
        return _run_finite(args, model)
    start = time.perf_counter()
    solution = solve_mmdp(model, discount=args.discount)
    seconds = time.perf_counter() - start
    record = {
        "problem": model.name,
        "value": solution.value,
        "discount": solution.discount,
        "iterations": solution.iterations,
        "residual": solution.residual,
        "seconds": seconds,
    }
    if args.json:
        print_json(record)
    else:
        print(
            f"{model.name}: MMDP optimal value {solution.value:.6f} from b0 "
            f"(discount {solution.discount:g}, {solution.iterations} sweeps, {seconds:.3f} s)"
        )
    return 0


def _run_finite(args: argparse.Namespace, model) -> int:
    from decpomdp.planning import finite_horizon_mmdp

    if args.horizon < 1:
        raise ConfigError(f"--horizon must be >= 1, got {args.horizon}")
    if args.discount is not None and not 0.0 <= args.discount <= 1.0:
        raise ConfigError(f"--discount must lie in [0, 1], got {args.discount}")
    result = finite_horizon_mmdp(model, args.horizon, discount=args.discount)
    record = {
        "problem": model.name,
        "value": result.value,
        "discount": result.discount,
        "horizon": result.horizon,
        "seconds": result.seconds,
    }
    if args.json:
        print_json(record)
    else:
        print(
            f"{model.name}: MMDP optimal {args.horizon}-step value {result.value:.6f} from b0 "
            f"(discount {result.discount:g}, {result.seconds:.3f} s)"
        )
    return 0
