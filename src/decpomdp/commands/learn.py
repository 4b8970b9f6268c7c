"""``decpomdp learn PROBLEM``: learn with the natural actor-critic (Melo 2008), then test."""

from __future__ import annotations

import argparse

import numpy as np

from decpomdp.commands._common import (
    add_config_options,
    add_problem_argument,
    config_from_args,
    non_negative_int,
    positive_int,
    print_json,
    use_progress,
)
from decpomdp.evaluation import evaluate
from decpomdp.evaluation.statistics import Summary
from decpomdp.learning import LearnerConfig, learn
from decpomdp.problems import load


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "learn",
        help="learn policies with the natural actor-critic of Melo (ECAI 2008) and test them",
        description="Learn TRIALS independent trials of STEPS steps (SPEC 4-5), then test each "
        "trial's frozen policies for TEST_STEPS steps from b0 (SPEC 6) and report the "
        "discounted scores.",
    )
    add_problem_argument(p)
    p.add_argument("--steps", type=non_negative_int, default=10_000, help="learning steps")
    p.add_argument("--trials", type=positive_int, default=1, help="independent trials")
    p.add_argument("--seed", type=non_negative_int, default=0, help="run seed (trial i: child i)")
    p.add_argument("--first-trial", type=non_negative_int, default=0,
                   help="index of the first trial (rerun trial i alone with --first-trial i)")
    p.add_argument("--engine", choices=("compiled", "reference"), default="compiled",
                   help="Numba kernels (parallel over trials) or the plain NumPy reference")
    p.add_argument("--test-steps", type=non_negative_int, default=50, help="steps per test run")
    p.add_argument("--episodes", type=positive_int, default=1, help="test runs per trial")
    p.add_argument("--greedy", action="store_true", help="test with argmax actions")
    p.add_argument("--save", metavar="FILE", default=None, help="save the policies (.npz)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_config_options(p, LearnerConfig)
    p.set_defaults(func=run)


def summary(scores: np.ndarray) -> tuple[float, float | None]:
    """Mean and standard error of per-trial scores (no error bar for one trial)."""
    stats = Summary.of(scores)
    return stats.mean, (stats.stderr if stats.n > 1 else None)


def run(args: argparse.Namespace) -> int:
    model = load(args.problem)
    config = config_from_args(LearnerConfig, args)
    result = learn(model, config, steps=args.steps, trials=args.trials, seed=args.seed,
                   first_trial=args.first_trial, engine=args.engine,
                   progress=use_progress(args.quiet))
    scores = evaluate(model, result, test_steps=args.test_steps, episodes=args.episodes,
                      greedy=args.greedy, engine=args.engine)
    returns = scores.mean(axis=1)
    mean, stderr = summary(returns)
    agent_steps = args.steps * args.trials * result.n_agents
    rate = agent_steps / result.seconds if result.seconds > 0 else None
    if args.save:
        result.save(args.save)
    record = {
        "problem": model.name,
        "steps": args.steps,
        "trials": args.trials,
        "seed": args.seed,
        "first_trial": args.first_trial,
        "engine": args.engine,
        "discount": result.discount,
        "test_steps": args.test_steps,
        "episodes": args.episodes,
        "greedy": args.greedy,
        "returns": returns,
        "mean": mean,
        "stderr": stderr,
        "seconds": result.seconds,
        "agent_steps_per_second": rate,
        "config": config,
        "wins": result.wins,
        "losses": result.losses,
        "impossible_observations": result.impossible,
        "saved": args.save,
    }
    if args.json:
        print_json(record)
        return 0
    err = "" if stderr is None else f" ± {stderr:.3f} (s.e.)"
    print(
        f"{model.name}: {args.trials} trial(s) × {args.steps} steps, {args.engine} engine, "
        f"{result.seconds:.2f} s ({rate or 0:,.0f} agent-steps/s)\n"
        f"  test score ({args.test_steps} steps, gamma {result.discount:g}): {mean:.3f}{err}\n"
        f"  WoLF wins/losses: {int(result.wins.sum())}/{int(result.losses.sum())}, "
        f"impossible observations: {int(result.impossible.sum())}"
        + (f"\n  saved to {args.save}" if args.save else "")
    )
    return 0
