"""``decpomdp mmdp PROBLEM``: the optimal value of the underlying fully observable MMDP."""

from __future__ import annotations

import argparse
import time

from decpomdp.commands._common import add_problem_argument, print_json
from decpomdp.errors import ConfigError
from decpomdp.planning import solve_mmdp
from decpomdp.problems import load


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "mmdp",
        help="value iteration on the underlying MMDP (centralized, fully observable bound)",
        description="Solve the MMDP (joint state observed by a central controller) by value "
        "iteration to a sup-norm error below 1e-10 and print b0 @ V*.",
    )
    add_problem_argument(p)
    p.add_argument(
        "--discount", type=float, default=None, help="discount in [0, 1) (default: the file's)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    model = load(args.problem)
    discount = model.discount if args.discount is None else args.discount
    if not 0.0 <= discount < 1.0:
        # TODO(issue 14): drop once planning.mmdp raises ConfigError itself (same message)
        raise ConfigError(
            f"the MMDP value needs a discount in [0, 1), got {discount} "
            "(pass discount=0.95, or --discount on the command line)"
        )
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
