"""``decpomdp evaluate FILE``: test saved policies (from ``decpomdp learn --save``)."""

from __future__ import annotations

import argparse

from decpomdp.commands._common import non_negative_int, positive_int, print_json
from decpomdp.commands.learn import summary
from decpomdp.evaluation import evaluate
from decpomdp.learning import LearnResult
from decpomdp.problems import load


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="test saved policies (SPEC 6)",
        description="Load policies saved by `decpomdp learn --save FILE`, reload their model "
        "(by the name in the file, or --problem) and test them; a model whose arrays differ "
        "from the one they were learned on is refused.",
    )
    p.add_argument("file", metavar="FILE", help="a .npz written by `decpomdp learn --save`")
    p.add_argument("--problem", default=None,
                   help="the model (bundled name or path; default: the name saved in FILE)")
    p.add_argument("--episodes", type=positive_int, default=1, help="test runs per trial")
    p.add_argument("--test-steps", type=non_negative_int, default=50, help="steps per test run")
    p.add_argument("--greedy", action="store_true", help="test with argmax actions")
    p.add_argument("--seed", type=non_negative_int, default=None,
                   help="testing seed (default: each trial's own testing stream)")
    p.add_argument("--engine", choices=("compiled", "reference"), default="compiled")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    result = LearnResult.load(args.file)
    model = load(args.problem or result.model_name)
    if model.content_hash() != result.model_hash:  # bundled problems: try the saved discount
        model = model.with_discount(result.model_discount)
    result.check_model(model)
    scores = evaluate(model, result, test_steps=args.test_steps, episodes=args.episodes,
                      greedy=args.greedy, seed=args.seed, engine=args.engine)
    returns = scores.mean(axis=1)
    mean, stderr = summary(returns)
    record = {
        "file": args.file,
        "problem": model.name,
        "trials": result.trials,
        "first_trial": result.first_trial,
        "steps": result.steps,
        "seed": result.seed if args.seed is None else args.seed,
        "test_steps": args.test_steps,
        "episodes": args.episodes,
        "greedy": args.greedy,
        "returns": returns,
        "mean": mean,
        "stderr": stderr,
        "config": result.config,
    }
    if args.json:
        print_json(record)
        return 0
    err = "" if stderr is None else f" ± {stderr:.3f} (s.e.)"
    print(f"{model.name}: {result.trials} saved trial(s), test score {mean:.3f}{err} "
          f"({args.test_steps} steps, {args.episodes} run(s) per trial)")
    return 0
