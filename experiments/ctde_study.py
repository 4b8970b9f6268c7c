"""The ``ctde`` learner's pre-registered study (docs/ctde.md): the pick, then the headline.

The candidates, seeds, rule and hypotheses are docs/ctde.md's pre-registration; this
script only runs them. Stages (each resumable: a finished cell file is kept)::

    python experiments/ctde_study.py pick     --out results/ctde
    python experiments/ctde_study.py headline --out results/ctde
    python experiments/ctde_study.py report   --out results/ctde --write docs/data/ctde.json

A cell file ``OUT/<stage>/<problem>--<cell>.json`` holds every trial's test score, the
summary, the normalised score and the seconds.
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
from decpomdp.learning.ctde import CtdeConfig, learn_ctde  # noqa: E402
from decpomdp.statistics import Summary  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "docs" / "data" / "suite" / "records.json"
DISCOUNT, TEST_STEPS, STEPS = 0.95, 50, 10_000
PICK_SEED, PICK_TRIALS = 9400, 200
HEADLINE_SEED, HEADLINE_TRIALS = 0, 2000
WINDOWS, ALPHAS, BETAS = (1, 2, 3), (0.05, 0.2), (0.05, 0.2)
TIE = 0.001


def candidates() -> list[tuple[str, CtdeConfig]]:
    """The twelve registered configurations, named ``K{window}-a{alpha}-b{beta}``."""
    return [(f"K{k}-a{a}-b{b}", CtdeConfig(window=k, alpha=a, beta=b, discount=DISCOUNT))
            for k, a, b in itertools.product(WINDOWS, ALPHAS, BETAS)]


def references() -> dict[str, dict[str, float | None]]:
    """Per problem at the paper's criterion, from the suite's committed records: uniform
    random, the bound's upper end, and the best decentralized value found."""
    data = json.loads(RECORDS.read_text())
    out: dict[str, dict[str, float | None]] = {}
    for r in data["records"]:
        if r["criterion"] != "paper" or r["status"] != "ok":
            continue
        row = out.setdefault(r["problem"], {"random": None, "bound": None, "best": None,
                                            "best_method": None})
        if r["method"] == "random":
            row["random"] = r["value"]
        elif r["method"] == "bound":
            row["bound"] = r.get("upper", r["value"])
        if r.get("decentralized") and r["method"] != "random" and r["value"] is not None \
                and (row["best"] is None or r["value"] > row["best"]):
            row["best"], row["best_method"] = r["value"], r["method"]
    return out


def normalised(value: float, ref: dict) -> float:
    """0 at uniform random, 1 at the bound's upper end (the best found where no bound)."""
    top = ref["bound"] if ref["bound"] is not None else ref["best"]
    return (value - ref["random"]) / (top - ref["random"])


def run_cell(path: Path, problem: str, name: str, config: CtdeConfig, seed: int,
             trials: int, ref: dict) -> dict:
    if path.exists():
        return json.loads(path.read_text())
    model = decpomdp.load(problem)
    result = learn_ctde(model, config, steps=STEPS, trials=trials, seed=seed,
                        test_steps=TEST_STEPS, keep_limit=0)
    s = Summary.of(result.scores)
    cell = {"problem": problem, "cell": name, "config": config.to_dict(), "seed": seed,
            "trials": trials, "steps_per_trial": STEPS, "windows": result.windows.tolist(),
            "memories": result.memories.tolist(), "mean": s.mean, "stderr": s.stderr,
            "ci95": list(s.ci95), "normalised": normalised(s.mean, ref),
            "seconds": round(result.seconds, 2), "test_seconds": round(result.test_seconds, 2),
            "scores": [float(x) for x in result.scores]}
    atomic_write_text(path, json.dumps(cell))
    return cell


def pick(cells: list[dict]) -> str:
    """The registered rule: the highest mean normalised score over the problems; within
    ``TIE``, the smaller window, then alpha, then beta."""
    by: dict[str, list[float]] = {}
    for c in cells:
        by.setdefault(c["cell"], []).append(c["normalised"])
    scores = {name: float(np.mean(v)) for name, v in by.items()}
    best = max(scores.values())
    tied = [name for name in scores if scores[name] >= best - TIE]
    order = {name: (cfg.window, cfg.alpha, cfg.beta) for name, cfg in candidates()}
    return min(tied, key=lambda name: order[name])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("stage", choices=("pick", "headline", "report"))
    p.add_argument("--out", default="results/ctde")
    p.add_argument("--problems", default=None, help="comma-separated subset (default: all 17)")
    p.add_argument("--write", default=None, help="report: write the summary JSON here")
    args = p.parse_args(argv)
    out = Path(args.out)
    refs = references()
    problems = sorted(refs) if args.problems is None else args.problems.split(",")
    if args.stage == "pick":
        for problem, (name, config) in itertools.product(problems, candidates()):
            c = run_cell(out / "pick" / f"{problem}--{name}.json", problem, name, config,
                         PICK_SEED, PICK_TRIALS, refs[problem])
            print(f"{problem:28s} {name:14s} {c['mean']:10.3f} ± {c['stderr']:.3f} "
                  f"norm {c['normalised']:.3f} ({c['seconds']:.1f} s)", flush=True)
        return 0
    pick_cells = [json.loads(f.read_text()) for f in sorted((out / "pick").glob("*.json"))]
    if len({c["problem"] for c in pick_cells}) < len(refs) or \
            len(pick_cells) < len(refs) * len(candidates()):
        print(f"the pick is not finished ({len(pick_cells)} of "
              f"{len(refs) * len(candidates())} cells)", file=sys.stderr)
        return 1
    chosen = pick(pick_cells)
    config = dict(candidates())[chosen]
    if args.stage == "headline":
        for problem in problems:
            c = run_cell(out / "headline" / f"{problem}--{chosen}.json", problem, chosen,
                         config, HEADLINE_SEED, HEADLINE_TRIALS, refs[problem])
            print(f"{problem:28s} {chosen:14s} {c['mean']:10.3f} ± {c['stderr']:.3f} "
                  f"norm {c['normalised']:.3f} ({c['seconds']:.1f} s)", flush=True)
        return 0
    head = [json.loads(f.read_text()) for f in sorted((out / "headline").glob("*.json"))]
    strip = lambda c: {k: v for k, v in c.items() if k != "scores"}  # noqa: E731
    report = {"provenance": provenance("python experiments/ctde_study.py report"),
              "pick_seed": PICK_SEED, "headline_seed": HEADLINE_SEED, "chosen": chosen,
              "references": refs, "pick": [strip(c) for c in pick_cells],
              "headline": [strip(c) for c in head]}
    text = json.dumps(report, indent=1)
    if args.write:
        atomic_write_text(args.write, text + "\n")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
