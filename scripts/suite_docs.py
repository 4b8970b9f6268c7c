"""Write docs/benchmarks.md, its figure, docs/results.md's suite summary and README's
results summary from the committed data.

    .venv/bin/python scripts/suite_docs.py            # write them
    .venv/bin/python scripts/suite_docs.py --check    # exit 1 if a page differs from the data

The data are docs/data/suite/{records,runs}.json, copied from the results folder of
`decpomdp benchmark` (docs/benchmarks.md says which run made them), and, for README's
line on Table 1, docs/data/table1.json; tests/test_suite_docs.py runs --check's comparison.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from decpomdp import _blocks

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data" / "suite"
PAGE = ROOT / "docs" / "benchmarks.md"
FIGURE = ROOT / "docs" / "figures" / "benchmarks.png"
README = ROOT / "README.md"
RESULTS = ROOT / "docs" / "results.md"
START, END = _blocks.markers("suite-summary")
HEADLINE_START, HEADLINE_END = _blocks.markers("suite-headline")
INTRO = (
    "Every bundled problem against every method, at the paper's criterion and the "
    "literature's: the tables below are generated from `docs/data/suite/records.json` "
    "(`scripts/suite_docs.py`); `docs/data/suite/timings.json` has each record's seconds "
    "and provenance. The suite, its budgets and its checks: "
    "[the guide](guide/benchmarks.md)."
)


def reading(records: list[dict]) -> str:
    """What the `tuned` and `robust` columns are: their trials, and which is decentralized."""
    trials: dict[int, set[str]] = {}
    for r in records:
        if r["method"] in ("tuned", "robust") and r["status"] == "ok":
            trials.setdefault(r["trials"], set()).add(r["problem"])
    most = max(trials, key=lambda n: len(trials[n]))
    others = "".join(f"; {n} on {', '.join(sorted(trials[n]))}" for n in sorted(trials)
                     if n != most)
    return ("The `tuned` and `robust` columns are the suite's runs of those presets "
            f"({most:,} trials{others}); Table 1's runs of them, 2,000 trials, are "
            "`docs/data/table1_tuned.md` and `docs/data/table1_robust.md`. `tuned` conditions "
            "its beliefs on the reward, so its values are not decentralized ([what counts as "
            "decentralized](guide/benchmarks.md#what-counts-as-decentralized)): GridSmall's "
            "two failed checks are that.")


def provenance(folder: Path = DATA) -> str:
    """One paragraph on the runs that made the data, from ``runs.json``: how many, when, at
    which commits and on which machine (each run's command and notes stay in the file)."""
    runs = json.loads((folder / "runs.json").read_text(encoding="utf-8"))["runs"]
    p = [run["provenance"] for run in runs]
    commits = list(dict.fromkeys(str(x["commit"])[:7] + ("+dirty" if "+dirty" in str(
        x["commit"]) else "") for x in p))
    machines = sorted({f"{x['machine']['cores']} cores of {x['machine']['cpu']}" for x in p})
    seconds = sum(float(run.get("seconds", 0)) for run in runs)
    cells = sum(int(run.get("ran", 0)) for run in runs)
    dates = sorted({x["date"] for x in p})
    return (f"Made by {len(runs)} runs of `decpomdp benchmark` from {dates[0]} to {dates[-1]} "
            f"({cells} cells run, {seconds:.0f} s wall in all, on {' and '.join(machines)}), "
            f"at {len(commits)} commits ({', '.join(commits)}): the records do not all come "
            "from one commit. Each record's commit and seconds are in "
            "`docs/data/suite/timings.json`; each run's command, cells, wall time and notes in "
            "`docs/data/suite/runs.json`.")


def load() -> tuple[dict, str]:
    data = json.loads((DATA / "records.json").read_text(encoding="utf-8"))
    return data, INTRO + "\n\n" + provenance(DATA) + "\n\n" + reading(data["records"])


def page_text(data: dict, preamble: str) -> str:
    from decpomdp.suite.report import summary_markdown

    return summary_markdown(data["records"], data["checks"], title=data["suite"],
                            figure="figures/benchmarks.png", preamble=preamble)


def readme_block(data: dict) -> str:
    """README's results summary: a line on Table 1, one on the suite, one on the data."""
    from decpomdp.suite.report import CLOSE, paper_gaps

    table = json.loads((ROOT / "docs" / "data" / "table1.json").read_text(encoding="utf-8"))
    rows = {row["problem"]: row for row in table["rows"]}
    grid, tiger = rows["paper-grid"], rows["dectiger"]
    records, checks = data["records"], data["checks"]
    problems = {r["problem"] for r in records}
    criteria = list(dict.fromkeys(r["criterion"] for r in records))
    methods = {r["method"] for r in records}
    passed = sum(c["passed"] for c in checks)
    gaps = paper_gaps(records, "paper", checks)
    close = sum(g <= CLOSE for _, g in gaps)
    lines = [
        f"- **Table 1** ({table['trials']:,} trials of {table['steps']:,} learning steps, seed "
        f"{table['seed']}; [the table](docs/results.md#table-1)): the paper's learner scores "
        f"{grid['mean']:.3f} ± {grid['stderr']:.3f} on the grid (the paper: "
        f"{grid['paper']:.3f}) and {tiger['mean']:.3f} ± {tiger['stderr']:.3f} on Dec-Tiger "
        f"(the paper: {tiger['paper']:.3f}); no decentralized policy reaches "
        f"{grid['paper']:.3f} on this grid, whose centralized bound is at most "
        f"{grid['pomdp_upper']:.3f}.",
        f"- **The suite benchmark** ([every row](docs/benchmarks.md)): {len(problems)} problems "
        f"× {len(criteria)} criteria × {len(methods)} methods, {passed} of {len(checks)} checks "
        f"passed; at the paper's criterion the paper's learner comes within {CLOSE:.0%} "
        f"(normalised) of the best decentralized value found on {close} of {len(gaps)} "
        "problems.",
        "- These lines are generated from committed data (`docs/data/`, with the command, "
        "commit and machine of each run); [the results page](docs/results.md) has the rest, "
        "[citing and reporting](docs/citing.md) what to cite.",
    ]
    return f"{START}\n" + "\n".join(lines) + f"\n{END}"


def results_block(data: dict) -> str:
    """docs/results.md's suite summary: :func:`decpomdp.suite.report.headline`."""
    from decpomdp.suite.report import headline

    return (f"{HEADLINE_START}\n" + headline(data["records"], data["checks"])
            + "\nAll of it, with every row and skip reason: "
            "[the suite's page](benchmarks.md).\n" + HEADLINE_END)


def _replaced(path: Path, name: str, block: str) -> str:
    """``path``'s text with ``name``'s block replaced by ``block`` (its markers included)."""
    start, end = _blocks.markers(name)
    try:
        return _blocks.replace_block(path.read_text(encoding="utf-8"), name,
                                     block.removeprefix(start).removesuffix(end),
                                     where=str(path))
    except ValueError as error:
        raise SystemExit(str(error)) from None


def readme_text(data: dict) -> str:
    return _replaced(README, "suite-summary", readme_block(data))


def results_text(data: dict) -> str:
    return _replaced(RESULTS, "suite-headline", results_block(data))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="compare, write nothing")
    args = parser.parse_args(argv)
    data, preamble = load()
    pages = {PAGE: page_text(data, preamble), README: readme_text(data),
             RESULTS: results_text(data)}
    if args.check:
        stale = [str(p) for p, text in pages.items() if p.read_text(encoding="utf-8") != text]
        for path in stale:
            print(f"{path} differs from docs/data/suite: run scripts/suite_docs.py",
                  file=sys.stderr)
        return 1 if stale else 0
    from decpomdp.suite.report import write_figure

    for path, text in pages.items():
        path.write_text(text, encoding="utf-8")
    write_figure(data["records"], FIGURE)
    print(f"wrote {PAGE.relative_to(ROOT)}, {FIGURE.relative_to(ROOT)}, the summaries of "
          f"{RESULTS.relative_to(ROOT)} and README")
    return 0


if __name__ == "__main__":
    sys.exit(main())
