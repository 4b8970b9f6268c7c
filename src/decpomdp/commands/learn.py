"""``decpomdp learn PROBLEM``: learn with the natural actor-critic (Melo 2008), then test."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from decpomdp.commands._common import (
    add_command,
    add_config_options,
    add_problem_argument,
    config_from_args,
    non_negative_int,
    positive_int,
    print_json,
    use_progress,
)
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.evaluation.statistics import Summary
from decpomdp.learning import LearnerConfig, learn
from decpomdp.learning.ctde import CtdeConfig
from decpomdp.learning.ctde.config import DEFAULT_STEPS
from decpomdp.problems import load


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "learn", run,
        help="learn policies with the natural actor-critic of Melo (ECAI 2008) and test them",
        description="""Learn TRIALS independent trials of STEPS steps (SPEC 4-5), then test
        each trial's frozen policies for TEST_STEPS steps from b0 (SPEC 6) and report the
        discounted scores.""",
    )
    add_problem_argument(p)
    p.add_argument("--steps", type=non_negative_int, default=None,
                   help="learning steps (default: the preset's, else 10000)")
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
    add_preset_option(p)
    group = p.add_argument_group("the other learners: factored (SPEC 9), ctde (docs/ctde.md)")
    group.add_argument("--learner", choices=("joint", "factored", "ctde"), default="joint",
                       help="joint: the learner of SPEC 4 (default); factored: local and "
                       "pairwise terms on marginal beliefs, for robot-grid (SPEC 9); ctde: "
                       "window policies with a centralized critic (docs/ctde.md)")
    group.add_argument("--interactions", action=argparse.BooleanOptionalAction, default=None,
                       help="factored: pairwise interaction terms (--no-interactions: "
                       "independent learners) (default: True)")
    group.add_argument("--pair-init", dest="pair_init", choices=("reward", "zero"), default=None,
                       help="factored: initial pairwise terms from the interaction reward, "
                       "or 0 (default: reward)")
    group.add_argument("--reward-signal", dest="reward_signal",
                       choices=("shared", "own", "difference"), default=None,
                       help="factored: the shared team reward in each TD error (the paper), "
                       "the robot's own share, or its difference reward r - r_{-k} (beyond the "
                       "paper) (default: shared)")
    add_config_options(p, CtdeConfig, exclude=("beta", "discount", "episode"))
    p.add_argument("--episode-steps", dest="episode", type=positive_int, default=None,
                   help="ctde: steps of each learning episode from b0 (default: 50)")


#: LearnerConfig options the factored learner does not have.
_JOINT_ONLY = ("actor", "schedule", "schedule_scale", "schedule_power", "value_features",
               "tracking", "reward_beliefs", "hat_knots", "entropy_bonus")


def _refuse_joint_only(args: argparse.Namespace, names, learner: str) -> None:
    """A ConfigError for the first of the joint learner's options ``names`` given to
    ``learner``, or for its test options."""
    given = [name for name in names if getattr(args, name, None) is not None]
    if given:
        raise ConfigError(f"--{given[0].replace('_', '-')} applies to the joint learner only "
                          f"(the {learner} learner has no such option)")
    if args.greedy or args.episodes != 1 or args.save:
        raise ConfigError("--greedy, --episodes and --save apply to the joint learner only; "
                          f"the {learner} learner tests each trial once (SPEC 6)")


def run_factored(args: argparse.Namespace, model) -> int:
    """``--learner factored``: learn with :func:`~decpomdp.learning.factored.learn_factored`."""
    from decpomdp.learning.factored import FactoredConfig, learn_factored

    _refuse_joint_only(args, _JOINT_ONLY, "factored")
    config = config_from_args(FactoredConfig, args)
    result = learn_factored(model, config, steps=args.steps, trials=args.trials, seed=args.seed,
                            first_trial=args.first_trial, engine=args.engine,
                            test_steps=args.test_steps)
    return report(args, model, config, result, result.scores, learner="factored")


#: The ctde learner's own options (docs/ctde.md); --beta and --discount are shared.
_CTDE_ONLY = tuple(f.name for f in dataclasses.fields(CtdeConfig)
                   if f.name not in ("beta", "discount"))


def run_ctde(args: argparse.Namespace, model) -> int:
    """``--learner ctde``: learn with :func:`~decpomdp.learning.ctde.learn_ctde`."""
    from decpomdp.learning.ctde import learn_ctde

    _refuse_joint_only(args, [f.name for f in dataclasses.fields(LearnerConfig)
                              if f.name not in ("beta", "discount")], "ctde")
    config = config_from_args(CtdeConfig, args)
    result = learn_ctde(model, config, steps=args.steps, trials=args.trials, seed=args.seed,
                        first_trial=args.first_trial, engine=args.engine,
                        test_steps=args.test_steps, progress=use_progress(args.quiet))
    mean, stderr = summary(result.scores)
    agent_steps = args.steps * args.trials * result.n_agents
    rate = agent_steps / result.seconds if result.seconds > 0 else None
    record = {"problem": model.name, "learner": "ctde", "steps": args.steps,
              "trials": args.trials, "seed": args.seed, "first_trial": args.first_trial,
              "engine": args.engine, "discount": result.discount,
              "test_steps": args.test_steps, "returns": result.scores, "mean": mean,
              "stderr": stderr, "seconds": result.seconds, "agent_steps_per_second": rate,
              "config": config.to_dict(), "windows": result.windows,
              "memories": result.memories}
    if args.json:
        print_json(record)
        return 0
    err = "" if stderr is None else f" ± {stderr:.3f} (s.e.)"
    print(f"{model.name}: {args.trials} trial(s) × {args.steps} steps, ctde learner, "
          f"{args.engine} engine, {result.seconds:.2f} s ({rate or 0:,.0f} agent-steps/s)\n"
          f"  test score ({args.test_steps} steps, gamma {result.discount:g}): {mean:.3f}{err}\n"
          f"  {_memory_line(config, result)}")
    return 0


def _memory_line(config: CtdeConfig, result) -> str:
    """What each agent's memory was: a planner's nodes, belief nodes or windows."""
    nodes = result.memories.tolist()
    if config.planner_init != "off":
        return f"{config.planner_init} memory: {nodes} nodes (the actors started on the " \
               "planner's actions)"
    if config.memory == "belief":
        return f"belief memory: {nodes} nodes"
    return f"windows {result.windows.tolist()} ({nodes} memories)"


def report(args: argparse.Namespace, model, config, result, returns: np.ndarray,
           learner: str | None = None, **extra) -> int:
    """Print the record of a learning run: one JSON object (``--json``) or three lines.

    ``returns``: each trial's test score; ``learner``: ``"factored"`` for the factored
    learner (a ``learner`` key, and said in the text), ``None`` for the joint one; ``extra``:
    the keys that follow ``test_steps`` (the joint learner's ``episodes``, ``greedy``).
    """
    mean, stderr = summary(returns)
    agent_steps = args.steps * args.trials * result.n_agents
    rate = agent_steps / result.seconds if result.seconds > 0 else None
    record = {
        "problem": model.name,
        **({} if learner is None else {"learner": learner}),
        "steps": args.steps,
        "trials": args.trials,
        "seed": args.seed,
        "first_trial": args.first_trial,
        "engine": args.engine,
        "discount": result.discount,
        "test_steps": args.test_steps,
        **extra,
        "returns": returns,
        "mean": mean,
        "stderr": stderr,
        "seconds": result.seconds,
        "agent_steps_per_second": rate,
        "config": config,
        "wins": result.wins,
        "losses": result.losses,
        "impossible_observations": result.impossible,
    }
    if learner is None:
        record["saved"] = args.save
        if args.preset is not None:
            record["preset"] = args.preset
    if result.selection is not None:
        record["selection"] = result.selection
    if args.json:
        print_json(record)
        return 0
    err = "" if stderr is None else f" ± {stderr:.3f} (s.e.)"
    what = "" if learner is None else f"{learner} learner, "
    print(
        f"{model.name}: {args.trials} trial(s) × {args.steps} steps, {what}"
        f"{args.engine} engine, {result.seconds:.2f} s ({rate or 0:,.0f} agent-steps/s)\n"
        f"  test score ({args.test_steps} steps, gamma {result.discount:g}): {mean:.3f}{err}\n"
        f"  WoLF wins/losses: {int(result.wins.sum())}/{int(result.losses.sum())}, "
        f"impossible observations: {int(result.impossible.sum())}"
        + (f"\n  saved to {args.save}" if learner is None and args.save else "")
    )
    return 0


def summary(scores: np.ndarray) -> tuple[float, float | None]:
    """Mean and standard error of per-trial scores (no error bar for one trial)."""
    stats = Summary.of(scores)
    return stats.mean, (stats.stderr if stats.n > 1 else None)


def add_preset_option(parser: argparse.ArgumentParser) -> None:
    """``--preset NAME``: start from a named LearnerConfig (``LearnerConfig.preset``)."""
    from decpomdp.learning.config import PRESETS

    parser.add_argument(
        "--preset", choices=tuple(PRESETS), default=None,
        help="start from a named setting of the learner (paper: SPEC's defaults; the options "
        "given explicitly override its fields; its steps apply when --steps is not given; "
        "docs/fidelity.md)",
    )


def preset_config(args: argparse.Namespace) -> tuple[LearnerConfig, int]:
    """The config and learning steps of ``args``: the preset's, overridden by explicit options."""
    from decpomdp.learning.config import get_preset

    name = getattr(args, "preset", None)
    if name is None:
        steps = 10_000 if args.steps is None else args.steps
        return config_from_args(LearnerConfig, args), steps
    preset = get_preset(name)
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(LearnerConfig)
             if getattr(args, f.name, None) is not None}
    steps = args.steps if args.steps is not None else (preset.steps or 10_000)
    return preset.config.replace(**given), steps


def run(args: argparse.Namespace) -> int:
    model = load(args.problem)
    if getattr(args, "preset", None) is not None and getattr(args, "learner", "joint") != "joint":
        raise ConfigError("--preset applies to the joint learner only")
    if getattr(args, "learner", "joint") == "factored":
        args.steps = 10_000 if args.steps is None else args.steps
        return run_factored(args, model)
    ctde = [k for k in _CTDE_ONLY if getattr(args, k, None) is not None]
    if getattr(args, "learner", "joint") == "ctde":
        args.steps = DEFAULT_STEPS if args.steps is None else args.steps
        return run_ctde(args, model)
    if ctde:
        raise ConfigError(f"--{ctde[0].replace('_', '-')} applies to --learner ctde only")
    if any(getattr(args, k) is not None for k in ("interactions", "pair_init", "reward_signal")):
        raise ConfigError("--interactions, --pair-init and --reward-signal apply to "
                          "--learner factored only")
    config, args.steps = preset_config(args)
    result = learn(model, config, steps=args.steps, trials=args.trials, seed=args.seed,
                   first_trial=args.first_trial, engine=args.engine,
                   progress=use_progress(args.quiet))
    scores = evaluate(model, result, test_steps=args.test_steps, episodes=args.episodes,
                      greedy=args.greedy, engine=args.engine)
    if args.save:
        result.save(args.save)
    return report(args, model, config, result, scores.mean(axis=1), episodes=args.episodes,
                  greedy=args.greedy)
