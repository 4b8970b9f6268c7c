"""``decpomdp evaluate FILE``: test saved policies of any kind.

A ``.npz`` file holds learned policies (``decpomdp learn --save``): every trial
is tested once (``--episodes`` runs each) on its own testing stream, as in the
reproduction. Any other file is a JSON policy file (``decpomdp plan --save``,
:func:`decpomdp.planning.policies.acting.save_policy_file`): policy trees, controllers,
MBDP policies, counting controllers; it is run ``--episodes`` times (default
2,000) through the one simulator, seeded by ``--seed`` (default 0).
"""

from __future__ import annotations

import argparse

from decpomdp.commands._common import add_command, non_negative_int, positive_int, print_json
from decpomdp.commands.learn import summary
from decpomdp.evaluation import evaluate
from decpomdp.learning import LearnResult
from decpomdp.problems import load


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "evaluate", run,
        help="test saved policies (SPEC 6)",
        description="""Load policies saved by `decpomdp learn --save FILE`, reload their model
        (by the name in the file, or --problem) and test them; a model whose arrays differ from
        the one they were learned on is refused.""",
    )
    p.add_argument("file", metavar="FILE",
                   help="a .npz written by `decpomdp learn --save`, or a JSON policy file")
    p.add_argument("--problem", default=None,
                   help="the model (bundled name or path; default: the name saved in FILE)")
    p.add_argument("--episodes", type=positive_int, default=None,
                   help="test runs per trial (default 1; JSON policy files: 2000 runs)")
    p.add_argument("--discount", type=float, default=None,
                   help="discount of the score (default: the learner's; JSON policies: the one "
                   "they were planned for, else the model's)")
    p.add_argument("--test-steps", type=non_negative_int, default=50, help="steps per test run")
    p.add_argument("--greedy", action="store_true", help="test with argmax actions")
    p.add_argument("--seed", type=non_negative_int, default=None,
                   help="testing seed (default: each trial's own testing stream)")
    p.add_argument("--engine", choices=("compiled", "reference"), default="compiled")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    if not str(args.file).endswith(".npz"):
        return _run_policy_file(args)
    if args.episodes is None:
        args.episodes = 1
    result = LearnResult.load(args.file)
    model = load(args.problem or result.model_name)
    if model.content_hash() != result.model_hash:  # bundled problems: try the saved discount
        model = model.with_discount(result.model_discount)
    result.check_model(model)
    scores = evaluate(model, result, test_steps=args.test_steps, episodes=args.episodes,
                      greedy=args.greedy, seed=args.seed, engine=args.engine,
                      discount=args.discount)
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


def _run_policy_file(args: argparse.Namespace) -> int:
    """Evaluate a JSON policy file (any kind of :mod:`decpomdp.planning.policies.acting`)."""
    import json

    from decpomdp.errors import ConfigError
    from decpomdp.planning.policies.acting import policy_from_record, record_kind
    from decpomdp.statistics import Summary

    try:
        with open(args.file) as handle:
            record = json.load(handle)
    except ValueError as error:
        raise ConfigError(f"{args.file}: neither a .npz of learned policies nor a JSON policy "
                          f"file ({error})") from None
    kind = record_kind(record) if isinstance(record, dict) else None
    if kind is None:
        raise ConfigError(f"{args.file}: not a policy file (no 'kind', 'policy' or "
                          "'controllers' entry)")
    name = args.problem or record.get("model") or record.get("problem")
    if name is None:
        raise ConfigError(f"{args.file}: the file names no model; pass --problem")
    model = load(name)
    if record.get("model_hash") not in (None, model.content_hash()) and "discount" in record:
        model = model.with_discount(record["discount"])  # saved at another discount
    policy = policy_from_record(record, model)
    episodes = 2000 if args.episodes is None else args.episodes
    seed = 0 if args.seed is None else args.seed
    # the discount the policy was planned for (plan --save records it), else the model's
    gamma = args.discount if args.discount is not None else record.get("discount", model.discount)
    scores = evaluate(model, policy, test_steps=args.test_steps, episodes=episodes, seed=seed,
                      discount=gamma)[0]
    stats = Summary.of(scores)
    out = {
        "file": args.file,
        "kind": kind,
        "problem": model.name,
        "test_steps": args.test_steps,
        "episodes": episodes,
        "seed": seed,
        "discount": gamma,
        "mean": stats.mean,
        "stderr": stats.stderr,
        "ci95": list(stats.ci95),
    }
    if args.json:
        print_json(out)
        return 0
    print(f"{model.name}: {kind} policy, test score {stats} over {episodes} runs of "
          f"{args.test_steps} steps (discount {gamma:g}, seed {seed})")
    return 0
