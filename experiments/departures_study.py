"""The departures study of issue 23 (docs/departures.md): selection, ablation, report.

The cells, seeds, budget and selection rule are docs/departures.md's pre-registration;
this script only runs them. Stages (each resumable: a finished cell file is kept)::

    python experiments/departures_study.py select   --out results/departures
    python experiments/departures_study.py ablation --out results/departures
    python experiments/departures_study.py report   --out results/departures

A cell file ``OUT/<stage>/<problem>--<cell>.json`` holds every trial's test score, the
summary, the normalised score, the environment steps per trial and the seconds. The
seed-0 confirmation is ``decpomdp reproduce --preset robust`` (its own command).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp._atomic import atomic_write_text  # noqa: E402
from decpomdp.evaluation import evaluate  # noqa: E402
from decpomdp.learning import (
    LearnerConfig,  # noqa: E402
    learn,  # noqa: E402
)
from decpomdp.statistics import Summary  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ("dectiger", "paper-grid")
DISCOUNT = 0.95
TEST_STEPS = 50
#: Environment steps per trial, selection runs included (the tuned preset's budget).
BUDGET = 100_000
SELECT_SEED, SELECT_TRIALS = 9100, 200
ABLATION_SEED, ABLATION_TRIALS = 9200, 500
#: Table 1's uniform-random row and the centralized bound's upper end (seed 0).
NORMALISE = {"paper-grid": (-31.688, 29.638), "dectiger": (-859.488, 115.452)}
#: Two cells within this normalised score: the one with fewer departures wins.
TIE = 0.005

BASES: dict[str, dict[str, Any]] = {
    "paper": {},
    "tunednrb": {"value_features": "hat", "action_estimate": "uniform", "tau": 3.0,
                 "entropy_bonus": 0.5},
}
TUNED = {"value_features": "hat", "action_estimate": "uniform", "reward_beliefs": True,
         "tau": 3.0, "entropy_bonus": 0.5}
SELECTION = {"candidates": 4, "selection_runs": 20, "selection_steps": 50}


def cell_config(name: str) -> dict[str, Any]:
    """The LearnerConfig fields of a cell named as in docs/departures.md's table."""
    if name == "tuned":
        return dict(TUNED)
    base, *rest = name.split("-")
    fields = dict(BASES[base])
    if "pomdp" in rest:
        fields["init"] = "pomdp"
    if rest[-1] == "4":
        fields.update(SELECTION)
    return fields


def departures(name: str) -> int:
    """How many departures from SPEC's defaults a cell makes (base, init, selection)."""
    if name == "tuned":
        return 99
    base, *rest = name.split("-")
    return int(base != "paper") + int("pomdp" in rest) + int(rest[-1] == "4")


#: The cells of the selection stage, in the table's order (the last is the reference).
CELLS = ("paper-1", "paper-pomdp-1", "paper-4", "paper-pomdp-4", "tunednrb-1",
         "tunednrb-pomdp-1", "tunednrb-4", "tunednrb-pomdp-4", "tuned")


def run_cell(problem: str, name: str, fields: dict[str, Any], trials: int, seed: int,
             path: Path) -> dict[str, Any]:
    """Learn and test one cell, write its file atomically, return its record."""
    if path.exists():
        return json.loads(path.read_text())
    model = decpomdp.load(problem).with_discount(DISCOUNT)
    config = LearnerConfig(discount=DISCOUNT, **fields)
    start = time.perf_counter()
    result = learn(model, config, steps=BUDGET, trials=trials, seed=seed)
    scores = evaluate(model, result, test_steps=TEST_STEPS).ravel()
    summary = Summary.of(scores)
    low, high = NORMALISE[problem]
    record = {
        "problem": problem, "cell": name, "config": fields, "seed": seed, "trials": trials,
        "steps_per_trial": BUDGET,
        "candidate_steps": (result.selection or {}).get("candidate_steps", BUDGET),
        "scores": scores.tolist(), "summary": summary.to_dict(),
        "normalised": (summary.mean - low) / (high - low),
        "seconds": time.perf_counter() - start,
        "version": decpomdp.__version__,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(record, indent=1) + "\n")
    return record


def run_stage(out: Path, stage: str, cells: dict[str, dict[str, Any]], trials: int,
              seed: int) -> list[dict[str, Any]]:
    records = []
    for name, fields in cells.items():
        for problem in PROBLEMS:
            record = run_cell(problem, name, fields, trials, seed,
                              out / stage / f"{problem}--{name.replace(' ', '_')}.json")
            s = record["summary"]
            print(f"{stage} {problem:10s} {name:18s} {s['mean']:9.3f} ± {s['stderr']:.3f} "
                  f"(norm {record['normalised']:.3f}, {record['seconds']:.0f} s)", flush=True)
            records.append(record)
    return records


def choose(records: list[dict[str, Any]]) -> tuple[str, dict[str, float]]:
    """The pre-registered rule: best average normalised score over the problems among the
    eligible cells; within :data:`TIE`, fewer departures, then the earlier row."""
    average: dict[str, float] = {}
    for name in CELLS[:-1]:
        rows = [r for r in records if r["cell"] == name]
        if len(rows) == len(PROBLEMS):
            average[name] = float(np.mean([r["normalised"] for r in rows]))
    top = max(average.values())
    near = [n for n in CELLS[:-1] if n in average and average[n] >= top - TIE]
    return min(near, key=lambda n: (departures(n), CELLS.index(n))), average


def ablation_cells(chosen: str) -> dict[str, dict[str, Any]]:
    """The chosen cell and each of its departures removed in turn."""
    base, *rest = chosen.split("-")
    out = {chosen: cell_config(chosen)}
    if base != "paper":
        out["without base"] = cell_config("-".join(["paper", *rest]))
    if "pomdp" in rest:
        out["without init"] = cell_config("-".join([base, *[r for r in rest if r != "pomdp"]]))
    if rest[-1] == "4":
        out["without selection"] = cell_config("-".join([base, *rest[:-1], "1"]))
    return out


def _load(out: Path, stage: str) -> list[dict[str, Any]]:
    return [json.loads(p.read_text()) for p in sorted((out / stage).glob("*.json"))]


def report(out: Path) -> str:
    lines = ["| stage | cell | problem | mean ± s.e. | 95% CI | normalised | steps/trial "
             "| candidate steps |", "|---|---|---|---:|---:|---:|---:|---:|"]
    for stage in ("select", "ablation"):
        for r in _load(out, stage):
            s = r["summary"]
            lines.append(f"| {stage} (seed {r['seed']}, {r['trials']} trials) | {r['cell']} "
                         f"| {r['problem']} | {s['mean']:.3f} ± {s['stderr']:.3f} "
                         f"| [{s['ci95'][0]:.3f}, {s['ci95'][1]:.3f}] | {r['normalised']:.3f} "
                         f"| {r['steps_per_trial']} | {r['candidate_steps']} |")
    selected = _load(out, "select")
    if selected:
        chosen, average = choose(selected)
        lines.append("")
        lines.append("Average normalised score per eligible cell: " + ", ".join(
            f"{n} {v:.3f}" for n, v in average.items()) + f". Chosen: **{chosen}**.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stage", choices=("select", "ablation", "report"))
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "departures")
    parser.add_argument("--cells", nargs="*", help="only these selection cells")
    args = parser.parse_args(argv)
    if args.stage == "select":
        names = args.cells or CELLS
        unknown = sorted(set(names) - set(CELLS))
        if unknown:
            parser.error(f"unknown cells: {', '.join(unknown)} (known: {', '.join(CELLS)})")
        run_stage(args.out, "select", {n: cell_config(n) for n in names}, SELECT_TRIALS,
                  SELECT_SEED)
    elif args.stage == "ablation":
        chosen, _ = choose(_load(args.out, "select"))
        print(f"chosen by the selection stage: {chosen}")
        run_stage(args.out, "ablation", ablation_cells(chosen), ABLATION_TRIALS, ABLATION_SEED)
    else:
        print(report(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
