"""Write docs/benchmarks.md, its figure and README's suite summary from the committed suite data.

    .venv/bin/python scripts/suite_docs.py            # write them
    .venv/bin/python scripts/suite_docs.py --check    # exit 1 if a page differs from the data

The data are docs/data/suite/{records,runs}.json, copied from the results folder of
`decpomdp benchmark` (README and docs/benchmarks.md say which run made them);
tests/test_suite_docs.py runs --check's comparison.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data" / "suite"
PAGE = ROOT / "docs" / "benchmarks.md"
FIGURE = ROOT / "docs" / "figures" / "benchmarks.png"
README = ROOT / "README.md"
START, END = "<!-- suite-summary:start -->", "<!-- suite-summary:end -->"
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
    from decpomdp.suite.report import headline

    return (f"{START}\n" + headline(data["records"], data["checks"])
            + "\nAll of it, with every row and skip reason: "
            "[docs/benchmarks.md](docs/benchmarks.md).\n" + END)


def readme_text(data: dict) -> str:
    text = README.read_text(encoding="utf-8")
    if START not in text or END not in text:
        raise SystemExit(f"{README}: no {START} ... {END} block")
    head, rest = text.split(START, 1)
    return head + readme_block(data) + rest.split(END, 1)[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="compare, write nothing")
    args = parser.parse_args(argv)
    data, preamble = load()
    pages = {PAGE: page_text(data, preamble), README: readme_text(data)}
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
    print(f"wrote {PAGE.relative_to(ROOT)}, {FIGURE.relative_to(ROOT)}, README's suite summary")
    return 0


if __name__ == "__main__":
    sys.exit(main())
