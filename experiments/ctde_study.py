"""The ``ctde`` learner's pre-registered study (docs/ctde.md): the pick, then the headline.

The candidates, seeds, rule and hypotheses are docs/ctde.md's pre-registration; this
script only runs them. Three registrations, ``first``, ``second`` and ``third`` (the
belief memory); stages (each
resumable: a finished cell file is kept)::

    python experiments/ctde_study.py pick     --study first --out results/ctde
    python experiments/ctde_study.py headline --study first --out results/ctde
    python experiments/ctde_study.py report   --study first --out results/ctde \
        --write docs/data/ctde/first.json
    python experiments/ctde_study.py explore  --study second \
        --write docs/data/ctde/exploration.json

``explore`` reruns the exploratory runs that the second registration discloses (seed 777,
``dectiger`` and ``paper-grid`` only; :data:`EXPLORATION`). ``planner`` runs the learner
started from MBDP (:data:`PLANNER_START`, not a registration: the option that docs/ctde.md's
"Starting from a planner" describes) on every problem at the headline's seed, trials and
budget, and writes its record::

    python experiments/ctde_study.py planner --out results/ctde \
        --write docs/data/ctde/planner.json

A cell file ``OUT/<study>/<stage>/<problem>--<cell>.json`` holds every trial's test score,
the summary, the normalised score and the seconds.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp._atomic import atomic_write_text  # noqa: E402
from decpomdp._provenance import provenance  # noqa: E402
from decpomdp.errors import ConfigError  # noqa: E402
from decpomdp.learning.ctde import CtdeConfig, learn_ctde  # noqa: E402
from decpomdp.statistics import Summary  # noqa: E402
from decpomdp.suite.report import (  # noqa: E402
    best_decentralized,
    decentralized_rows,
    group_rows,
)

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "docs" / "data" / "suite" / "records.json"
DISCOUNT, TEST_STEPS = 0.95, 50
HEADLINE_SEED, HEADLINE_TRIALS = 0, 2000
TIE = 0.001
#: Per registration: learning steps per trial, the pick's seed and trials.
STUDIES = {"first": {"steps": 10_000, "pick_seed": 9400, "pick_trials": 200},
           "second": {"steps": 100_000, "pick_seed": 9401, "pick_trials": 100},
           "third": {"steps": 100_000, "pick_seed": 9402, "pick_trials": 100}}


#: The start from a planner that the ``planner`` stage runs: the second registration's
#: defaults (``CtdeConfig()``) with MBDP's policy as the memory and the actors' start, at
#: the third registration's budget per trial.
PLANNER_START = {"config": {"planner_init": "mbdp", "planner_size": 5}, "steps": 100_000}

EXPLORE_SEED = 777
#: The exploratory runs before the second registration, as they were run: ``(group,
#: problem, steps, trials, grid of CtdeConfig fields)``, every combination of a grid at
#: gamma 0.95.
_CF = {"critic": ["counterfactual"], "reward_scale": ["range"]}
_STATE = {"window": [1, 2, 3], "alpha": [0.001, 0.005, 0.02], "beta": [0.02, 0.1],
          "critic": ["state"], "reward_scale": ["none"]}
_FIRST = {"window": [1, 2, 3], "alpha": [0.1, 1.0, 5.0], "beta": [0.05, 0.2], **_CF}
_SECOND = {"window": [1, 2, 3], "alpha": [0.3, 1.0, 2.0], "beta": [0.01, 0.03, 0.1],
           "critic_init": ["zero", "mmdp"], **_CF}
_ENTROPY = {"window": [2, 3], "alpha": [0.5, 2.0], "beta": [0.03, 0.1],
            "entropy": [0.02, 0.1, 0.3], **_CF}
_LONG = {"critic_init": ["zero", "mmdp"], "window": [2, 3], "alpha": [0.3, 1.0],
         "beta": [0.01, 0.03, 0.1], **_CF}
EXPLORATION = [
    ("state critic, 10^4", "dectiger", 10_000, 200, _STATE),
    ("counterfactual, 10^4", "dectiger", 10_000, 200, _FIRST),
    ("counterfactual, 10^4", "dectiger", 10_000, 200, _SECOND),
    ("counterfactual, 10^4", "paper-grid", 10_000, 200, {**_SECOND, "window": [1, 2]}),
    ("counterfactual with entropy, 10^4", "dectiger", 10_000, 200,
     {**_ENTROPY, "critic_init": ["zero"]}),
    ("counterfactual with entropy, 10^4", "paper-grid", 10_000, 200,
     {**_ENTROPY, "critic_init": ["mmdp"]}),
    ("counterfactual, 10^5", "dectiger", 100_000, 100, _LONG),
    ("counterfactual, 10^5", "paper-grid", 100_000, 100, _LONG),
]


def explore() -> list[dict]:
    """Every exploratory run: its group, problem, config, mean and standard error, and its
    learning curve, the undiscounted episode returns averaged over trials and over each
    tenth of the episodes."""
    out = []
    for group, problem, steps, trials, grid in EXPLORATION:
        model = decpomdp.load(problem)
        for values in itertools.product(*grid.values()):
            config = CtdeConfig(discount=DISCOUNT, **dict(zip(grid, values)))
            result = learn_ctde(model, config, steps=steps, trials=trials,
                                seed=EXPLORE_SEED, keep_limit=0)
            s = Summary.of(result.scores)
            tenths = np.array_split(result.returns.mean(axis=0), 10)
            out.append({"group": group, "problem": problem, "steps_per_trial": steps,
                        "trials": trials, "config": config.to_dict(), "mean": s.mean,
                        "stderr": s.stderr,
                        "returns_by_tenth": [float(t.mean()) for t in tenths]})
            print(f"{group:36s} {problem:10s} {values} {s.mean:9.3f}", flush=True)
    return out


def candidates(study: str) -> list[tuple[str, CtdeConfig, tuple]]:
    """The twelve registered configurations of ``study``: ``(name, config, order)``, the
    order being the tie-break's (smaller first)."""
    if study == "first":
        return [(f"K{k}-a{a}-b{b}", CtdeConfig(window=k, alpha=a, beta=b, discount=DISCOUNT),
                 (k, a, b))
                for k, a, b in itertools.product((1, 2, 3), (0.05, 0.2), (0.05, 0.2))]
    if study == "third":
        return [(f"N{n}-{partner}-b{b}",
                 CtdeConfig(memory="belief", nodes=n, belief_partner=partner, alpha=1.0, beta=b,
                            discount=DISCOUNT, critic="counterfactual", reward_scale="range",
                            critic_init="zero"),
                 (n, partner != "mirror", b))
                for n, partner, b in itertools.product((7, 15, 31), ("mirror", "uniform"),
                                                       (0.03, 0.1))]
    return [(f"K{k}-b{b}-{init}",
             CtdeConfig(window=k, alpha=1.0, beta=b, discount=DISCOUNT, critic="counterfactual",
                        reward_scale="range", critic_init=init),
             (k, init != "zero", b))
            for k, b, init in itertools.product((2, 3), (0.01, 0.03, 0.1), ("zero", "mmdp"))]


def references() -> dict[str, dict[str, float | None]]:
    """Per problem at the paper's criterion, from the suite's committed records: uniform
    random, the bound's upper end, and the best decentralized value found
    (:func:`decpomdp.suite.report.best_decentralized` of
    :func:`~decpomdp.suite.report.decentralized_rows`: a learner whose beliefs condition on
    the reward, ``tuned``, is not decentralized)."""
    data = json.loads(RECORDS.read_text())
    out: dict[str, dict[str, float | None]] = {}
    for (problem, criterion), rows in group_rows(data["records"]).items():
        if criterion != "paper":
            continue
        ok = {m: r for m, r in rows.items() if r["status"] == "ok"}
        best = best_decentralized(decentralized_rows(ok), data.get("checks"))
        out[problem] = {
            "random": ok["random"]["value"] if "random" in ok else None,
            "bound": ok["bound"].get("upper", ok["bound"]["value"]) if "bound" in ok else None,
            "best": None if best is None else best["value"],
            "best_method": None if best is None else best["method"]}
    return out


def normalised(value: float, ref: dict) -> float:
    """0 at uniform random, 1 at the bound's upper end (the best found where no bound)."""
    top = ref["bound"] if ref["bound"] is not None else ref["best"]
    return (value - ref["random"]) / (top - ref["random"])


def run_cell(path: Path, problem: str, name: str, config: CtdeConfig, seed: int,
             trials: int, steps: int, ref: dict) -> dict:
    if path.exists():
        return json.loads(path.read_text())
    model = decpomdp.load(problem)
    result = learn_ctde(model, config, steps=steps, trials=trials, seed=seed,
                        test_steps=TEST_STEPS, keep_limit=0)
    s = Summary.of(result.scores)
    cell = {"problem": problem, "cell": name, "config": config.to_dict(), "seed": seed,
            "trials": trials, "steps_per_trial": steps, "windows": result.windows.tolist(),
            "memories": result.memories.tolist(), "mean": s.mean, "stderr": s.stderr,
            "ci95": list(s.ci95), "normalised": normalised(s.mean, ref),
            "seconds": round(result.seconds, 2), "test_seconds": round(result.test_seconds, 2),
            "scores": [float(x) for x in result.scores]}
    atomic_write_text(path, json.dumps(cell))
    return cell


def pick(cells: list[dict], study: str) -> str:
    """The registered rule: the highest mean normalised score over the problems; within
    ``TIE``, the smallest tie-break order (:func:`candidates`)."""
    by: dict[str, list[float]] = {}
    for c in cells:
        by.setdefault(c["cell"], []).append(c["normalised"])
    scores = {name: float(np.mean(v)) for name, v in by.items()}
    best = max(scores.values())
    tied = [name for name in scores if scores[name] >= best - TIE]
    order = {name: key for name, _, key in candidates(study)}
    return min(tied, key=lambda name: order[name])


def planner_cells(out: Path, problems: list[str], refs: dict) -> list[dict]:
    """:data:`PLANNER_START` on each problem (resumable, one cell file each): the learner's
    summary and, on the testing streams' seed, the untrained actors' (the planner's policy
    at the start margin), or the refusal's reason."""
    from decpomdp.evaluation import evaluate
    from decpomdp.learning.ctde import MemoryPolicy
    from decpomdp.learning.ctde.arrays import prepare_ctde

    config = CtdeConfig(discount=DISCOUNT, **PLANNER_START["config"])
    cells = []
    for problem in problems:
        path = out / f"{problem}.json"
        if path.exists():
            cells.append(json.loads(path.read_text()))
            continue
        model = decpomdp.load(problem)
        try:
            arr = prepare_ctde(model, config)
        except ConfigError as error:
            cell = {"problem": problem, "status": "refused", "reason": str(error)}
        else:
            start = Summary.of(evaluate(model, MemoryPolicy(arr, arr.theta_start),
                                        test_steps=TEST_STEPS, episodes=HEADLINE_TRIALS,
                                        seed=HEADLINE_SEED, discount=DISCOUNT).ravel())
            cell = run_cell(out / "cells" / f"{problem}.json", problem, "mbdp-start", config,
                            HEADLINE_SEED, HEADLINE_TRIALS, PLANNER_START["steps"],
                            refs[problem])
            cell = {**{k: v for k, v in cell.items() if k != "scores"}, "status": "ok",
                    "start_mean": start.mean, "start_stderr": start.stderr,
                    "start_normalised": normalised(start.mean, refs[problem])}
        atomic_write_text(path, json.dumps(cell))
        cells.append(cell)
        print(f"{problem:28s} {cell.get('mean', cell.get('reason'))}", flush=True)
    return cells


def _emit(record: dict, write: str | None) -> int:
    """``record`` as indented JSON: written atomically to ``write``, or printed."""
    text = json.dumps(record, indent=1)
    if write:
        atomic_write_text(write, text + "\n")
    else:
        print(text)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("stage", choices=("pick", "headline", "report", "explore", "planner"))
    p.add_argument("--study", choices=tuple(STUDIES), default=None,
                   help="the registration (every stage but planner)")
    p.add_argument("--out", default="results/ctde")
    p.add_argument("--problems", default=None, help="comma-separated subset (default: all 17)")
    p.add_argument("--write", default=None, help="report: write the summary JSON here")
    args = p.parse_args(argv)
    if args.stage == "planner":
        refs = references()
        problems = sorted(refs) if args.problems is None else args.problems.split(",")
        cells = planner_cells(Path(args.out) / "planner", problems, refs)
        command = "python experiments/ctde_study.py planner"
        record = {"provenance": provenance(command), "command": command,
                  "start": PLANNER_START, "seed": HEADLINE_SEED, "trials": HEADLINE_TRIALS,
                  "references": refs, "cells": cells}
        return _emit(record, args.write)
    if args.study is None:
        p.error(f"{args.stage} needs --study")
    out = Path(args.out) / args.study
    study = STUDIES[args.study]
    steps = study["steps"]
    cands = candidates(args.study)
    if args.stage == "explore":
        record = {"provenance": provenance("python experiments/ctde_study.py explore --study "
                                           f"{args.study}"),
                  "seed": EXPLORE_SEED, "runs": explore()}
        return _emit(record, args.write)
    refs = references()
    problems = sorted(refs) if args.problems is None else args.problems.split(",")
    if args.stage == "pick":
        for problem, (name, config, _) in itertools.product(problems, cands):
            c = run_cell(out / "pick" / f"{problem}--{name}.json", problem, name, config,
                         study["pick_seed"], study["pick_trials"], steps, refs[problem])
            print(f"{problem:28s} {name:14s} {c['mean']:10.3f} ± {c['stderr']:.3f} "
                  f"norm {c['normalised']:.3f} ({c['seconds']:.1f} s)", flush=True)
        return 0
    pick_cells = [json.loads(f.read_text()) for f in sorted((out / "pick").glob("*.json"))]
    if len({c["problem"] for c in pick_cells}) < len(refs) or \
            len(pick_cells) < len(refs) * len(cands):
        print(f"the pick is not finished ({len(pick_cells)} of "
              f"{len(refs) * len(cands)} cells)", file=sys.stderr)
        return 1
    chosen = pick(pick_cells, args.study)
    config = {name: cfg for name, cfg, _ in cands}[chosen]
    if args.stage == "headline":
        for problem in problems:
            c = run_cell(out / "headline" / f"{problem}--{chosen}.json", problem, chosen,
                         config, HEADLINE_SEED, HEADLINE_TRIALS, steps, refs[problem])
            print(f"{problem:28s} {chosen:14s} {c['mean']:10.3f} ± {c['stderr']:.3f} "
                  f"norm {c['normalised']:.3f} ({c['seconds']:.1f} s)", flush=True)
        return 0
    head = [json.loads(f.read_text()) for f in sorted((out / "headline").glob("*.json"))]
    strip = lambda c: {k: v for k, v in c.items() if k != "scores"}  # noqa: E731
    report = {"provenance": provenance(f"python experiments/ctde_study.py report --study "
                                       f"{args.study}"),
              "study": args.study, "steps_per_trial": steps, "pick_seed": study["pick_seed"],
              "pick_trials": study["pick_trials"], "headline_seed": HEADLINE_SEED,
              "headline_trials": HEADLINE_TRIALS, "chosen": chosen,
              "references": refs, "pick": [strip(c) for c in pick_cells],
              "headline": [strip(c) for c in head]}
    return _emit(report, args.write)


if __name__ == "__main__":
    sys.exit(main())
