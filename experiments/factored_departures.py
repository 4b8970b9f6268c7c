"""Round 2 of the departures study (issue 23): the factored learner on robot-grid.

The cells, seeds, budget and rule are docs/departures.md's "Round 2" pre-registration; this
script only runs them. Stages (resumable: a finished cell file is kept)::

    python experiments/factored_departures.py run    --out results/factored-departures
    python experiments/factored_departures.py report --out results/factored-departures

A cell file ``OUT/robot-grid-<n>--<cell>.json`` holds every trial's test score (SPEC 6: one
50-step test run per trial, discounted at the model's gamma 0.95, the shared reward), the
summary, the environment steps per trial and the seconds.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp._atomic import atomic_write_text  # noqa: E402
from decpomdp.learning.factored import FactoredConfig, learn_factored, upper_bound  # noqa: E402
from decpomdp.statistics import Summary  # noqa: E402

AGENTS = (2, 4, 8, 16)
#: Environment steps per trial, selection runs included (the issue's size for n = 8).
BUDGET = 20_000
SEED, TRIALS = 9310, 64
TEST_STEPS = 50
SELECTION = {"candidates": 4, "selection_runs": 10, "selection_steps": 50}
#: The cells in the table's order: config fields and learning steps (0: untrained).
CELLS: dict[str, tuple[dict[str, Any], int]] = {
    "shared": ({}, BUDGET),
    "own": ({"reward_signal": "own"}, BUDGET),
    "difference": ({"reward_signal": "difference"}, BUDGET),
    "shared-4": (dict(SELECTION), BUDGET),
    "difference-4": ({"reward_signal": "difference", **SELECTION}, BUDGET),
    "untrained": ({}, 0),
}
#: The cells the rule chooses among (the learned ones).
ELIGIBLE = ("shared", "own", "difference", "shared-4", "difference-4")


def departures(name: str) -> int:
    """Departures from the paper's factored learner: a local signal, selection."""
    fields = CELLS[name][0]
    return int(fields.get("reward_signal", "shared") != "shared") + int("candidates" in fields)


def run_cell(n: int, name: str, path: Path) -> dict[str, Any]:
    """Learn and test one cell, write its file atomically, return its record."""
    if path.exists():
        return json.loads(path.read_text())
    fields, steps = CELLS[name]
    model = decpomdp.load("robot-grid", agents=n)
    start = time.perf_counter()
    result = learn_factored(model, FactoredConfig(**fields), steps=steps, trials=TRIALS,
                            seed=SEED, test_steps=TEST_STEPS)
    record = {
        "problem": model.name, "agents": n, "cell": name, "config": fields, "seed": SEED,
        "trials": TRIALS, "steps_per_trial": steps,
        "candidate_steps": (result.selection or {}).get("candidate_steps", steps),
        "scores": result.scores.tolist(), "summary": Summary.of(result.scores).to_dict(),
        "upper_bound": upper_bound(model), "seconds": time.perf_counter() - start,
        "version": decpomdp.__version__,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(record, indent=1) + "\n")
    return record


def load(out: Path) -> dict[tuple[int, str], dict[str, Any]]:
    records = [json.loads(p.read_text()) for p in sorted(out.glob("robot-grid-*.json"))]
    return {(r["agents"], r["cell"]): r for r in records}


def difference(a: dict[str, Any], b: dict[str, Any]) -> tuple[float, float]:
    """``mean(a) - mean(b)`` and its standard error (independent trials' scores)."""
    sa, sb = a["summary"], b["summary"]
    return sa["mean"] - sb["mean"], math.hypot(sa["stderr"], sb["stderr"])


def choose(records: dict[tuple[int, str], dict[str, Any]], n: int = 8) -> str:
    """The pre-registered rule: the eligible cell with the highest mean at ``n = 8``; a cell
    less than 2 s.e. of the difference below it with fewer departures wins instead (the
    fewest departures, then the earlier row)."""
    top = max(ELIGIBLE, key=lambda c: records[(n, c)]["summary"]["mean"])
    near = [c for c in ELIGIBLE
            if (lambda d: d[0] > -2 * d[1])(difference(records[(n, c)], records[(n, top)]))]
    return min(near, key=lambda c: (departures(c), ELIGIBLE.index(c)))


def report(out: Path) -> str:
    records = load(out)
    ns = [n for n in AGENTS if all((n, c) in records for c in CELLS)]
    lines = ["| cell | " + " | ".join(f"n = {n}" for n in ns) + " |",
             "|---|" + "---:|" * len(ns)]
    for name in CELLS:
        cells = []
        for n in ns:
            s = records[(n, name)]["summary"]
            cells.append(f"{s['mean']:.1f} ± {s['stderr']:.1f} "
                         f"[{s['ci95'][0]:.1f}, {s['ci95'][1]:.1f}]")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("| upper bound: Σ single-agent optima | "
                 + " | ".join(f"{records[(n, 'shared')]['upper_bound']:.1f}" for n in ns) + " |")
    lines += ["", "Differences, mean ± s.e. of the difference (in s.e.):", "",
              "| comparison | " + " | ".join(f"n = {n}" for n in ns) + " |",
              "|---|" + "---:|" * len(ns)]
    for a, b in (("difference", "untrained"), ("own", "untrained"), ("shared", "untrained"),
                 ("shared-4", "untrained"), ("difference", "own"), ("shared-4", "shared"),
                 ("difference-4", "difference")):
        cells = []
        for n in ns:
            d, se = difference(records[(n, a)], records[(n, b)])
            cells.append(f"{d:+.1f} ± {se:.1f} ({d / se:+.1f})")
        lines.append(f"| {a} − {b} | " + " | ".join(cells) + " |")
    if 8 in ns:
        seconds = sum(records[(n, c)]["seconds"] for n in ns for c in CELLS)
        lines += ["", f"Chosen by the rule (n = 8): **{choose(records)}**. "
                  f"{TRIALS} trials per cell, seed {SEED}, {BUDGET:,} environment steps per "
                  f"trial (selection cells: {records[(8, 'shared-4')]['candidate_steps']:,} "
                  f"learning steps per candidate); {seconds / 60:.0f} min of learning in all."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("stage", choices=("run", "report"))
    parser.add_argument("--out", type=Path, default=Path("results/factored-departures"))
    parser.add_argument("--agents", type=int, nargs="+", default=list(AGENTS),
                        help="run: these n only (the registration's are 2 4 8 16)")
    args = parser.parse_args(argv)
    if args.stage == "report":
        print(report(args.out))
        return 0
    for n in args.agents:
        for name in CELLS:
            record = run_cell(n, name, args.out / f"robot-grid-{n}--{name}.json")
            s = record["summary"]
            print(f"n={n:2d} {name:13s} {s['mean']:8.1f} ± {s['stderr']:.1f} "
                  f"({record['seconds']:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
