"""The tables and figure of docs/marl.md, made from a MARL suite's records and the suite's.

    .venv/bin/python scripts/marl_page.py             # print the tables
    .venv/bin/python scripts/marl_page.py --write     # rewrite them between the page's markers
    .venv/bin/python scripts/marl_page.py --figure    # redraw docs/figures/marl.png

The MARL records are ``docs/data/marl/records.json`` (``decpomdp benchmark --marl``) where
that file exists, else ``docs/data/marl/quick-records.json`` (``--marl --quick``), or
``--records PATH``; the run's provenance is the ``runs.json`` beside it (``records.json``
-> ``runs.json``, ``quick-records.json`` -> ``quick-runs.json``). Per problem at the paper's
criterion: each MARL row (value ± s.e., frames per seed, seeds, the spread of the seeds'
means; a skipped or refused row with its reason), the paper's learner (the default
suite's ``paper`` row), the best decentralized value the default suite found (leaving
out a learner whose beliefs condition on the reward, and a row its checks found above an
upper bound: docs/guide/benchmarks.md, "What counts as decentralized") and the centralized
bound's upper end, each with its normalised score: 0 at the default suite's uniform
random, 1 at its bound's upper end (the MMDP's value where it has no bound), as
:func:`decpomdp.suite.report.normalised` defines it. tests/test_marl_page.py checks the
page against :func:`render`.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from decpomdp import _blocks
from decpomdp.suite.report import (
    LEARNER_METHODS,
    best_decentralized,
    decentralized_rows,
    fmt,
    fmt_score,
    group_rows,
    normalised,
)

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "marl.md"
FIGURE = ROOT / "docs" / "figures" / "marl.png"
DATA = ROOT / "docs" / "data" / "marl"
FULL, QUICK = DATA / "records.json", DATA / "quick-records.json"
SUITE = ROOT / "docs" / "data" / "suite" / "records.json"
THROUGHPUT = ROOT / "docs" / "data" / "marl.json"
SUITES = ROOT / "src" / "decpomdp" / "suite"
CRITERION = "paper"
#: The page's generated parts, in page order.
PARTS = ("provenance", "table", "reading", "cost")
#: The bars of the figure, in order: the MARL rows then the two references.
SERIES = ("ippo", "mappo", "qmix", "paper", "best decentralized")


def default_records() -> Path:
    """The full suite's records where they are committed, else the quick suite's."""
    return FULL if FULL.exists() else QUICK


def runs_path(records: Path) -> Path:
    return records.with_name(records.name.replace("records", "runs"))


def _rel(path: Path) -> str:
    try:
        return path.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def _int(n: int) -> str:
    return f"{n:,}"


def references(suite: dict) -> dict[str, dict]:
    """Per problem at the paper's criterion, from the default suite's records: its rows (for
    the normalisation), ``horizon``, ``discount``, the ``paper`` row, the best decentralized
    row, the best of the library's own decentralized learners (the suite's learner rows but
    the untrained ``init``, without ``tuned``, whose beliefs read the reward) and the bound's
    upper end (``None`` where missing)."""
    out: dict[str, dict] = {}
    for (problem, criterion), rows in group_rows(suite["records"]).items():
        if criterion != CRITERION:
            continue
        bounds = [r["upper"] for r in rows.values() if r["kind"] == "bound"
                  and r["status"] == "ok" and r.get("upper") is not None]
        paper = rows.get("paper")
        first = next(iter(rows.values()))
        learners = [r for m, r in decentralized_rows(rows).items()
                    if m in LEARNER_METHODS and m != "init" and r["status"] == "ok"
                    and r.get("value") is not None]
        out[problem] = {
            "rows": rows, "horizon": first["horizon"], "discount": first["discount"],
            "paper": paper if paper is not None and paper["status"] == "ok" else None,
            "best": best_decentralized(decentralized_rows(rows), suite.get("checks")),
            "learner": max(learners, key=lambda r: r["value"]) if learners else None,
            "upper": min(bounds) if bounds else None}
    return out


def marl_rows(records: dict) -> dict[str, list[dict]]:
    """``{problem: [MARL record, ...]}`` at the paper's criterion, in suite order."""
    out: dict[str, list[dict]] = {}
    for r in records["records"]:
        if r["kind"] == "marl" and r["criterion"] == CRITERION:
            out.setdefault(r["problem"], []).append(r)
    return out


def failed_checks(records: dict, problem: str, method: str) -> list[str]:
    """The names of the checks that ``method``'s row failed on ``problem``."""
    return [c["check"] for c in records.get("checks", ())
            if not c["passed"] and c["problem"] == problem and c["criterion"] == CRITERION
            and c["method"].split(" vs ")[0] == method]


def spread(record: dict) -> str:
    """The seeds' means: their range and standard deviation (one seed: says so)."""
    means = record.get("per_seed") or []
    if len(means) < 2:
        return "one seed" if means else "–"
    return (f"{fmt(min(means))} to {fmt(max(means))} "
            f"(s.d. {fmt(statistics.stdev(means))})")


def frames_text(record: dict) -> str:
    trained = record.get("frames_trained") or []
    if trained and len(set(trained)) == 1:
        return _int(trained[0])
    if trained:
        return ", ".join(_int(f) for f in trained)
    return _int(record["options"]["frames"]) if "frames" in record["options"] else "–"


def _score(ref: dict | None, value: float | None) -> float | None:
    return None if ref is None else normalised(ref["rows"], value)


def marl_line(records: dict, r: dict, ref: dict | None) -> list[str]:
    """One MARL row of the table (the problem's cell left to the caller)."""
    name = r["method"] if r.get("algorithm", r["method"]) == r["method"] else (
        f"{r['method']} ({r['algorithm']})")
    if r["status"] != "ok" or r.get("value") is None:
        why = "skipped" if r["status"] == "skipped" else "refused"
        frames = _int(r["options"]["frames"]) if "frames" in r["options"] else "–"
        seeds = str(r["options"].get("seeds", "–"))
        return [name, "–", "–", frames, seeds, "–", f"{why}: {r.get('reason')}"]
    failed = failed_checks(records, r["problem"], r["method"])
    note = "failed: " + ", ".join(failed) if failed else ""
    return [name, fmt(r["value"], r.get("stderr")), fmt_score(_score(ref, r["value"])),
            frames_text(r), str(r.get("seeds", len(r.get("per_seed") or []))), spread(r), note]


def reference_lines(ref: dict | None) -> list[list[str]]:
    """The paper's learner, the best decentralized value found and the bound's upper end."""
    if ref is None:
        return [["the default suite", "–", "–", "–", "–", "–", "no records of this problem"]]
    lines = []
    paper = ref["paper"]
    if paper is None:
        lines.append(["paper's learner (`paper`)", "–", "–", "–", "–", "–", "no ok record"])
    else:
        lines.append(["paper's learner (`paper`)", fmt(paper["value"], paper.get("stderr")),
                      fmt_score(_score(ref, paper["value"])), _int(paper["steps_per_trial"]),
                      _int(paper["n"]), "–", "one learning run per trial, tested once"])
    best = ref["best"]
    if best is None:
        lines.append(["best decentralized found", "–", "–", "–", "–", "–", "none"])
    else:
        what = "a learner's mean" if best.get("sampled") else "a planner's value"
        lines.append([f"best decentralized found (`{best['method']}`)",
                      fmt(best["value"], best.get("stderr") if best.get("sampled") else None),
                      fmt_score(_score(ref, best["value"])), "–", "–", "–", what])
    upper = ref["upper"]
    lines.append(["centralized bound's upper end", fmt(upper),
                  fmt_score(_score(ref, upper)), "–", "–", "–",
                  "" if upper is not None else "no bound row; normalised to the MMDP"])
    return lines


def render_table(records: dict, suite: dict) -> str:
    refs = references(suite)
    head = ["Problem", "Row", "Value (± s.e.)", "Normalised", "Frames per seed", "Seeds",
            "Spread over seeds", "Note"]
    lines = ["| " + " | ".join(head) + " |", "|---|---|---:|---:|---:|---:|---|---|"]
    for problem, rows in marl_rows(records).items():
        ref = refs.get(problem)
        if ref is not None and (ref["horizon"], ref["discount"]) != (
                rows[0]["horizon"], rows[0]["discount"]):
            raise ValueError(f"{problem}: the MARL records' criterion "
                             f"({rows[0]['horizon']}, {rows[0]['discount']}) is not the "
                             f"default suite's ({ref['horizon']}, {ref['discount']})")
        body = [marl_line(records, r, ref) for r in rows] + reference_lines(ref)
        for i, cells in enumerate(body):
            lines.append("| " + " | ".join([f"`{problem}`" if i == 0 else ""] + cells) + " |")
    return "\n".join(lines)


def _side(value: float, other: float) -> str:
    """Where ``value`` stands against ``other``: ``"above"``, ``"below"`` or ``"level with"``
    (equal to ``1e-9`` relative: the same policy's value, as when both never act)."""
    if abs(value - other) <= 1e-9 * (1.0 + abs(other)):
        return "level with"
    return "above" if value > other else "below"


def render_reading(records: dict, suite: dict) -> str:
    """Per problem: the best MARL row against the paper's learner and the best decentralized
    value found (normalised), the best of the library's own learners, and the rows whose
    seeds all scored the same."""
    refs = references(suite)
    lines = []
    for problem, rows in marl_rows(records).items():
        ok = [r for r in rows if r["status"] == "ok" and r.get("value") is not None]
        ref = refs.get(problem)
        if not ok or ref is None:
            continue
        best = max(ok, key=lambda r: r["value"])
        score = _score(ref, best["value"])
        text = (f"- **`{problem}`**: the best MARL row is {best['method']} "
                f"({fmt(best['value'])}, normalised {fmt_score(score)})")
        paper = ref["paper"]
        if paper is not None:
            side = _side(best["value"], paper["value"])
            text += (f", {side} the paper's learner ({fmt_score(_score(ref, paper['value']))})")
        top = ref["best"]
        if top is not None:
            side = _side(best["value"], top["value"])
            gap = _score(ref, top["value"]) - score
            text += (f", {side} the best decentralized value found ({top['method']}, "
                     f"{fmt(top['value'])}, {fmt_score(_score(ref, top['value']))}: "
                     f"{fmt(abs(top['value'] - best['value']))} or {abs(gap):.2f} normalised "
                     "apart)")
        own = ref.get("learner")
        if own is not None:
            side = _side(own["value"], best["value"])
            text += (f"; the best of the library's own learners is {own['method']} "
                     f"({fmt(own['value'])}, {fmt_score(_score(ref, own['value']))}), "
                     f"{side} it")
        same = [r["method"] for r in ok if len(set(r.get("per_seed") or [])) == 1
                and len(r.get("per_seed") or []) > 1]
        if same:
            text += (f"; every seed of {', '.join(same)} scored the same "
                     f"({', '.join(fmt(r['value']) for r in ok if r['method'] in same)})")
        lines.append(text + ".")
    return "\n".join(lines)


def _runs(records_path: Path) -> list[dict]:
    path = runs_path(records_path)
    return json.loads(path.read_text())["runs"] if path.exists() else []


def render_provenance(records: dict, records_path: Path) -> str:
    """Which records, the command and commit that made them, the versions, the checks."""
    marl = [r for rows in marl_rows(records).values() for r in rows]
    ok = [r for r in marl if r["status"] == "ok"]
    frames = sorted({int(r["options"].get("frames", 0)) for r in marl})
    seeds = sorted({int(r["options"].get("seeds", 0)) for r in marl})
    trials = sorted({int(r.get("n") or r["trials"]) for r in ok if r.get("trials")})
    problems = list(marl_rows(records))
    methods = list(dict.fromkeys(r["method"] for r in marl))
    checks = records.get("checks", [])
    failed = [c for c in checks if not c["passed"]]
    versions = list(dict.fromkeys(json.dumps(r["library"]["versions"], sort_keys=True)
                                  for r in ok if r.get("library")))
    lines = [f"- **Records**: `{_rel(records_path)}`, suite `{records['suite']}`: "
             f"{', '.join(methods)} on {len(problems)} problem"
             f"{'s' if len(problems) != 1 else ''} ({', '.join(problems)}) at the paper's "
             f"criterion; {' or '.join(_int(f) for f in frames)} environment steps (frames) "
             f"per seed, {' or '.join(map(str, seeds))} seed{'s' if seeds != [1] else ''} "
             f"per row, {' or '.join(_int(t) for t in trials)} test runs per row."]
    if records["suite"] == "marl-quick":
        lines.append(
            "- **These are the quick suite's records, a check of the machinery, not a "
            "measurement of the algorithms**: at "
            f"{' or '.join(_int(f) for f in frames)} frames a row has barely started "
            "learning, so its value says that the adapter trains, extracts and tests a "
            "policy, not how well IPPO, MAPPO or QMIX do on the problem. The full suite "
            "(below) has not been run yet.")
    if records["suite"] == "marl":
        from decpomdp.suite.spec import load_suite

        planned = [p.name for p in load_suite(SUITES / "marl.toml").problems]
        missing = [name for name in planned if name not in problems]
        if missing:
            lines.append(
                f"- **Coverage**: {len(problems)} of the MARL suite's {len(planned)} problems "
                f"so far (run with `--problems`); not yet run: {', '.join(missing)}. Each "
                "cell is the full suite's, so `decpomdp benchmark --marl` goes on from them.")
    for run in _runs(records_path):
        p = run["provenance"]
        m = p.get("machine") or {}
        lines.append(f"- **Run**: `{p['command']}`, decpomdp {p['version']} at commit "
                     f"`{p['commit']}`, {p['date']}, on {m.get('cores')} cores "
                     f"({m.get('cpu')}, Python {m.get('python')}): {run['ran']} cells in "
                     f"{run['seconds']:.0f} s.")
    for text in versions:
        v = json.loads(text)
        lines.append(f"- **Versions**: BenchMARL {v.get('benchmarl')}, TorchRL "
                     f"{v.get('torchrl')}, tensordict {v.get('tensordict')}, torch "
                     f"{v.get('torch')} (each record's `library`; its whole BenchMARL "
                     "configuration is its `marl_settings`).")
    lines.append(f"- **Checks**: {len(checks) - len(failed)} of {len(checks)} passed"
                 + ("." if not failed else "; failed: " + "; ".join(
                     f"{c['problem']} {c['check']} ({c['method']}: {c['detail']})"
                     for c in failed) + "."))
    return "\n".join(lines)


def _where(problems: dict[str, list[str]], every: list[str]) -> str:
    """The problems of one budget, each with the methods trained there at it where they are
    not all of ``every``: named up to five, else counted with the partial ones listed."""
    partial = {name: trained for name, trained in problems.items() if trained != every}
    if len(problems) <= 5:
        return ", ".join(name if name not in partial else f"{name} ({', '.join(partial[name])})"
                         for name in problems)
    listed = "; ".join(f"{name}: {', '.join(t)}" for name, t in partial.items())
    return f"the other {len(problems)} problems" + (f" ({listed})" if partial else "")


def render_cost(spec_path: Path = SUITES / "marl.toml",
                throughput_path: Path = THROUGHPUT) -> str:
    """The full suite's command and its cost, from its file (each problem's budget, its
    skips) and the measured throughput."""
    from decpomdp.suite.spec import load_suite

    spec = load_suite(spec_path)
    methods = [m for m in spec.methods if m.kind == "marl"]
    # (frames, seeds) -> the problems, each with the methods trained there at that budget
    budgets: dict[tuple[int, int], dict[str, list[str]]] = {}
    cells = skipped = 0
    seed_frames = 0
    for problem in spec.problems:
        for method in methods:
            if method.name in problem.skip:
                skipped += 1
                continue
            options = problem.options_of(method)
            frames, seeds = int(options.get("frames", 1_000_000)), int(options.get("seeds", 3))
            budgets.setdefault((frames, seeds), {}).setdefault(problem.name, []).append(
                method.name)
            cells += 1
            seed_frames += frames * seeds
    rows = json.loads(throughput_path.read_text())["throughput"]["rows"]
    seconds_per_frame = statistics.fmean(1.0 / r["frames_per_second"] for r in rows)
    measured = sorted({r["problem"] for r in rows})
    fps = sorted(r["frames_per_second"] for r in rows)
    hours = seed_frames * seconds_per_frame / 3600
    parts = []
    every = [m.name for m in methods]
    for (frames, seeds), problems in sorted(budgets.items(), reverse=True):
        parts.append(f"{seeds} seeds × {_int(frames)} frames on {_where(problems, every)}")
    return "\n".join([
        "```bash",
        "make setup-marl",
        ".venv-marl/bin/decpomdp benchmark --marl --workers 2 --out results/benchmark/marl",
        "```",
        "",
        f"`{_rel(spec_path)}` has {len(spec.problems)} problems × {len(methods)} MARL "
        f"methods: {cells} MARL cells to train"
        + (f" ({skipped} skipped by the file, with their reasons)" if skipped else "")
        + f", {'; '.join(parts)}. Training ran at {_int(fps[0])} to "
        f"{_int(fps[-1])} environment steps per second on one core on "
        f"{' and '.join(measured)} (`{_rel(throughput_path)}`, "
        "[the guide's table](guide/marl.md#why-benchmarl-and-what-it-costs)): about "
        f"{hours:.1f} core-hours of training for the MARL cells, if the other problems train "
        "as fast (a cell the adapter refuses before training costs nothing; the test runs, "
        "the bound and MMDP cells come on top)."])


def render(records_path: Path | None = None, suite_path: Path = SUITE) -> dict[str, str]:
    """The page's generated parts: ``{part: markdown}`` for each of :data:`PARTS`."""
    records_path = records_path or default_records()
    records = json.loads(records_path.read_text())
    suite = json.loads(suite_path.read_text())
    return {"provenance": render_provenance(records, records_path),
            "table": render_table(records, suite),
            "reading": render_reading(records, suite), "cost": render_cost()}


def scores(records: dict, suite: dict) -> dict[str, dict[str, float | None]]:
    """``{problem: {series: normalised score}}`` for the figure (:data:`SERIES`)."""
    refs = references(suite)
    out: dict[str, dict[str, float | None]] = {}
    for problem, rows in marl_rows(records).items():
        ref = refs.get(problem)
        by = {r["method"]: r for r in rows}
        row: dict[str, float | None] = {}
        for name in SERIES:
            r = (by.get(name) if name in ("ippo", "mappo", "qmix") else
                 None if ref is None else ref["paper" if name == "paper" else "best"])
            ok = r is not None and r["status"] == "ok" and r.get("value") is not None
            row[name] = _score(ref, r["value"]) if ok else None
        out[problem] = row
    return out


def write_figure(records_path: Path, path: Path = FIGURE, suite_path: Path = SUITE) -> None:
    """Bars of the normalised scores per problem (MARL rows, the paper's learner, the best
    decentralized value found), as docs/figures/benchmarks.png draws the suite's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    records = json.loads(records_path.read_text())
    table = scores(records, json.loads(suite_path.read_text()))
    problems = list(table)
    x = np.arange(len(problems))
    width = 0.8 / len(SERIES)
    fig, ax = plt.subplots(figsize=(max(5.0, 0.9 * len(problems) + 3), 3.6))
    values = []
    for j, name in enumerate(SERIES):
        ys = [np.nan if table[p][name] is None else table[p][name] for p in problems]
        values += [y for y in ys if not np.isnan(y)]
        ax.bar(x + (j - len(SERIES) / 2 + 0.5) * width, ys, width,
               label="paper's learner" if name == "paper" else name)
    ax.axhline(0, color="k", lw=0.5)
    ax.axhline(1, color="k", lw=0.5, ls="--")
    ax.set_xticks(x, problems, rotation=30 if len(problems) > 4 else 0,
                  ha="right" if len(problems) > 4 else "center", fontsize=8)
    ax.set_ylabel("normalised score")
    ax.set_ylim(min([-0.1] + values) - 0.05, max([1.0] + values) + 0.35)
    frames = sorted({int(r["options"].get("frames", 0))
                     for rows in marl_rows(records).values() for r in rows})
    ax.set_title(f"{records['suite']} ({' or '.join(_int(f) for f in frames)} frames per seed)\n"
                 "0 = uniform random, 1 = centralized bound's upper end", fontsize=9)
    ax.legend(fontsize=7, ncol=len(SERIES), loc="upper center")
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)
    tmp.replace(path)


def quoted(page: str, part: str) -> str:
    return _blocks.block(page, f"marl-{part}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--records", type=Path, default=None,
                   help="the MARL records (default: docs/data/marl/records.json if it "
                        "exists, else docs/data/marl/quick-records.json)")
    p.add_argument("--write", action="store_true", help="rewrite docs/marl.md's tables")
    p.add_argument("--figure", action="store_true", help="redraw docs/figures/marl.png")
    args = p.parse_args(argv)
    records_path = args.records or default_records()
    parts = render(records_path)
    if args.figure:
        write_figure(records_path)
        print(f"wrote {_rel(FIGURE)}")
    if not args.write:
        if not args.figure:
            print("\n\n".join(parts[k] for k in PARTS))
        return 0
    page = PAGE.read_text()
    for part in PARTS:
        try:
            page = _blocks.replace_block(page, f"marl-{part}", parts[part],
                                         where="docs/marl.md")
        except ValueError as error:
            print(error, file=sys.stderr)
            return 1
    PAGE.write_text(page)
    print(f"wrote {_rel(PAGE)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
