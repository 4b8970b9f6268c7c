"""The fidelity study of issue 10 (docs/fidelity.md): selection, seed-0 confirmation, report.

Everything here reads only the sweep's cell files (``decpomdp sweep sweeps/fidelity.toml``)
and the confirmation files this script writes; it follows the selection rule that
docs/fidelity.md fixed before the sweep ran.

Stages (each resumable: a finished confirmation file is kept)::

    # 1. the sweep itself (selection seeds: sweep seed 7000, derived per cell)
    decpomdp sweep sweeps/fidelity.toml --workers 2 --out results/fidelity
    #    or one problem's cells first, in two shells (the same files):
    python experiments/fidelity_study.py run-cells --problem dectiger --part 0/2
    python experiments/fidelity_study.py run-cells --problem dectiger --part 1/2
    # 2. rank the cells per (problem, discount); the top 3 of each group
    python experiments/fidelity_study.py select  --out results/fidelity
    # 3. rerun them at 2,000 trials on seed 0 (sampled and greedy test), and the best of each
    #    group as one policy over 2,000 test runs (trials 0..9)
    python experiments/fidelity_study.py confirm --out results/fidelity
    # 4. tables, hypothesis verdicts and figures (docs/figures/fidelity-*.png)
    python experiments/fidelity_study.py report  --out results/fidelity

``report`` prints Markdown; docs/fidelity.md's results section is that output with prose.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from decpomdp._atomic import atomic_write_text
from decpomdp.statistics import Summary
from decpomdp.sweeps import cells_of, load_sweep
from decpomdp.sweeps.runner import read_finished

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "sweeps" / "fidelity.toml"
FOLLOW_UP = ROOT / "sweeps" / "fidelity_tuned.toml"
#: The main sweep's best normalised reading at 0.95, which the follow-up holds (its cell).
HELD_CELL = 1079
FIGURES = ROOT / "docs" / "figures"

#: The axes of the reading space that vary within a (problem, discount) group.
AXES = ("tau", "action_estimate", "reward_beliefs", "value_features", "step_sizes")
#: The paper's Table 1 (discount 0.95).
PAPER = {"paper-grid": 34.001, "dectiger": 11.049}
#: Landmarks of docs/fidelity.md (50-step discounted scores).
ALWAYS_LISTEN = {0.9: -19.90, 0.95: -36.92}
TOP = 3
CONFIRM_TRIALS = 2000
CONFIRM_SEED = 0
#: The protocol's learning steps (the main sweep's, SPEC 6).
CONFIRM_STEPS = 10_000
#: The other reading of SPEC 6: one learned policy (trial i) over 2,000 test runs.
POLICY_TRIALS = 10
POLICY_EPISODES = 2000

# --- the cells ---------------------------------------------------------------------------


def _finished(sweep: Path, out: Path) -> list[dict[str, Any]]:
    """Every finished cell of the sweep file ``sweep`` under ``out``, in file order, with its
    statistics recomputed from its trial scores (Student-t CI, as sweeps report)."""
    cells = cells_of(load_sweep(sweep))
    finished = read_finished(out / "cells", cells)
    rows = []
    for cell in cells:
        record = finished.get(cell.index)
        if record is None:
            continue
        config = record["config"]
        scores = np.asarray(record["trial_scores"], dtype=np.float64)
        summary = Summary.of(scores)
        rows.append({
            "index": cell.index,
            "problem": cell.problem,
            "discount": float(config["discount"]),
            "config": config,
            "seed": record["seed"],
            "trial_scores": scores,
            "mean": summary.mean,
            "stderr": summary.stderr,
            "ci95": summary.ci95_t,
            "step_sizes": (config["beta"], config["alpha_win"], config["alpha_lose"]),
            **{k: config[k] for k in AXES if k in config},
        })
    return rows


def load_cells(out: Path) -> list[dict[str, Any]]:
    """The main sweep's finished cells (sweeps/fidelity.toml)."""
    return _finished(SWEEP, out)


def load_follow_up(out: Path) -> list[dict[str, Any]]:
    """The follow-up sweep's finished cells (sweeps/fidelity_tuned.toml)."""
    return _finished(FOLLOW_UP, out)


def rank_key(r: dict) -> tuple[float, float, int]:
    """The selection rule's order: mean down, then standard error up, then file order."""
    return (-r["mean"], r["stderr"], r["index"])


def is_paper_reading(r: dict) -> bool:
    """The cell of SPEC's own reading (the ``paper`` preset) within its group."""
    c = r["config"]
    return (c["tau"] == 1.0 and c["value_features"] == "belief"
            and c["action_estimate"] == "optimistic" and not c["reward_beliefs"]
            and c["beta"] == 0.05)


def follow_up_lines(rows: list[dict], records: list[dict]) -> list[str]:
    """The follow-up's table and the verdicts on F1-F3 and the choice of ``tuned``."""
    if not rows:
        return []
    held = next((r for r in records if r["index"] == HELD_CELL), None)
    lines = ["", "### Follow-up (sweeps/fidelity_tuned.toml: Dec-Tiger, γ 0.95, 10^5 steps, "
             "seed 7100; t-CI)", "",
             "| cell | tau | reward beliefs | entropy bonus | mean ± s.e. | 95% CI |",
             "|---:|---:|---|---:|---:|---:|"]
    for r in sorted(rows, key=rank_key):
        c, (lo, hi) = r["config"], r["ci95"]
        lines.append(f"| {r['index']} | {c['tau']:g} | {c['reward_beliefs']} | "
                     f"{c['entropy_bonus']:g} | {r['mean']:.2f} ± {r['stderr']:.2f} | "
                     f"[{lo:.2f}, {hi:.2f}] |")
    if held is None:
        return lines
    same = next(r for r in rows if r["config"]["tau"] == held["config"]["tau"]
                and r["config"]["reward_beliefs"] == held["config"]["reward_beliefs"]
                and r["config"]["entropy_bonus"] == 0.0)
    best = min(rows, key=rank_key)
    eta_on = min((r for r in rows if r["config"]["entropy_bonus"] > 0), key=rank_key)
    eta_off = min((r for r in rows if r["config"]["entropy_bonus"] == 0), key=rank_key)
    winner = (f"follow-up cell {best['index']}" if best["mean"] > held["mean"]
              else f"main-sweep cell {HELD_CELL}")
    f1 = same["mean"] > held["ci95"][1]
    f2 = best["mean"] >= 10.874
    f3 = eta_on["ci95"][0] > eta_off["ci95"][1]
    lines += ["",
              f"- **F1** {'confirmed' if f1 else 'refuted'}: cell {same['index']} at 10^5 "
              f"steps {same['mean']:.2f} ± {same['stderr']:.2f} against main-sweep cell "
              f"{HELD_CELL}'s CI upper end {held['ci95'][1]:.2f} (10^4 steps).",
              f"- **F2** {'confirmed' if f2 else 'refuted'}: the best follow-up cell "
              f"({best['index']}) has {best['mean']:.2f} ± {best['stderr']:.2f} "
              "(target 10.874).",
              f"- **F3** {'confirmed' if f3 else 'refuted'}: best with the bonus (cell "
              f"{eta_on['index']}) CI [{eta_on['ci95'][0]:.2f}, {eta_on['ci95'][1]:.2f}], "
              f"best without (cell {eta_off['index']}) CI [{eta_off['ci95'][0]:.2f}, "
              f"{eta_off['ci95'][1]:.2f}].",
              f"- **tuned**: {winner} ({best['mean']:.2f} against cell {HELD_CELL}'s "
              f"{held['mean']:.2f})."]
    return lines


def n_cells() -> int:
    return len(cells_of(load_sweep(SWEEP)))


def groups(records: list[dict]) -> dict[tuple[str, float], list[dict]]:
    """Cells per (problem, discount), ranked: mean down, then stderr up, then file order."""
    out: dict[tuple[str, float], list[dict]] = defaultdict(list)
    for r in records:
        out[(r["problem"], r["discount"])].append(r)
    for key in out:
        out[key].sort(key=rank_key)
    return dict(sorted(out.items()))


def options(config: dict[str, Any]) -> list[str]:
    """``decpomdp learn`` options that give ``config`` (the study's swept and fixed fields)."""
    args = ["--discount", repr(config["discount"]), "--tau", repr(config["tau"]),
            "--action-estimate", config["action_estimate"],
            "--value-features", config["value_features"],
            "--beta", repr(config["beta"]), "--alpha-win", repr(config["alpha_win"]),
            "--alpha-lose", repr(config["alpha_lose"]),
            "--schedule", config["schedule"], "--hat-knots", str(config["hat_knots"])]
    args.append("--reward-beliefs" if config["reward_beliefs"] else "--no-reward-beliefs")
    return args


def label(r: dict) -> str:
    c = r["config"]
    return (f"tau={c['tau']:g} est={c['action_estimate']} rb={int(c['reward_beliefs'])} "
            f"xi={c['value_features']} beta={c['beta']:g} aw={c['alpha_win']:g} "
            f"al={c['alpha_lose']:g}")


def name_of(r: dict) -> str:
    return f"{r['problem'].replace(':', '_').replace('=', '-')}-{r['index']:04d}"


# --- run-cells -----------------------------------------------------------------------------


def run_cells(out: Path, problem: str, part: int = 0, parts: int = 1,
              discount: float | None = None) -> None:
    """Run the sweep's unfinished cells of one problem (every ``parts``-th from ``part``) in this
    process, writing exactly the files ``decpomdp sweep`` writes (same key, seed and record):
    a way to run a sweep's problems in another order, or on several shells. ``decpomdp sweep``
    afterwards finds them finished."""
    from decpomdp.engine.backends import run_cell
    from decpomdp.sweeps.runner import _dump, _record

    spec = load_sweep(SWEEP)
    cells = [c for c in cells_of(spec, threads=1) if c.problem == problem
             and (discount is None or c.task.config["discount"] == discount)][part::parts]
    if not cells:
        raise SystemExit(f"no cells of {problem!r} in {SWEEP.name} "
                         f"(problems: {', '.join(spec.problems)})")
    (out / "cells").mkdir(parents=True, exist_ok=True)
    done = read_finished(out / "cells", cells)
    for cell in cells:
        if cell.index not in done:
            result = run_cell(spec.task, cell.task)
            atomic_write_text(out / "cells" / cell.filename, _dump(_record(spec, cell, result)))
            print(f"cell {cell.index}: {result['seconds']:.1f} s", flush=True)


# --- select ------------------------------------------------------------------------------


def select(out: Path) -> list[dict]:
    records = load_cells(out)
    cells = cells_of(load_sweep(SWEEP))
    total = len(cells)
    if len(records) < total:
        print(f"warning: {len(records)} of {total} cells finished; selecting on those",
              file=sys.stderr)
    per_group = total // len({(c.problem, c.task.config["discount"]) for c in cells})
    path = out / "selection.json"
    kept = json.loads(path.read_text(encoding="utf-8"))["selected"] if path.exists() else []
    chosen = []
    for (problem, discount), ranked in groups(records).items():
        if len(ranked) < per_group:  # a group is ranked once all its cells have finished
            print(f"{problem} γ {discount:g}: {len(ranked)} of {per_group} cells, not yet",
                  file=sys.stderr)
            chosen += [c for c in kept if (c["problem"], c["discount"]) == (problem, discount)]
            continue
        for rank, r in enumerate(ranked[:TOP]):
            chosen.append({"name": name_of(r), "rank": rank + 1, "index": r["index"],
                           "problem": problem, "discount": discount, "config": r["config"],
                           "sweep_mean": r["mean"], "sweep_stderr": r["stderr"],
                           "sweep_seed": r["seed"]})
    atomic_write_text(path, json.dumps(
        {"cells_finished": len(records), "cells": total, "top": TOP, "selected": chosen},
        indent=1) + "\n")
    for c in chosen:
        print(f"{c['problem']:28s} g={c['discount']:<5g} #{c['rank']} cell {c['index']:4d} "
              f"{c['sweep_mean']:9.3f} ± {c['sweep_stderr']:.3f}  {c['name']}")
    return chosen


# --- confirm -----------------------------------------------------------------------------


def _cli(args: list[str], path: Path) -> dict:
    """Run ``decpomdp ARGS --json`` once; its JSON is kept in ``path`` (a rerun reads it)."""
    if path.exists():
        return json.loads(path.read_text(encoding="utf-8"))
    command = [sys.executable, "-m", "decpomdp", *args, "--json"]
    print("$", shlex.join(["decpomdp", *args, "--json"]), flush=True)
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"failed ({done.returncode}): {shlex.join(command)}\n{done.stderr}")
    result = json.loads(done.stdout)
    result["command"] = shlex.join(["decpomdp", *args, "--json"])
    atomic_write_text(path, json.dumps(result, indent=1) + "\n")
    return result


def confirm(out: Path, *, which: str = "all", max_rank: int = TOP) -> None:
    selection = json.loads((out / "selection.json").read_text(encoding="utf-8"))
    folder = out / "confirm"
    folder.mkdir(parents=True, exist_ok=True)
    # every group's best cell first, then the second, then the third
    for c in sorted(selection["selected"], key=lambda c: c["rank"]):
        if (which != "all" and c["problem"] != which) or c["rank"] > max_rank:
            continue
        base = ["learn", c["problem"], "--seed", str(CONFIRM_SEED), "--trials",
                str(CONFIRM_TRIALS), "--steps", str(CONFIRM_STEPS), "--quiet",
                *options(c["config"])]
        policies = folder / f"{c['name']}.npz"
        sampled = folder / f"{c['name']}.json"
        if not sampled.exists() or not policies.exists():
            sampled.unlink(missing_ok=True)
            _cli([*base, "--save", str(policies)], sampled)
        _cli(["evaluate", str(policies), "--greedy"], folder / f"{c['name']}-greedy.json")
        if c["rank"] == 1:  # the other reading of SPEC 6, for the best cell of the group
            for i in range(POLICY_TRIALS):
                one = ["learn", c["problem"], "--seed", str(CONFIRM_SEED), "--trials", "1",
                       "--first-trial", str(i), "--episodes", str(POLICY_EPISODES),
                       "--steps", str(CONFIRM_STEPS), "--quiet", *options(c["config"])]
                _cli(one, folder / f"{c['name']}-policy{i}.json")


# --- report ------------------------------------------------------------------------------


def _scores(path: Path) -> np.ndarray:
    """The per-trial scores (``returns``) of a ``learn``/``evaluate --json`` file."""
    return np.asarray(json.loads(path.read_text(encoding="utf-8"))["returns"], dtype=np.float64)


def confirmations(out: Path) -> list[dict]:
    """The selected cells with their seed-0 reruns (those that exist)."""
    path = out / "selection.json"
    if not path.exists():
        return []
    selection = json.loads(path.read_text(encoding="utf-8"))
    folder = out / "confirm"
    rows = []
    for c in selection["selected"]:
        row = dict(c)
        for reading, suffix in (("sampled", ""), ("greedy", "-greedy")):
            f = folder / f"{c['name']}{suffix}.json"
            if f.exists():
                row[reading] = Summary.of(_scores(f)).to_dict()
        policy = [folder / f"{c['name']}-policy{i}.json" for i in range(POLICY_TRIALS)]
        if all(p.exists() for p in policy):
            row["policy"] = []
            for p in policy:
                # one trial's policy, its mean over POLICY_EPISODES test runs
                row["policy"].append({"mean": json.loads(p.read_text(encoding="utf-8"))["mean"]})
        rows.append(row)
    return rows


def verdicts(records: list[dict]) -> list[str]:
    """H2, H4, H5: decided on the sweep's cells, by docs/fidelity.md's table."""
    lines = []
    g = groups(records)

    def best(rows: list[dict]) -> dict | None:
        return rows[0] if rows else None

    def ci_txt(r: dict) -> str:
        lo, hi = r["ci95"]
        return f"{r['mean']:.2f} [{lo:.2f}, {hi:.2f}] (cell {r['index']})"

    tiger = g.get(("dectiger", 0.95), [])
    if tiger:
        lin = [r for r in tiger if r["value_features"] == "belief"]
        nonlin = [r for r in tiger if r["value_features"] in ("quadratic", "hat")]
        bl, bn = best(lin), best(nonlin)
        above = [r for r in lin if r["mean"] > ALWAYS_LISTEN[0.95]]
        disjoint = bn["ci95"][0] > bl["ci95"][1]
        ok = not above and bn["mean"] > ALWAYS_LISTEN[0.95] and disjoint
        lines.append(f"- **H2** {'confirmed' if ok else 'refuted'}: best `belief` Dec-Tiger "
                     f"cell at 0.95 {ci_txt(bl)}; {len(above)} `belief` cells above "
                     f"always-listen (−36.92); best nonlinear {ci_txt(bn)}; CIs "
                     f"{'disjoint' if disjoint else 'overlap'}.")
    h4 = []
    for discount in sorted({d for (p, d) in g if p == "dectiger"}):
        rows = g[("dectiger", discount)]
        on = best([r for r in rows if r["reward_beliefs"]])
        off = best([r for r in rows if not r["reward_beliefs"]])
        h4.append((discount, on, off, on["ci95"][0] > off["ci95"][1]))
    if h4:
        ok = all(x[3] for x in h4)
        parts = "; ".join(f"γ {d:g}: on {ci_txt(a)} vs off {ci_txt(b)}" for d, a, b, _ in h4)
        lines.append(f"- **H4** {'confirmed' if ok else 'refuted'}: {parts}.")
    grid = g.get(("paper-grid", 0.95), [])
    if grid:
        bl = best([r for r in grid if r["value_features"] == "belief"])
        bn = best([r for r in grid if r["value_features"] in ("quadratic", "hat")])
        overlap = not (bn["ci95"][0] > bl["ci95"][1] or bl["ci95"][0] > bn["ci95"][1])
        lines.append(f"- **H5** {'confirmed' if overlap else 'refuted'}: paper-grid at 0.95, "
                     f"best `belief` {ci_txt(bl)}, best nonlinear {ci_txt(bn)}; CIs "
                     f"{'overlap' if overlap else 'disjoint'}.")
    return lines


def main_effects(records: list[dict]) -> dict[tuple[str, float], dict[str, dict[Any, float]]]:
    """Per group and axis, the mean cell score at each value of the axis (over the others)."""
    out = {}
    for key, rows in groups(records).items():
        effects = {}
        for axis in AXES:
            values: dict[Any, list[float]] = defaultdict(list)
            for r in rows:
                values[r[axis]].append(r["mean"])
            effects[axis] = {v: float(np.mean(m)) for v, m in values.items()}
        out[key] = effects
    return out


def tuned_ranking(records: list[dict], discount: float = 0.95) -> list[tuple[float, dict, dict]]:
    """Configs ranked by the mean over paper-grid and dectiger of the cell mean, scaled to
    [0, 1] over each problem's cells at ``discount`` (docs/fidelity.md, selection rule 3)."""
    by_problem = {}
    for problem in ("paper-grid", "dectiger"):
        rows = [r for r in records if r["problem"] == problem and r["discount"] == discount]
        if not rows:
            return []
        means = np.array([r["mean"] for r in rows])
        lo, hi = means.min(), means.max()
        by_problem[problem] = {
            json.dumps(r["config"], sort_keys=True): (r, (r["mean"] - lo) / (hi - lo))
            for r in rows}
    ranked = []
    for key, (grid, g_norm) in by_problem["paper-grid"].items():
        if key in by_problem["dectiger"]:
            tiger, t_norm = by_problem["dectiger"][key]
            ranked.append(((g_norm + t_norm) / 2, grid, tiger))
    ranked.sort(key=lambda x: (-x[0], x[1]["index"]))
    return ranked


def figures(records: list[dict], confirmed: list[dict], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    FIGURES.mkdir(parents=True, exist_ok=True)
    written = []

    def save(fig, name: str, xlabel: str | None = None) -> None:
        if xlabel:
            fig.supxlabel(xlabel, fontsize=8)
        fig.tight_layout()
        path = FIGURES / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    g = groups(records)
    problems = sorted({p for p, _ in g}, key=lambda p: (p != "paper-grid", p))
    discounts = sorted({d for _, d in g})

    # 1. per-trial score histograms: the best cell of each group (sweep seeds)
    fig, axes = plt.subplots(len(problems), len(discounts), figsize=(3.6 * len(discounts),
                             2.6 * len(problems)), squeeze=False)
    for i, p in enumerate(problems):
        for j, d in enumerate(discounts):
            ax = axes[i][j]
            rows = g.get((p, d), [])
            if rows:
                paper = [r for r in rows if is_paper_reading(r)]
                for r, colour in zip(rows[:1] + paper[:1], ("C0", "C3")):
                    ax.hist(r["trial_scores"], bins=25, alpha=0.6, color=colour,
                            label=("best cell" if colour == "C0" else "paper reading")
                            + f" ({r['mean']:.1f})")
                ax.legend(fontsize=6)
            ax.set_title(f"{p}, γ {d:g}", fontsize=8)
            ax.tick_params(labelsize=6)
    save(fig, "fidelity-histograms.png",
         "50-step discounted test score of one trial (100 trials per cell)")

    # 2. sensitivity: main effect of each choice, at discount 0.95, per problem
    effects = main_effects(records)
    fig, axes = plt.subplots(1, len(AXES), figsize=(3.0 * len(AXES), 3.0), sharey=False)
    for a, axis in enumerate(AXES):
        ax = axes[a]
        for p in problems:
            if (p, 0.95) not in effects:
                continue
            eff = effects[(p, 0.95)][axis]
            keys = sorted(eff, key=str)
            base = np.mean(list(eff.values()))
            ax.plot([str(k) for k in keys], [eff[k] - base for k in keys], marker="o",
                    label=p)
        ax.set_title(axis, fontsize=8)
        ax.tick_params(labelsize=6, axis="x", rotation=30)
        ax.axhline(0.0, color="grey", lw=0.5)
    axes[0].set_ylabel("mean cell score − group mean (γ 0.95)", fontsize=7)
    axes[-1].legend(fontsize=6)
    save(fig, "fidelity-sensitivity.png")

    # 3. per-trial score histograms of the seed-0 reruns (2,000 trials) of each group's best cell
    best = [c for c in confirmed if c["rank"] == 1
            and (out / "confirm" / f"{c['name']}.json").exists()]
    if best:
        cols = 3
        rows_n = -(-len(best) // cols)
        fig, axes = plt.subplots(rows_n, cols, figsize=(3.6 * cols, 2.5 * rows_n),
                                 squeeze=False)
        for ax in axes.ravel()[len(best):]:
            ax.axis("off")
        for ax, c in zip(axes.ravel(), best):
            scores = _scores(out / "confirm" / f"{c['name']}.json")
            ax.hist(scores, bins=40, color="C0", alpha=0.8)
            base = c["problem"].split(":")[0]
            if base in PAPER and c["discount"] == 0.95:
                ax.axvline(PAPER[base], color="k", ls="--", lw=1, label="paper")
                ax.legend(fontsize=6)
            ax.set_title(f"{c['problem']}, γ {c['discount']:g}, cell {c['index']}: "
                         f"{scores.mean():.2f}", fontsize=7)
            ax.tick_params(labelsize=6)
        save(fig, "fidelity-confirmation.png",
             "seed 0, 2,000 trials: 50-step discounted test score of one trial")
    return written


def _fmt_ci(m: dict | None) -> str:
    if not m:
        return "—"
    lo, hi = m["ci95"]
    return f"{m['mean']:.2f} ± {m['stderr']:.2f} [{lo:.2f}, {hi:.2f}]"


def report(out: Path, follow_up_out: Path, *, with_figures: bool = True) -> str:
    records = load_cells(out)
    confirmed = confirmations(out)
    lines = [f"Cells finished: {len(records)} of {n_cells()}.", ""]
    lines += ["### Best cells per problem and discount (sweep seeds, 100 trials, t-CI)", "",
              "| problem | γ | cell | reading | mean ± s.e. | 95% CI | paper-reading cell |",
              "|---|---:|---:|---|---:|---:|---:|"]
    for (p, d), rows in groups(records).items():
        paper = [r for r in rows if is_paper_reading(r)]
        pr = f"{paper[0]['mean']:.2f} ± {paper[0]['stderr']:.2f}" if paper else "—"
        for r in rows[:TOP]:
            lo, hi = r["ci95"]
            lines.append(f"| {p} | {d:g} | {r['index']} | {label(r)} | {r['mean']:.2f} ± "
                         f"{r['stderr']:.2f} | [{lo:.2f}, {hi:.2f}] | {pr} |")
    if confirmed:
        lines += ["", "### Seed-0 confirmation (2,000 trials, normal CI)", "",
                  "| problem | γ | # | cell | sweep mean | seed 0, sampled | seed 0, greedy | "
                  "one policy × 2,000 runs (trials 0-9: min / median / max) |",
                  "|---|---:|---:|---:|---:|---:|---:|---|"]
        for c in confirmed:
            if "sampled" not in c and "greedy" not in c:
                continue  # selected, not rerun (docs/fidelity.md: the grid's ranks 2-3)
            pol = "—"
            if "policy" in c:
                m = sorted(x["mean"] for x in c["policy"])
                pol = f"{m[0]:.2f} / {np.median(m):.2f} / {m[-1]:.2f}"
            lines.append(f"| {c['problem']} | {c['discount']:g} | {c['rank']} | {c['index']} | "
                         f"{c['sweep_mean']:.2f} | {_fmt_ci(c.get('sampled'))} | "
                         f"{_fmt_ci(c.get('greedy'))} | {pol} |")
    lines += ["", "### Hypotheses decided on the sweep's cells", "", *verdicts(records)]
    lines += ["", "### Main effects (mean cell score at each value, over the other choices)",
              ""]
    for (p, d), eff in main_effects(records).items():
        parts = []
        for axis, values in eff.items():
            ordered = sorted(values.items(), key=lambda kv: str(kv[0]))
            parts.append(f"{axis}: " + ", ".join(f"{k}={v:.2f}" for k, v in ordered))
        lines.append(f"- {p}, γ {d:g}: " + "; ".join(parts))
    ranking = tuned_ranking(records)
    if ranking:
        lines += ["", "### Tuned-preset ranking (γ 0.95, normalised over paper-grid and "
                  "dectiger, sweep seeds)", "",
                  "| rank | score | reading | paper-grid | dectiger |", "|---:|---:|---|---:|---:|"]
        for k, (score, grid, tiger) in enumerate(ranking[:8]):
            lines.append(f"| {k + 1} | {score:.3f} | {label(grid)} | {grid['mean']:.2f} ± "
                         f"{grid['stderr']:.2f} | {tiger['mean']:.2f} ± {tiger['stderr']:.2f} |")
    lines += follow_up_lines(load_follow_up(follow_up_out), records)
    if with_figures:
        written = figures(records, confirmed, out)
        lines += ["", *(f"![{p.stem}](figures/{p.name})" for p in written)]
    text = "\n".join(lines) + "\n"
    atomic_write_text(out / "report.md", text)
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("stage", choices=("run-cells", "select", "confirm", "report"))
    parser.add_argument("--problem", help="run-cells: the problem whose cells to run")
    parser.add_argument("--discount", type=float, default=None,
                        help="run-cells: only the cells at this discount")
    parser.add_argument("--part", default="0/1", metavar="I/N",
                        help="run-cells: every N-th cell from the I-th (default 0/1)")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "fidelity",
                        help="the sweep's results folder (default: results/fidelity)")
    parser.add_argument("--follow-up-out", type=Path,
                        default=ROOT / "results" / "fidelity_tuned",
                        help="the follow-up sweep's results (default: results/fidelity_tuned)")
    parser.add_argument("--only", default="all", metavar="PROBLEM",
                        help="confirm: only this problem's cells")
    parser.add_argument("--max-rank", type=int, default=TOP,
                        help=f"confirm: only the cells ranked 1..N in their group (default {TOP})")
    parser.add_argument("--no-figures", action="store_true", help="report: tables only")
    args = parser.parse_args(argv)
    os.environ.setdefault("PYTHONHASHSEED", "0")
    if args.stage == "run-cells":
        if not args.problem:
            parser.error("run-cells needs --problem")
        part, _, parts = args.part.partition("/")
        run_cells(args.out, args.problem, int(part), int(parts or 1), args.discount)
    elif args.stage == "select":
        select(args.out)
    elif args.stage == "confirm":
        confirm(args.out, which=args.only, max_rank=args.max_rank)
    else:
        print(report(args.out, args.follow_up_out, with_figures=not args.no_figures), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
