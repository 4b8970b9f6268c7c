"""The measured parts of docs/locality.md, made from the committed benchmark records.

    .venv/bin/python scripts/locality_page.py            # print the rendered blocks
    .venv/bin/python scripts/locality_page.py --write    # rewrite them in the pages

The records in ``docs/data/locality/`` are written by ``benchmarks/bench_locality.py
--json`` (their commands are in each record and in the page's last block):
``speed.json`` (the cost per agent-step and peak memory, n = 2 .. 32), ``scores.json``
(the score table, n = 2 .. 16, with the joint learner on robot-grid:agents=2),
``scores_n8.json`` (n = 8 at 64 trials × 20,000 steps) and ``sweep.json`` (the step sizes
of the shared-reward learner at n = 8). Each block of docs/locality.md between
``<!-- locality-NAME:start -->`` and ``<!-- locality-NAME:end -->`` is :func:`render`'s
``NAME``; docs/results.md's benchmark row for bench_locality.py and its sentence on the
factored learner are :func:`results_row` and :func:`results_sentence`.
tests/test_locality_page.py checks the pages against the rendering, and the prose's
claims against the records.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import textwrap
from pathlib import Path

from decpomdp import _blocks

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "locality.md"
RESULTS = ROOT / "docs" / "results.md"
DATA = ROOT / "docs" / "data" / "locality"
RECORDS = ("speed", "scores", "scores_n8", "sweep")
BLOCKS = ("speed", "scores", "scores-n8", "joint", "reading", "reproduce")
#: The target set for the family: a cost per agent-step at n = 16 at most 3× that at n = 2.
TARGET_RATIO = 3.0
#: The memory target at n = 16, in MB.
TARGET_MB = 2000
SHARED, OWN = "factored, shared reward (paper)", "factored, own reward share"
INDEPENDENT, INDEPENDENT_SHARED = "independent, own reward share", "independent, shared reward"
UNTRAINED = "untrained initialisation"
WORDS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six"}


def load(name: str) -> dict:
    return json.loads((DATA / f"{name}.json").read_text())


def records() -> dict[str, dict]:
    return {name: load(name) for name in RECORDS}


# --- the records, as the page reads them ---

def speed_rows(speed: dict) -> dict[tuple[str, int], dict]:
    """``(learner, n)`` -> the speed row."""
    return {(r["learner"], r["n"]): r for r in speed["rows"]}


def cpu_wall(row: dict) -> float:
    """CPU time over wall time of a row (above 1: both threads busy)."""
    return row["cpu_us_per_agent_step"] / row["us_per_agent_step"]


def spread(speed: dict) -> float:
    """The largest ratio of slowest to fastest among the timed runs of one row."""
    return max(max(r["runs"]) / min(r["runs"]) for r in speed["rows"])


def cell(record: dict, label: str, n: int) -> dict:
    return record["rows"][label][str(n)]


def pairwise(scores: dict, n: int = 16) -> dict[str, float]:
    """Learning seconds at ``n`` with the pairwise terms (the factored rows) and without
    (the independent rows), and the share of the former that the terms account for."""
    with_terms = [cell(scores, label, n)["seconds"] for label in (SHARED, OWN)]
    without = [cell(scores, label, n)["seconds"] for label in (INDEPENDENT, INDEPENDENT_SHARED)]
    return {"with": with_terms, "without": without,
            "share": 1 - sum(without) / sum(with_terms)}


# --- formatting ---

def pm(c: dict) -> str:
    return f"{c['mean']:.1f} ± {c['stderr']:.1f}"


def ci(c: dict) -> str:
    return f"{pm(c)} [{c['ci95'][0]:.1f}, {c['ci95'][1]:.1f}]"


def seconds_range(values: list[float]) -> str:
    low, high = round(min(values)), round(max(values))
    return f"{low}" if low == high else f"{low}-{high}"


def power(x: float) -> str:
    """``2.8 × 10^12``."""
    exponent = len(str(int(x))) - 1
    return f"{x / 10 ** exponent:.1f} × 10^{exponent}"


def step(x: float) -> str:
    """``0.0001`` as the page writes a step size: ``1e-4``."""
    mantissa, exponent = f"{x:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def origin(record: dict) -> str:
    """Commit, machine and date of a record."""
    prov = record["provenance"]
    return (f"commit `{prov['commit'][:7]}`, {prov['machine']['cpu']}, "
            f"{prov['machine']['cores']} cores, {prov['date']}")


def minutes(record: dict) -> str:
    return f"~{record['seconds'] / 60:.1f} min"


def script(command: str) -> str:
    """The command from ``benchmarks/``: what the page calls the run."""
    return command.split(" ", 1)[1]


# --- the blocks ---

def candidates(n: int) -> float:
    """The mean number of candidates per robot of ``robot-grid:agents=n`` (the robots whose
    tiles share a cell with its own): 3 on the two end tiles, 5 elsewhere."""
    import decpomdp

    neighbours = decpomdp.load("robot-grid", agents=n).neighbours
    return sum(map(len, neighbours)) / n


def _verdict(work: float, wall: float) -> str:
    word = lambda ratio: "met" if ratio <= TARGET_RATIO else "missed"  # noqa: E731
    if word(work) == word(wall):
        return f"{word(work)} in this run, on work and on wall time"
    return f"{word(work)} on work, {word(wall)} on wall time"


def render_speed(speed: dict, scores: dict) -> str:
    rows = speed_rows(speed)
    fac = {n: r for (learner, n), r in rows.items() if learner == "factored"}
    ns = sorted(fac)
    cpu = {n: fac[n]["cpu_us_per_agent_step"] for n in ns}
    eight, sixteen, top = fac[8], fac[16], fac[ns[-1]]
    before, after = speed["load_average_before"][0], speed["load_average_after"][0]
    lines = [
        f"`{speed['command']}` measures {speed['trials']} trials × {speed['steps']:,} steps for "
        f"each n, each n in its own process, and keeps the fastest of {speed['repeat']} runs. "
        f"It ran on this project's shared machine ({origin(speed)}; "
        f"{speed['seconds'] / 60:.1f} minutes in all), at a load average of {before:.1f} before "
        f"the run and {after:.1f} after it, from other work. Wall times varied by up to "
        f"{spread(speed):.1f}× between the identical runs of one row. The CPU time per "
        "agent-step (both threads, learning only) is the column that measures work:", "",
        "| learner | n | parameters per agent | agent-steps/s | µs per agent-step | × n=2 "
        "| CPU µs per agent-step | × n=2 | peak memory |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in speed["rows"]:
        lines.append(
            f"| {r['learner']} | {r['n']} | {r['params_per_agent']:,} | "
            f"{r['agent_steps_per_s']:,.0f} | {r['us_per_agent_step']:.2f} | {r['x_n2']:.2f} | "
            f"{r['cpu_us_per_agent_step']:.2f} | {r['cpu_x_n2']:.2f} | {r['peak_mb']:.0f} MB |")
    work, wall = sixteen["cpu_x_n2"], sixteen["x_n2"]
    pair = pairwise(scores)
    memory = speed["memory"]
    ratios = [cpu_wall(fac[n]) for n in ns]
    listed = lambda xs: ", ".join(xs[:-1]) + " and " + xs[-1]  # noqa: E731
    lines += [
        "",
        "- **Work per agent-step grows with the robots an agent may meet, not with n.** The "
        "CPU time is " + listed([f"{cpu[n]:.1f} µs at n = {n}" for n in ns]) + "; a robot has "
        "on average " + listed([f"{candidates(n):g}" for n in ns]) + " candidates at these n "
        "(those of the two end tiles have 3, all others 5). From n = 16 to "
        f"n = {top['n']} the cost is flat ({cpu[16]:.1f} and {cpu[top['n']]:.1f} µs) while the "
        "joint learner's `theta` per agent grows "
        f"{power(36 ** (top['n'] - 16))}-fold.",
        f"- **From n = 2 to n = 8 the work grows {eight['cpu_x_n2']:.1f}×, to n = 16 "
        f"{sixteen['cpu_x_n2']:.1f}×.** An agent's candidates go from 1 (its partner) to up to "
        "5 (its partner and the two robots of each neighbouring tile), and so do the robots it "
        f"may meet at a given step, `N_k(b)`. About {100 * pair['share']:.0f}% of the learning "
        f"time goes to the pairwise terms of `N_k(b)`: at n = 16, the score runs below "
        f"({scores['trials']} trials × {scores['steps']:,} steps) took "
        f"{seconds_range(pair['with'])} s with them and {seconds_range(pair['without'])} s for "
        "independent learners (no pairwise terms).",
        f"- **The {TARGET_RATIO:.0f}× target is {_verdict(work, wall)}.** The target set for "
        f"this family is a cost per agent-step that grows at most {TARGET_RATIO:.0f}× from "
        f"n = 2 to n = 16: here {work:.1f}× on CPU time and {wall:.1f}× on wall time. CPU time "
        f"is {min(ratios):.1f}-{max(ratios):.1f}× the wall time at every n: with the machine's "
        "other work, about one of the learner's two threads ran at a time, and the ratios "
        "are this run's.",
        f"- **Peak memory.** {sixteen['peak_mb']:.0f} MB at n = 16, and "
        f"{memory['peak_mb']:.0f} MB with {memory['trials']} trials (one run of "
        f"{memory['steps']} steps at n = {memory['n']}, `--memory {memory['n']} "
        f"{memory['trials']} {memory['steps']}`), well under the {TARGET_MB / 1000:.0f} GB "
        "target.",
        "- **The joint learner fits for n = 2 only.** For n = 3 its flat model is already "
        "0.5 GB, and for n = 4 the flat `T` would have 1.1 × 10^10 entries."]
    return "\n".join(lines)


def _score_table(record: dict) -> list[str]:
    ns = record["agents"]
    lines = ["| | " + " | ".join(f"n = {n}" for n in ns) + " |",
             "|---|" + "---:|" * len(ns)]
    for label, row in record["rows"].items():
        lines.append(f"| {label} | " + " | ".join(ci(row[str(n)]) for n in ns) + " |")
    lines.append("| upper bound: Σ single-agent optima | "
                 + " | ".join(f"{record['upper_bound'][str(n)]:.1f}" for n in ns) + " |")
    return lines


def learning_seconds(record: dict) -> float:
    """The seconds of the factored rows (the joint learner's rows not counted)."""
    return sum(c["seconds"] for row in record["rows"].values() for c in row.values())


def render_scores(scores: dict, sweep: dict) -> str:
    lines = [
        f"These runs use `{script(scores['command']).split(' --', 1)[0]} --scores`: the "
        "50-step discounted test score at gamma 0.95, one test run per trial, all rows on the "
        f"same seeds (seed {scores['seed']}; the step-size sweep below used seed "
        f"{sweep['seed']}). First, {scores['trials']} trials × {scores['steps']:,} steps for "
        f"every n ({learning_seconds(scores):.0f} s in all, load average "
        f"{scores['load_average_before'][0]:.1f} before the run; {origin(scores)}):", ""]
    return "\n".join(lines + _score_table(scores))


def render_scores_n8(n8: dict) -> str:
    (n,) = n8["agents"]
    labels = list(n8["rows"])
    lines = [
        f"The larger size, n = {n} with {n8['trials']} trials × {n8['steps']:,} steps "
        f"({learning_seconds(n8):.0f} s for the {WORDS.get(len(labels), len(labels))} rows, "
        "load average "
        f"{n8['load_average_before'][0]:.1f} before the run; the learner itself took "
        f"{cell(n8, SHARED, n)['seconds']:.0f} s with the shared reward and "
        f"{cell(n8, OWN, n)['seconds']:.0f} s with its own share; {origin(n8)}):", ""]
    return "\n".join(lines + _score_table(n8))


def render_joint(scores: dict) -> str:
    joint, learned = scores["joint"], "joint learner"
    return (
        f"On `robot-grid:agents=2`, the joint learner scores {pm(joint[learned])} after "
        f"{scores['steps']:,} steps and {pm(joint['joint, untrained'])} untrained "
        f"({joint[learned]['trials']} trials, seed {scores['seed']}). The factored learner "
        f"scores {pm(cell(scores, SHARED, 2))} with the shared reward and "
        f"{pm(cell(scores, OWN, 2))} with its own share, and {pm(cell(scores, UNTRAINED, 2))} "
        "untrained. Their speeds are in the table above. The MMDP's 50-step optimum on this "
        f"model is {mmdp_optimum():.2f}.")


def mmdp_optimum() -> float:
    """The 50-step MMDP optimum of robot-grid:agents=2 at gamma 0.95 (computed, not a run)."""
    from decpomdp import load as load_problem
    from decpomdp.planning import solve_mmdp_finite

    return solve_mmdp_finite(load_problem("robot-grid:agents=2"), 50, 0.95).value


def render_reading(scores: dict, n8: dict, sweep: dict) -> str:
    (n,) = n8["agents"]
    big = lambda label: cell(n8, label, n)  # noqa: E731
    top = max(scores["agents"])
    sweep_rows = ["  | beta | alpha_win | score |", "  |---:|---:|---:|"]
    sweep_rows += [f"  | {r['beta']:g} | {step(r['alpha_win'])} | {r['mean']:.1f} |"
                   for r in sweep["rows"]]
    return "\n".join([
        "- **The shared-reward learner degrades as n grows.** With the paper's shared reward, "
        "the learner falls *below* its untrained initialisation from n = 4 on "
        f"(n = {n}: {big(SHARED)['mean']:.1f} against {big(UNTRAINED)['mean']:.1f}). The "
        "evidence points to credit assignment rather than a defect of the engines. The twins "
        "agree, the features and beliefs are checked against finite differences and brute "
        "force, and the same learner improves when everything is equal except that its TD "
        "error uses the robot's own reward share (below). Each agent's TD error contains the "
        "other n - 1 robots' arrivals and steps. Its critic sees only its own and its "
        "neighbours' marginals, so it cannot predict that part of the reward. The noise grows "
        "with n and drives the natural-gradient steps. The untrained initialisation, each "
        "robot's single-agent optimum with the interaction penalty, is good to start with, "
        "and noisy steps move away from it. Smaller steps only slow the decline. A short "
        f"sweep on seed {sweep['seed']} (`--sweep`, n = {sweep['n']}, "
        f"{sweep['trials']} trials × {sweep['steps']:,} steps) gave, with the initialisation "
        f"at {sweep['initialisation']['mean']:.1f}:",
        "",
        *sweep_rows,
        "",
        "  (`alpha_lose = 2 alpha_win` in every row.)",
        "",
        "- **With each robot's own share, learning improves on the initialisation at every "
        f"n.** At n = {n} and the larger size, {pm(big(OWN))} against {pm(big(UNTRAINED))}.",
        "- **The interaction terms help where robots meet.** With the own-share signal, the "
        "factored learner beats the same learner without them (independent learners) at "
        f"every n on the same seeds: {big(OWN)['mean']:.1f} against "
        f"{big(INDEPENDENT)['mean']:.1f} at n = {n} and {n8['steps']:,} steps, and "
        f"{cell(scores, OWN, top)['mean']:.1f} against {cell(scores, INDEPENDENT, top)['mean']:.1f}"
        f" at n = {top}. Without them, independent learners gain little over the "
        "initialisation.",
        "- **Beyond the paper.** The own-share signal, not the paper's algorithm, is what "
        f"meets the target \"learning clearly improves at n = {n}\". It is a named option, off "
        "by default."])


def render_reproduce(recs: dict[str, dict]) -> str:
    what = {"speed": "the speed table", "scores": "the score table and the figure",
            "scores_n8": "the larger size", "sweep": "the step-size sweep"}
    lines = ["To reproduce (times on this machine, noisy), then `.venv/bin/python "
             "scripts/locality_page.py --write` to render this page from the records:", "",
             "```"]
    for name in ("speed", "scores", "scores_n8", "sweep"):
        lines += [f"# {what[name]}, {minutes(recs[name])}", recs[name]["command"]]
    return "\n".join(lines + ["```"])


WIDTH = 90


def wrap(text: str) -> str:
    """Prose lines wrapped at :data:`WIDTH` (list items with a hanging indent); tables, code
    blocks and blank lines as they are."""
    out, fenced = [], False
    for line in text.split("\n"):
        if line.startswith("```"):
            fenced = not fenced
        if fenced or line.startswith("```") or not line.strip() or line.lstrip().startswith("|"):
            out.append(line)
            continue
        indent = "  " if line.startswith(("- ", "  ")) else ""
        out += textwrap.wrap(line, WIDTH, subsequent_indent=indent, break_long_words=False,
                             break_on_hyphens=False)
    return "\n".join(out)


def render(block: str, recs: dict[str, dict] | None = None) -> str:
    recs = records() if recs is None else recs
    speed, scores, n8, sweep = (recs[name] for name in RECORDS)
    return wrap({"speed": lambda: render_speed(speed, scores),
            "scores": lambda: render_scores(scores, sweep),
            "scores-n8": lambda: render_scores_n8(n8),
            "joint": lambda: render_joint(scores),
            "reading": lambda: render_reading(scores, n8, sweep),
            "reproduce": lambda: render_reproduce(recs)}[block]())


# --- docs/results.md ---

def results_row(speed: dict | None = None) -> str:
    """docs/results.md's benchmark scripts row for bench_locality.py."""
    speed = load("speed") if speed is None else speed
    fac = {n: r for (learner, n), r in speed_rows(speed).items() if learner == "factored"}
    cpu = {n: f"{r['cpu_us_per_agent_step']:.1f}" for n, r in fac.items()}
    return ("| `benchmarks/bench_locality.py` | the factored learner for n = 2 .. 32 robots: "
            "cost per agent-step and peak memory | "
            f"{cpu[2]} µs CPU per agent-step at n = 2, {cpu[8]} at n = 8, {cpu[16]} at n = 16 "
            f"({fac[16]['cpu_x_n2']:.1f}×) and {cpu[32]} at n = 32, {fac[16]['peak_mb']:.0f} MB "
            f"peak at n = 16 (load average {speed['load_average_before'][0]:.1f}-"
            f"{speed['load_average_after'][0]:.1f}, {speed['provenance']['date']}; "
            "`docs/locality.md`) |")


def results_sentence(speed: dict | None = None) -> str:
    """docs/results.md's sentence on the factored learner's cost."""
    speed = load("speed") if speed is None else speed
    fac = {n: r for (learner, n), r in speed_rows(speed).items() if learner == "factored"}
    return ("The factored learner's cost per agent-step grows with the robots an agent may "
            f"meet, not with n ({fac[16]['cpu_us_per_agent_step']:.1f} µs of CPU at 16 robots "
            f"and {fac[32]['cpu_us_per_agent_step']:.1f} µs at 32, "
            f"{fac[16]['cpu_x_n2']:.1f}× the 2-robot cost at 16; "
            "[the locality page](locality.md)).")


ROW = re.compile(r"^\| `benchmarks/bench_locality\.py` \|.*\|$", re.MULTILINE)
SENTENCE = re.compile(r"The factored learner's cost per agent-step .*?"
                      r"\[the locality page\]\(locality\.md\)\)\.", re.DOTALL)


def quoted(page: str, block: str) -> str:
    return _blocks.block(page, f"locality-{block}")


def write_results(text: str) -> str:
    """docs/results.md's text with the row and the sentence rendered (the sentence on one
    line)."""
    speed = load("speed")
    text, rows = ROW.subn(lambda _: results_row(speed), text)
    text, sentences = SENTENCE.subn(lambda _: results_sentence(speed), text)
    if (rows, sentences) != (1, 1):
        raise SystemExit(f"docs/results.md: {rows} bench_locality rows, {sentences} "
                         "sentences found (one of each expected)")
    return text


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="rewrite the pages' blocks")
    args = p.parse_args(argv)
    recs = records()
    page = PAGE.read_text()
    for block in BLOCKS:
        text = render(block, recs)
        if not args.write:
            print(f"{_blocks.markers(f'locality-{block}')[0]}\n{text}\n", end="\n")
            continue
        try:
            page = _blocks.replace_block(page, f"locality-{block}", text, blank=True,
                                         where="docs/locality.md")
        except ValueError as error:
            print(error, file=sys.stderr)
            return 1
    if not args.write:
        print(results_row(recs["speed"]), results_sentence(recs["speed"]), sep="\n\n")
        return 0
    PAGE.write_text(page)
    RESULTS.write_text(write_results(RESULTS.read_text()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
