"""The results tables of docs/ctde.md, made from the registrations' committed records.

    .venv/bin/python scripts/ctde_page.py            # print the tables
    .venv/bin/python scripts/ctde_page.py --write    # rewrite them between the page's markers

For each registration with a record in ``docs/data/ctde/`` (``first.json``, ``second.json``,
``third.json``, written by ``experiments/ctde_study.py report``): the pick's candidates by
mean normalised score, and the headline configuration at seed 0 per problem beside uniform
random, the paper's learner, the best decentralized value the suite found (its method) and the
bound's upper end, all from the suite's records at the paper's criterion; and the
hypotheses as the data judge them. tests/test_ctde_page.py checks the page against
:func:`render`.
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

from decpomdp import _blocks

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "ctde.md"
DATA = ROOT / "docs" / "data" / "ctde"
RECORDS = ROOT / "docs" / "data" / "suite" / "records.json"
#: Dec-Tiger's margin-3 counting controllers (SPEC 7) and the grid's threshold policy.
TARGETS = {"dectiger": 10.874, "paper-grid": 28.0}
#: The registration whose headline H6 compares each one's with.
EARLIER = {"second": "first", "third": "second"}
#: The registrations, in the page's order.
STUDIES = ("first", "second", "third")
WITHIN = 0.05


def _count(n: int) -> str:
    return f"{n} problem" + ("" if n == 1 else "s")


def suite_values(method: str) -> dict[str, float]:
    """The suite's ``method`` row per problem at the paper's criterion (where it ran)."""
    data = json.loads(RECORDS.read_text())
    return {r["problem"]: r["value"] for r in data["records"]
            if r["criterion"] == "paper" and r["method"] == method and r["status"] == "ok"}


def paper_rows() -> dict[str, float]:
    """The paper's learner (the suite's ``paper`` row) per problem at the paper's criterion."""
    return suite_values("paper")


def _study():
    """experiments/ctde_study.py, whose ``normalised`` is the registrations' score."""
    spec = importlib.util.spec_from_file_location("ctde_study",
                                                  ROOT / "experiments" / "ctde_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_norm = _study().normalised


def best_tiger_pick(report: dict, keep) -> float:
    """The best mean of Dec-Tiger's pick rows whose config ``keep`` accepts (H5, H7)."""
    return max(c["mean"] for c in report["pick"]
               if c["problem"] == "dectiger" and keep(c["config"]))


def judge(report: dict, earlier: dict | None = None) -> dict[str, object]:
    """The hypotheses on the seed-0 rows: H1, H2 (targets), H3 (within 5% normalised of the
    best decentralized found on at least 10 problems), H4 (never below uniform random), H6
    (above the earlier registration's headline on at least 12 problems)."""
    refs = report["references"]
    head = {c["problem"]: c for c in report["headline"]}
    within = [p for p, c in head.items()
              if _norm(refs[p]["best"], refs[p]) - c["normalised"] <= WITHIN]
    below = [p for p, c in head.items() if c["mean"] < refs[p]["random"]]
    out: dict[str, object] = {
        "H1": head["dectiger"]["mean"] >= TARGETS["dectiger"],
        "H2": head["paper-grid"]["mean"] >= TARGETS["paper-grid"],
        "H3": len(within) >= 10, "within": sorted(within),
        "H4": not below, "below_random": sorted(below)}
    if earlier is not None:
        old = {c["problem"]: c["mean"] for c in earlier["headline"]}
        above = [p for p, c in head.items() if c["mean"] > old[p]]
        out["H6"] = len(above) >= 12
        out["above_earlier"] = sorted(above)
    return out


def render(study: str) -> str:
    report = json.loads((DATA / f"{study}.json").read_text())
    before = EARLIER.get(study)
    earlier = (json.loads((DATA / f"{before}.json").read_text())
               if before is not None and (DATA / f"{before}.json").exists() else None)
    refs, paper = report["references"], paper_rows()
    by: dict[str, list[float]] = {}
    for c in report["pick"]:
        by.setdefault(c["cell"], []).append(c["normalised"])
    lines = [f"Pick (seed {report['pick_seed']}, {report['pick_trials']} trials per cell, "
             f"{report['steps_per_trial']:,} learning steps per trial): mean normalised score "
             f"over the {len(next(iter(by.values())))} problems.", "",
             "| Candidate | Mean normalised score |", "|---|---:|"]
    for name, values in sorted(by.items(), key=lambda kv: -np.mean(kv[1])):
        mark = " (headline)" if name == report["chosen"] else ""
        lines.append(f"| `{name}`{mark} | {np.mean(values):.3f} |")
    lines += ["", f"Headline `{report['chosen']}` at seed {report['headline_seed']}, "
              f"{report['headline_trials']:,} trials (one 50-step test run each, gamma 0.95), "
              "beside the suite's records at the paper's criterion:", "",
              "| Problem | ctde (± s.e.) | Normalised | Uniform random | Paper's learner "
              "| Best decentralized found | Bound's upper end | Within 5% |",
              "|---|---:|---:|---:|---:|---|---:|---|"]
    verdict = judge(report, earlier)
    for c in sorted(report["headline"], key=lambda c: c["problem"]):
        p, ref = c["problem"], refs[c["problem"]]
        bound = "—" if ref["bound"] is None else f"{ref['bound']:.3f}"
        lines.append(
            f"| `{p}` | {c['mean']:.3f} ± {c['stderr']:.3f} | {c['normalised']:.3f} | "
            f"{ref['random']:.3f} | {paper[p]:.3f} | {ref['best']:.3f} ({ref['best_method']}) "
            f"| {bound} | {'yes' if p in verdict['within'] else 'no'} |")
    yes = lambda key: "holds" if verdict[key] else "fails"  # noqa: E731
    head = {c["problem"]: c["mean"] for c in report["headline"]}
    lines += ["", f"- H1 {yes('H1')}: Dec-Tiger {head['dectiger']:.3f} against "
              f"{TARGETS['dectiger']}.",
              f"- H2 {yes('H2')}: the grid {head['paper-grid']:.3f} against "
              f"{TARGETS['paper-grid']}.",
              f"- H3 {yes('H3')}: within 5% on {len(verdict['within'])} of "
              f"{len(report['headline'])} problems.",
              f"- H4 {yes('H4')}: below uniform random on "
              f"{_count(len(verdict['below_random']))}"
              + (f" ({', '.join(verdict['below_random'])})." if verdict["below_random"] else ".")]
    better = sorted(p for p, v in head.items() if v > paper[p])
    lines.append(f"- Above the paper's learner on {_count(len(better))}: {', '.join(better)}.")
    if study == "first":
        one = best_tiger_pick(report, lambda c: c["window"] == 1)
        more = best_tiger_pick(report, lambda c: c["window"] >= 2)
        lines.append(f"- H5 {'holds' if one < more else 'fails'}: on Dec-Tiger's pick rows the "
                     f"best `K = 1` candidate scores {one:.3f}, the best `K ≥ 2` one {more:.3f}.")
    if "H6" in verdict:
        lines.append(f"- H6 {yes('H6')}: above the {before} registration's headline on "
                     f"{len(verdict['above_earlier'])} of {len(report['headline'])} problems.")
    if study == "third":
        mirror = best_tiger_pick(report, lambda c: c["belief_partner"] == "mirror")
        uniform = best_tiger_pick(report, lambda c: c["belief_partner"] == "uniform")
        lines.append(f"- H7 {'holds' if mirror > uniform else 'fails'}: on Dec-Tiger's pick rows "
                     f"the best `mirror` candidate scores {mirror:.3f}, the best `uniform` one "
                     f"{uniform:.3f}.")
    learn = lambda cells: sum(c["seconds"] for c in cells) / 60  # noqa: E731
    lines.append(f"\nThe cells' learning took {learn(report['pick']):.0f} minutes (pick) and "
                 f"{learn(report['headline']):.0f} minutes (seed 0): the wall time of learning "
                 "summed over the cells (their `seconds`), on this project's 2-core machine.")
    return "\n".join(lines)


def render_bench() -> str:
    """``benchmarks/bench_ctde.py --json docs/data/ctde/bench.json``'s table."""
    data = json.loads((DATA / "bench.json").read_text())
    prov = data["provenance"]
    lines = [f"`{prov['command']}` ({data['trials']} trials × {data['steps']:,} steps, one "
             f"thread, median of {data['repeats']}; commit `{prov['commit']}`, "
             f"{prov['machine']['cpu']}, {prov['machine']['cores']} cores, {prov['date']}):",
             "", "| Problem | Learner | ns per agent-step | Against the paper's learner |",
             "|---|---|---:|---:|"]
    for r in data["rows"]:
        lines.append(f"| `{r['problem']}` | {r['learner']} | {r['ns_per_agent_step']:.0f} | "
                     f"{r['vs_paper']:.2f} |")
    return "\n".join(lines)


def render_planner() -> str:
    """``experiments/ctde_study.py planner``'s record: the learner started from MBDP, beside
    MBDP itself (the suite's ``mbdp-k5`` row) and the headline of the latest registration."""
    data = json.loads((DATA / "planner.json").read_text())
    prov, refs = data["provenance"], data["references"]
    latest = json.loads((DATA / f"{STUDIES[-1]}.json").read_text())
    head = {c["problem"]: c for c in latest["headline"]}
    mbdp = suite_values("mbdp-k5")
    start = data["start"]
    lines = [f"`{data['command']}` (`CtdeConfig(discount=0.95, "
             + ", ".join(f"{k}={v!r}" for k, v in start["config"].items())
             + f")`, seed {data['seed']}, {data['trials']:,} trials of {start['steps']:,} "
             f"learning steps, one 50-step test run each; commit `{prov['commit'][:7]}`, "
             f"{prov['machine']['cpu']}, {prov['date']}). \"Start\": the untrained actors "
             "(the planner's actions at the start margin) on the same test seed; MBDP: the "
             "suite's `mbdp-k5` row, the policy the start is made from:", "",
             "| Problem | From MBDP (± s.e.) | Normalised | Start | MBDP | "
             f"{STUDIES[-1].capitalize()} registration's headline | Best decentralized found |",
             "|---|---:|---:|---:|---:|---:|---|"]
    ok = [c for c in data["cells"] if c["status"] == "ok"]
    for c in sorted(data["cells"], key=lambda c: c["problem"]):
        p, ref = c["problem"], refs[c["problem"]]
        best = f"{ref['best']:.3f} ({ref['best_method']})"
        if c["status"] != "ok":
            lines.append(f"| `{p}` | refused: {c['reason'].split(': ', 1)[1]} | | | "
                         f"{_fmt(mbdp.get(p))} | {head[p]['mean']:.3f} | {best} |")
            continue
        lines.append(f"| `{p}` | {c['mean']:.3f} ± {c['stderr']:.3f} | {c['normalised']:.3f} | "
                     f"{c['start_mean']:.3f} | {_fmt(mbdp.get(p))} | {head[p]['mean']:.3f} | "
                     f"{best} |")
    within = [c["problem"] for c in ok
              if _norm(refs[c["problem"]]["best"], refs[c["problem"]]) - c["normalised"] <= WITHIN]
    below = [c["problem"] for c in ok if c["mean"] < refs[c["problem"]]["random"]]
    above = [c["problem"] for c in ok if c["mean"] > head[c["problem"]]["mean"]]
    tiger = next((c for c in ok if c["problem"] == "dectiger"), None)
    grid = next((c for c in ok if c["problem"] == "paper-grid"), None)
    lines += ["", f"Started from MBDP, the learner is within 5% (normalised) of the best "
              f"decentralized value found on {len(within)} of the {len(ok)} problems it ran on"
              + (f" ({', '.join(sorted(within))})" if within else "")
              + f", above the {STUDIES[-1]} registration's headline on {len(above)} and below "
              f"uniform random on {_count(len(below))}"
              + (f" ({', '.join(sorted(below))})." if below else ".")
              + (f" Dec-Tiger: {tiger['mean']:.3f} against the target {TARGETS['dectiger']}"
                 if tiger else "")
              + (f"; the grid: {grid['mean']:.3f} against {TARGETS['paper-grid']}." if grid
                 else ".")
              + " Not a registration: the option is off in every headline row."]
    return "\n".join(lines)


def _fmt(x: float | None) -> str:
    return "—" if x is None else f"{x:.3f}"


def quoted(page: str, study: str) -> str:
    return _blocks.block(page, f"ctde-{study}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="rewrite docs/ctde.md's tables")
    args = p.parse_args(argv)
    page = PAGE.read_text()
    renderers = {**{study: functools.partial(render, study) for study in STUDIES},
                 "bench": render_bench, "planner": render_planner}
    for study, render_block in renderers.items():
        if not (DATA / f"{study}.json").exists():
            continue
        table = render_block()
        if not args.write:
            print(table, end="\n\n")
            continue
        try:
            page = _blocks.replace_block(page, f"ctde-{study}", table, where="docs/ctde.md")
        except ValueError as error:
            print(error, file=sys.stderr)
            return 1
    if args.write:
        PAGE.write_text(page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
