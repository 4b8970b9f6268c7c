"""The benchmark numbers of docs/sweeps.md, docs/learner.md, docs/mbdp.md and docs/results.md,
made from the committed records of the benchmark scripts.

    .venv/bin/python scripts/bench_pages.py            # print the blocks and rows
    .venv/bin/python scripts/bench_pages.py --write    # rewrite them in the pages

The records, each written by its script's ``--json`` (the command is in the record):

- ``docs/data/bench/sweeps.json``: ``python benchmarks/bench_sweeps.py --json ...``;
- ``docs/data/bench/learner.json``: ``.venv/bin/python benchmarks/bench_learner.py
  --cold-compile --json ...``;
- ``docs/data/bench/mbdp_targets.json``, ``mbdp_suite.json``, ``mbdp_monte_carlo.json`` and
  ``mbdp_plain.json``: ``.venv/bin/python benchmarks/bench_mbdp.py ... --json ...``;
- ``docs/data/bench/read.json``: ``.venv/bin/python benchmarks/bench_read.py --json ...``;
- ``docs/data/bench/bound.json``: ``.venv/bin/python benchmarks/bench_bound.py --problems
  dectiger --json ...`` (the grid's bracket and time in docs/results.md's row are Table 1's
  and ``docs/data/measurements.json``'s).

A block is the text between a page's ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``
(:data:`BLOCKS`); a row of docs/results.md's benchmark scripts table is the line that
starts with its script's cell (:data:`ROWS`). tests/test_bench_pages.py checks the pages
against :func:`render` and :func:`row`, and the pages' claims against the records.
"""

from __future__ import annotations

import argparse
import datetime
import json
import re
import statistics
import sys
import textwrap
from pathlib import Path

from decpomdp import _blocks

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data" / "bench"
SWEEPS, LEARNER, MBDP, RESULTS = (ROOT / "docs" / name for name in (
    "sweeps.md", "learner.md", "mbdp.md", "results.md"))
#: Each block's page.
BLOCKS = {"bench-sweeps": SWEEPS, "bench-learner": LEARNER, "bench-floor": LEARNER,
          "bench-compile": LEARNER, "bench-learner-floor": RESULTS,
          "bench-mbdp-monte-carlo": MBDP, "bench-mbdp-plain": MBDP, "bench-mbdp-times": MBDP}
#: docs/results.md's rows, by the script they start with.
ROWS = {"bench-learner": "| `benchmarks/bench_learner.py` |",
        "bench-sweeps": "| `benchmarks/bench_sweeps.py` |",
        "bench-read": "| `benchmarks/bench_read.py` |",
        "bench-mbdp": "| `benchmarks/bench_mbdp.py` |",
        "bench-bound": "| `benchmarks/bench_bound.py` |",
        "bench-reproduce": "| `benchmarks/bench_reproduce.py` |"}
#: bench_mbdp.py's records, by what they hold.
MBDP_RECORDS = ("mbdp_targets", "mbdp_suite", "mbdp_monte_carlo", "mbdp_plain")


#: How a Markdown list, heading, table or quote line starts.
BLOCK_START = re.compile(r"[-*+#|>]|\d+\. ")


def wrap(text: str) -> str:
    """A paragraph as the pages' source has it: lines of at most 92 characters, none of them
    starting the way a Markdown list, heading or table line does (a line that would, such as
    a command's ``--option`` or a negative number, takes the word before it along)."""
    lines = textwrap.wrap(text, width=92, break_long_words=False, break_on_hyphens=False)
    for i in range(1, len(lines)):
        while BLOCK_START.match(lines[i]) and " " in lines[i - 1]:
            head, word = lines[i - 1].rsplit(" ", 1)
            lines[i - 1], lines[i] = head, f"{word} {lines[i]}"
    out = "\n".join(lines)
    assert not any(BLOCK_START.match(line) for line in lines), out
    return out


def load(name: str) -> dict:
    return json.loads((DATA / f"{name}.json").read_text())


def load_data(name: str) -> dict:
    """A file of docs/data/ (``table1.json``, ``measurements.json``)."""
    return json.loads((ROOT / "docs" / "data" / name).read_text())


def _date(record: dict) -> str:
    day = datetime.date.fromisoformat(record["provenance"]["date"])
    return f"{day.day} {day:%B} {day.year}"


def _commit(record: dict) -> str:
    commit = record["provenance"]["commit"]
    return f"`{commit[:7]}`" + (" with local changes" if commit.endswith("+dirty") else "")


def _load(record: dict) -> str:
    """The one-minute load average before and after the run."""
    return (f"load average {record['load_average_before'][0]:.1f} before the run, "
            f"{record['load_average_after'][0]:.1f} after")


def _machine(record: dict) -> str:
    m = record["provenance"]["machine"]
    cpu = record.get("cpu")
    detail = ""
    if cpu and cpu.get("family") is not None:
        detail = f" (family {cpu['family']}, model {cpu['model']}"
        detail += f"; Numba's target `{cpu['compiler_target']}`)" if cpu.get(
            "compiler_target") else ")"
    return f"{m['cpu']}{detail}, {m['cores']} cores"


def _source(name: str, record: dict) -> str:
    """Where a record comes from: its file, commit, date, machine, load and duration."""
    return (f"`docs/data/bench/{name}.json`: commit {_commit(record)}, {_date(record)}, "
            f"{_machine(record)}, shared with other work: {_load(record)}; "
            f"{_seconds(record['seconds'])} s in all")


def _seconds(x: float) -> str:
    return f"{x:.1f}" if x < 10 else f"{x:.0f}"


def _span(values: list[float]) -> str:
    """Seconds as the pages give a spread: ``1.4-2.3``, or one value."""
    low, high = f"{min(values):.1f}", f"{max(values):.1f}"
    return low if low == high else f"{low}-{high}"


def _about(x: float) -> str:
    """A count to two significant digits: 8,733 -> 8,700."""
    return f"{float(f'{x:.2g}'):,.0f}"


def _k(rate: float) -> str:
    """Agent-steps per second as the pages write them: 644k, 2.5k."""
    return f"{rate / 1e3:.0f}k" if rate >= 1e4 else f"{rate / 1e3:.1f}k"


# --- docs/sweeps.md ---

def sweeps_rows(record: dict) -> dict[tuple[str, int, int], dict]:
    return {(r["backend"], r["workers"], r["threads"]): r for r in record["rows"]}


def round_ratio(record: dict, a: tuple[str, int, int], b: tuple[str, int, int]) -> list[float]:
    """Cells per second of configuration ``a`` over ``b``'s, round by round."""
    rate = {(r["round"], r["backend"], r["workers"], r["threads"]): r["cells"] / r["seconds"]
            for r in record["runs"]}
    return [rate[(k, *a)] / rate[(k, *b)] for k in range(record["repeats"])]


def render_sweeps() -> str:
    d = load("sweeps")
    s = d["sweep"]
    cpus = d["cpus"]
    one = round_ratio(d, ("local", 1, 1), ("local", 1, cpus))
    ray = round_ratio(d, ("ray", 2, 1), ("ray", 1, 1))
    starts = [r["start_s"] for r in d["rows"] if r["backend"] == "ray"]
    lines = [wrap(f"`{d['command']}` (`docs/data/bench/sweeps.json`: commit {_commit(d)}, "
                  f"{_date(d)}, {_machine(d)}, shared with other work: {_load(d)}; "
                  f"{d['seconds']:.0f} s in all), default sizes ({s['cells']} cells × "
                  f"{s['trials']} trials × {s['steps']:,} steps), {d['repeats']} rounds of "
                  "every configuration; cells/s is the median of the rounds, the range their "
                  "lowest and highest, and the last column the median of each round's ratio "
                  f"to local with 1 worker and {cpus} threads:"), "",
             "| backend | workers | threads per cell | start s | cells/s | range | "
             "vs local-1 |", "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in d["rows"]:
        low, high = r["cells_per_s_range"]
        lines.append(f"| {r['backend']} | {r['workers']} | {r['threads']} | "
                     f"{r['start_s']:.1f} | {r['cells_per_s']:.2f} | {low:.2f}-{high:.2f} | "
                     f"{r['vs_local_1']:.2f} |")
    lines += ["", wrap(f"Local with one worker ran as fast with one Numba thread per cell as with "
              f"{cpus}, or faster, in each round ({', '.join(f'{x:.2f}' for x in one)} times "
              f"the rate), and Ray with 2 workers ran at {statistics.median(ray):.2f} times "
              f"Ray with 1 (median of the rounds), far from the 2 times that two idle cores "
              f"would allow. Starting a local Ray took {min(starts):.1f}-{max(starts):.1f} s. "
              f"The {len(d['runs'])} tables were "
              f"{'identical' if d['identical_tables'] else 'not all identical'}.")]
    return "\n".join(lines)


def row_sweeps() -> str:
    d = load("sweeps")
    rates = [r["cells_per_s"] for r in d["rows"]]
    return (f"{ROWS['bench-sweeps']} sweep cells per second: local and Ray, 1 and 2 workers | "
            f"{min(rates):.1f}-{max(rates):.1f} cells/s ({d['sweep']['cells']} small cells, "
            f"medians of {d['repeats']} rounds at load average "
            f"{d['load_average_before'][0]:.1f}; `docs/sweeps.md`) |")


# --- docs/learner.md, docs/results.md ---

def learner_rows(record: dict) -> tuple[dict, dict, dict]:
    """The compiled run with the default threads, the one-thread run, the reference run."""
    rows = record["rows"]
    full = next(r for r in rows if r["engine"] == "compiled" and r["threads"] ==
                record["threads"])
    one = next(r for r in rows if r["engine"] == "compiled" and r["threads"] == 1)
    ref = next(r for r in rows if r["engine"] == "reference")
    return full, one, ref


def render_learner() -> str:
    d = load("learner")
    full, one, ref = learner_rows(d)
    floor, target = d["floor"], d["target"]
    lines = [wrap(f"`{d['command']}` (`docs/data/bench/learner.json`: commit {_commit(d)}, "
                  f"{_date(d)}, {_machine(d)}, shared with other work: {_load(d)}; "
                  f"{d['seconds']:.0f} s in all, the cold compile included):"), "",
             "| engine | threads | trials × steps | wall s | agent-steps/s | "
             "CPU µs per agent-step |", "|---|---:|---:|---:|---:|---:|"]
    for r in (full, one, ref):
        median = f" (median of {r['median_of']})" if r["median_of"] > 1 else ""
        cpu = "—" if r["cpu_ns_per_agent_step"] is None else \
            f"{r['cpu_ns_per_agent_step'] / 1e3:.2f}"
        lines.append(f"| {r['engine']} | {r['threads']} | {r['trials']:,} × {r['steps']:,} | "
                     f"{r['wall_s']:.2f}{median} | {_k(r['agent_steps_per_s'])} | {cpu} |")
    runs = ", ".join(f"{r['wall']:.1f}" for r in d["runs"])
    verdict = ("meets it" if full["wall_s"] <= target["seconds"] else
               f"misses it by {full['wall_s'] / target['seconds']:.1f}×")
    lines += ["", wrap(f"The compiled engine runs about {d['compiled_vs_reference']:.0f}× as many "
              f"agent-steps per second as the reference engine (the full size's runs took "
              f"{runs} s; peak memory {d['peak_mb']:.0f} MB). The {target['seconds']:.0f} s "
              f"target that `bench_learner.py` prints for this size "
              f"({target['agent_steps_per_s'] / 1e6:.2f} M agent-steps/s): this run {verdict}. "
              f"The [arithmetic floor](#the-arithmetic-floor), "
              f"{floor['agent_steps_per_s'] / 1e6:.1f} M agent-steps/s on {floor['cores']} idle "
              f"cores, is missed by {floor['agent_steps_per_s'] / full['agent_steps_per_s']:.1f}× "
              f"in wall time at this load, and by {floor['kernel_vs_floor']:.1f}× in CPU "
              "time.")]
    return "\n".join(lines)


def render_floor() -> str:
    d = load("learner")
    c, ns, floor = d["count"], d["ns_per_operation"], d["floor"]
    full, one, _ = learner_rows(d)
    exp_share = c["exp"] * ns["exp"] / floor["ns"]
    return wrap(
        f"The floor that the rest of these docs refer to: one agent-step on the grid, counted "
        f"by `bench_learner.py` (`operation_count`) from "
        f"the model's sizes ({c['states']} states, {c['joint_actions']} joint actions, "
        f"{c['tracking']} tracking) and the mean belief support along a reference trial "
        f"({c['support_rows']:.1f} states): about {_about(c['flops'])} flops "
        f"({_about(c['flops_rows'])} on the support's rows: the lazy sync, the four sums and "
        f"the `w` update; {_about(c['flops_belief'])} in the belief update), about "
        f"{_about(c['divisions'])} divisions and at most {c['exp']} exponentials. The same "
        f"run measures this machine's "
        f"best time for each, in loops of independent operations compiled as the kernel is "
        f"(`error_model=\"numpy\"`, no fastmath, so no FMA): {ns['flop']:.4f} ns per flop and "
        f"{ns['division']:.3f} ns per division (in vectorisable loops), {ns['exp']:.1f} ns per "
        f"`exp` (a call, as in the kernel). So the arithmetic of an agent-step costs at least "
        f"{floor['ns']:.0f} ns ({exp_share:.0%} of it the exponentials): with "
        f"{floor['cores']} cores busy and nothing else, at most about "
        f"{floor['agent_steps_per_s'] / 1e6:.1f} M agent-steps per second. The kernel runs at "
        f"{full['cpu_ns_per_agent_step'] / 1e3:.2f} µs of CPU per agent-step with "
        f"{full['threads']} threads and {one['cpu_ns_per_agent_step'] / 1e3:.2f} µs with one, "
        f"{floor['kernel_vs_floor']:.1f}× above the floor.")


def render_compile() -> str:
    d = load("learner")
    cc = d["cold_compile_cpu_seconds"]
    return wrap(f"With a cold cache (an empty `NUMBA_CACHE_DIR`; `bench_learner.py "
                f"--cold-compile` times them in a child process) the first `learn` on "
                f"paper-grid, which compiles `_learn_trials`, takes {cc['learn_cpu']:.0f} s of "
                f"CPU, and the first `evaluate`, which compiles `_evaluate_runs`, "
                f"{cc['evaluate_cpu']:.0f} s, on the machine of the run above.")


def render_learner_floor() -> str:
    """docs/results.md's paragraph on where the learner's time goes."""
    d = load("learner")
    c, floor = d["count"], d["floor"]
    full, one, _ = learner_rows(d)
    return wrap(f"Where the learner's time goes: on the machine of `bench_learner.py`'s run the "
            f"arithmetic of one agent-step on the grid has a floor of about {floor['ns']:.0f} ns "
            f"(about {_about(c['flops'])} flops, {_about(c['divisions'])} divisions and "
            f"{c['exp']} exponentials at the machine's best measured time for each), so at "
            f"most about "
            f"{floor['agent_steps_per_s'] / 1e6:.1f} M agent-steps/s with both cores busy, "
            f"derived in [the learner's page](learner.md#the-arithmetic-floor). The compiled "
            f"kernel runs at {full['cpu_ns_per_agent_step'] / 1e3:.2f} µs of CPU per agent-step "
            f"there ({one['cpu_ns_per_agent_step'] / 1e3:.2f} µs single-threaded), "
            f"{floor['kernel_vs_floor']:.1f}× above the floor.")


def row_learner() -> str:
    d = load("learner")
    full, one, _ = learner_rows(d)
    floor, cc = d["floor"], d["cold_compile_cpu_seconds"]
    return (f"{ROWS['bench-learner']} paper-grid, 2,000 × 10,000 steps: compiled engine "
            f"against the reference engine | {full['wall_s']:.1f} s, "
            f"{_k(full['agent_steps_per_s'])} agent-steps/s (median of {full['median_of']}) at "
            f"load average {d['load_average_before'][0]:.1f} ({_date(d)}, commit "
            f"{_commit(d)}, {d['provenance']['machine']['cpu']} family {d['cpu']['family']}); "
            f"{full['cpu_ns_per_agent_step'] / 1e3:.2f} µs of CPU per agent-step "
            f"({one['cpu_ns_per_agent_step'] / 1e3:.2f} µs with one thread); about "
            f"{d['compiled_vs_reference']:.0f}× the reference engine; the arithmetic floor of "
            f"`docs/learner.md` ({floor['agent_steps_per_s'] / 1e6:.1f} M agent-steps/s on "
            f"{floor['cores']} cores) is missed by "
            f"{floor['agent_steps_per_s'] / full['agent_steps_per_s']:.1f}× in wall time, "
            f"{floor['kernel_vs_floor']:.1f}× in CPU time; a cold compile takes "
            f"{cc['learn_cpu']:.0f} s + {cc['evaluate_cpu']:.0f} s of CPU |")


# --- docs/mbdp.md, docs/results.md's rows of bench_mbdp, bench_read, bench_bound ---

def always_listen(horizon: int, discount: float) -> float:
    """Dec-Tiger's always-listen value: -2 per step (docs/spec.md's landmark)."""
    return -2.0 * sum(discount ** t for t in range(horizon))


def mbdp_cases(name: str) -> dict[tuple[str, int, float, int], dict]:
    """``(problem, horizon, discount, max_trees)`` -> the row of bench_mbdp's record ``name``."""
    return {(r["problem"], r["horizon"], r["discount"], r["max_trees"]): r
            for r in load(name)["rows"]}


def mbdp_runs(problem: str) -> list[tuple[str, dict]]:
    """Every timed run at the defaults of ``problem`` at H = 50, gamma 0.95, K = 5:
    (record, row), from the records other than the paper's MBDP."""
    return [(name, r) for name in MBDP_RECORDS if name != "mbdp_plain"
            for key, r in mbdp_cases(name).items() if key == (problem, 50, 0.95, 5)]


def plain_split(record: dict) -> tuple[list[int], list[int], float]:
    """The plain record's K at always-listen, the other K, and always-listen's value."""
    rows = sorted(record["rows"], key=lambda r: r["max_trees"])
    always = always_listen(rows[0]["horizon"], rows[0]["discount"])
    stall = [r["max_trees"] for r in rows if abs(r["value"] - always) < 1e-6]
    return stall, [r["max_trees"] for r in rows if r["max_trees"] not in stall], always


def render_mbdp_monte_carlo() -> str:
    d = load("mbdp_monte_carlo")
    (r,) = d["rows"]
    mc = r["monte_carlo"]
    within = "within" if abs(mc["mean"] - r["value"]) <= mc["stderr"] else "more than"
    return wrap(f"With {mc['episodes']:,} runs instead of 2,000 (the same seed, "
                f"{mc['seed']}) the Monte Carlo estimate is {mc['mean']:.3f} ± "
                f"{mc['stderr']:.3f}, {within} one standard error of the exact "
                f"{r['value']:.4f}; the planning run took {r['seconds']:.1f} s. Measured by "
                f"`{d['command']}` ({_source('mbdp_monte_carlo', d)}).")


def render_mbdp_plain() -> str:
    d = load("mbdp_plain")
    stall, other, always = plain_split(d)
    rows = {r["max_trees"]: r for r in d["rows"]}
    r0 = rows[stall[0]]
    best = max((rows[k] for k in other), key=lambda r: r["value"])
    default = load("mbdp_monte_carlo")["rows"][0]
    seconds = [r["seconds"] for r in d["rows"]]
    return wrap(f"`{d['command']}` ({_source('mbdp_plain', d)}): at gamma {r0['discount']:g} "
                f"and H = {r0['horizon']}, plain MBDP returns always-listen's {always:.4f} for "
                f"K = {stall[0]} to {stall[-1]}. From K = {other[0]} to {other[-1]} it keeps "
                f"other trees too, but its best value, {best['value']:.4f} at K = "
                f"{best['max_trees']}, stays far below the counting controllers' "
                f"{r0['target']:g} and the {default['value']:.4f} that the defaults reach "
                f"with K = {default['max_trees']}. Each run took {_span(seconds)} s.")


def _mbdp_table(rows: list[dict], with_k: bool) -> list[str]:
    head = "| problem | H | γ | " + ("K | " if with_k else "") + \
        "BR | value | target | belief backups | seconds |"
    align = "|---|---:|---:|" + ("---:|" if with_k else "") + "---:|---:|---:|---:|---:|"
    lines = [head, align]
    for r in rows:
        target = "–" if r["target"] is None else f"{r['target']:g}"
        lines.append(f"| {r['problem']} | {r['horizon']} | {r['discount']:g} | "
                     + (f"{r['max_trees']} | " if with_k else "")
                     + f"{r['improve_rounds']} | {r['value']:.4f} | {target} | "
                     f"{r['work']:,} | {r['seconds']:.2f} |")
    return lines


def render_mbdp_times() -> str:
    targets, suite = load("mbdp_targets"), load("mbdp_suite")
    ks = sorted({r["max_trees"] for r in suite["rows"]})
    kt = [str(k) for k in sorted({r["max_trees"] for r in targets["rows"]})]
    return "\n".join([
        wrap("Two runs of `bench_mbdp.py`, each case once, at the defaults otherwise (seed 0, "
             "three passes, at most four best-response rounds; BR is the rounds run). The "
             f"targets, with K = {', '.join(kt[:-1])} and {kt[-1]}:"), "",
        wrap(f"`{targets['command']}` ({_source('mbdp_targets', targets)})."), "",
        *_mbdp_table(targets["rows"], with_k=True), "",
        wrap(f"Five problems at two horizons and both discounts, K = "
             f"{', '.join(map(str, ks))}: `{suite['command']}` "
             f"({_source('mbdp_suite', suite)})."), "",
        *_mbdp_table(suite["rows"], with_k=False), "",
        wrap("No case was cut short by its time limit, and where the suite's records hold the "
             "same case (the same seed, under a work budget that it did not reach) they hold "
             "the same value."),
    ])


def row_mbdp() -> str:
    parts, loads, records = [], [], set()
    for problem, label in (("dectiger", "Dec-Tiger h = 50, K = 5"), ("paper-grid", "paper-grid")):
        runs = mbdp_runs(problem)
        values = {f"{r['value']:.2f}" for _, r in runs}
        assert len(values) == 1, (problem, values)
        parts.append(f"{label}: {values.pop()} in {_span([r['seconds'] for _, r in runs])} s")
        records |= {name for name, _ in runs}
    for name in records:
        loads += load(name)["load_average_before"][:1] + load(name)["load_average_after"][:1]
    d = load("mbdp_targets")
    return (f"{ROWS['bench-mbdp']} MBDP value and time per problem, horizon and `max_trees` | "
            f"{'; '.join(parts)} (the runs of `docs/mbdp.md`, load average "
            f"{min(loads):.1f}-{max(loads):.1f}, {_date(d)}, commit {_commit(d)}) |")


def row_read() -> str:
    d = load("read")
    rows = {r["problem"]: r for r in d["rows"]}
    big = rows.pop("fireFighting_2_4_3")
    slowest = max(rows.values(), key=lambda r: r["wall_s"])
    return (f"{ROWS['bench-read']} read time of every bundled file | fireFighting_2_4_3 "
            f"{big['wall_s']:.1f} s ({big['cpu_s']:.1f} s CPU), every other file at most "
            f"{slowest['wall_s']:.2f} s ({slowest['problem']}); median of {d['repeat']} reads "
            f"at load average {d['load_average_before'][0]:.1f} ({_date(d)}, commit "
            f"{_commit(d)}; `docs/data/bench/read.json`) |")


def row_bound() -> str:
    d = load("bound")
    (tiger,) = [r for r in d["rows"] if r["problem"] == "dectiger"]
    grid = next(r for r in load_data("table1.json")["rows"] if r["problem"] == "paper-grid")
    alone = next(r for r in load_data("measurements.json")["bench_load"]["rows"]
                 if r["command"].startswith("decpomdp bound paper-grid"))["seconds_alone"]
    backups = f"{grid['pomdp_detail']['work'] / 1e6:.2f} million point backups"
    return (f"{ROWS['bench-bound']} the centralized POMDP bound: bracket, gap and time | "
            f"paper-grid h = 50: [{grid['pomdp_lower']:.3f}, {grid['pomdp_upper']:.3f}] "
            f"(converged to 1%, {backups}) in {alone:.0f} s (`benchmarks/bench_load.py`, alone, "
            f"on the Zen 1 machine of `docs/data/measurements.json`); Dec-Tiger: "
            f"{tiger['gap'] * 100:.1f}% in {tiger['seconds']:.1f} s "
            f"(`bench_bound.py --problems dectiger` at load average "
            f"{d['load_average_before'][0]:.1f}, {_date(d)}, commit {_commit(d)}; "
            "`docs/bound.md`) |")


def row_reproduce() -> str:
    """What bench_reproduce.py measures, and the one committed run of ``decpomdp reproduce``
    at its defaults: the run that wrote Table 1 (``docs/data/table1.provenance.json``)."""
    d = load_data("table1.provenance.json")
    day = datetime.date.fromisoformat(d["date"])
    return (f"{ROWS['bench-reproduce']} the default `decpomdp reproduce`: first run, cold "
            "Numba cache, warm; time per part | the committed run of Table 1 (`"
            f"{d['command']}`, no cache): {d['wall_seconds']:.0f} s in all, commit "
            f"`{d['commit']}`, {day.day} {day:%B} {day.year}, {d['machine']['cpu']}, "
            f"{d['machine']['cores']} cores, beside another job "
            "(`docs/data/table1.provenance.json`) |")


RENDER = {"bench-sweeps": render_sweeps, "bench-learner": render_learner,
          "bench-floor": render_floor, "bench-compile": render_compile,
          "bench-learner-floor": render_learner_floor,
          "bench-mbdp-monte-carlo": render_mbdp_monte_carlo, "bench-mbdp-plain": render_mbdp_plain,
          "bench-mbdp-times": render_mbdp_times}
ROW = {"bench-learner": row_learner, "bench-sweeps": row_sweeps, "bench-read": row_read,
       "bench-mbdp": row_mbdp, "bench-bound": row_bound,
       "bench-reproduce": row_reproduce}


def render(name: str) -> str:
    """The text of block ``name``."""
    return RENDER[name]()


def row(name: str) -> str:
    """docs/results.md's row of benchmark ``name``."""
    return ROW[name]()


def quoted(page: str, name: str) -> str:
    return _blocks.block(page, name)


def quoted_row(page: str, name: str) -> str:
    lines = [line for line in page.splitlines() if line.startswith(ROWS[name])]
    if len(lines) != 1:
        raise ValueError(f"docs/results.md has {len(lines)} rows for {ROWS[name]}")
    return lines[0]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="rewrite the pages' blocks and rows")
    args = p.parse_args(argv)
    if not args.write:
        for name in RENDER:
            print(f"{BLOCKS[name].relative_to(ROOT)} {name}:\n{render(name)}\n")
        for name in ROW:
            print(f"docs/results.md row {name}:\n{row(name)}\n")
        return 0
    for path in dict.fromkeys(BLOCKS.values()):
        page = path.read_text()
        for name in (n for n, p in BLOCKS.items() if p == path):
            try:
                page = _blocks.replace_block(page, name, render(name),
                                             where=str(path.relative_to(ROOT)))
            except ValueError as error:
                print(error, file=sys.stderr)
                return 1
        if path == RESULTS:
            for name in ROW:
                old = quoted_row(page, name)
                page = page.replace(old, row(name))
        path.write_text(page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
