"""Write the tables that docs/mbdp.md and docs/planners.md quote from the suite's records.

    .venv/bin/python scripts/docs_tables.py            # write them into the pages
    .venv/bin/python scripts/docs_tables.py --check    # exit 1 if a page differs from the data

Each table sits between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->`` in its page and is
``render(NAME, records)`` of ``docs/data/suite/records.json`` (``decpomdp benchmark``; the run
that made them: docs/benchmarks.md); tests/test_docs_tables.py runs --check's comparison.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from decpomdp import _blocks

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "docs" / "data" / "suite" / "records.json"

MBDP_METHODS = (("K = 3", "mbdp-k3"), ("K = 5", "mbdp-k5"), ("K = 8", "mbdp-k8"),
                ("IMBDP (K = 5, M = 3)", "imbdp"))
CONTROLLER_METHODS = (("N = 2", "controllers-2"), ("N = 5", "controllers-5"))


def load() -> list[dict]:
    return json.loads(RECORDS.read_text(encoding="utf-8"))["records"]


def _groups(records: list[dict]) -> dict[tuple[str, str], dict[str, dict]]:
    """``(problem, criterion) -> {method: record}``, in the records' order."""
    groups: dict[tuple[str, str], dict[str, dict]] = {}
    for r in records:
        groups.setdefault((r["problem"], r["criterion"]), {})[r["method"]] = r
    return groups


def _cell(r: dict) -> str:
    """A planner record's value as the tables show it, with the budget that ended it."""
    if r["status"] == "skipped":
        return "skipped"
    if r["status"] == "error":
        return "error"
    text = f"{r['value']:.4f}"
    if r.get("budget") == "work":
        text += " (work limit)"
    elif r.get("budget") in ("time", "memory"):
        text += f" ({r['budget']} limit)"
    return text


def _gamma(discount: float) -> str:
    return f"{discount:g}"


def mbdp_table(records: list[dict]) -> str:
    """Every problem's MBDP and IMBDP rows at both criteria (a skipped cell says so)."""
    head = ["problem", "criterion", "H", "γ"] + [h for h, _ in MBDP_METHODS] + ["known optimum"]
    lines = ["| " + " | ".join(head) + " |", "|---|---|---:|---:|" + "---:|" * (len(head) - 4)]
    for criterion in ("paper", "literature"):
        for (problem, crit), rows in _groups(records).items():
            if crit != criterion:
                continue
            some = rows["mbdp-k5"]
            if some["horizon"] is None:  # no criterion on this problem: the reason is on
                continue                # docs/benchmarks.md
            published = some.get("published")
            lines.append("| " + " | ".join(
                [problem, criterion, str(some["horizon"]), _gamma(some["discount"])]
                + [_cell(rows[m]) for _, m in MBDP_METHODS]
                + ["–" if published is None else f"{published:.4f}"]) + " |")
    return "\n".join(lines)


def controllers_table(records: list[dict]) -> str:
    """Every problem's controller rows at the paper's criterion (50 steps, gamma 0.95)."""
    head = ["problem"] + [h for h, _ in CONTROLLER_METHODS]
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    for (problem, crit), rows in _groups(records).items():
        if crit == "paper":
            lines.append("| " + " | ".join(
                [problem] + [_cell(rows[m]) for _, m in CONTROLLER_METHODS]) + " |")
    return "\n".join(lines)


TABLES = {
    "suite-mbdp": (ROOT / "docs" / "mbdp.md", mbdp_table),
    "suite-controllers": (ROOT / "docs" / "planners.md", controllers_table),
}


def render(name: str, records: list[dict]) -> str:
    return TABLES[name][1](records)


def quoted(text: str, name: str) -> str:
    """The part of a page between ``name``'s markers."""
    try:
        return _blocks.block(text, name)
    except ValueError as error:
        raise SystemExit(str(error)) from None


def written(text: str, name: str, table: str) -> str:
    """``text`` with ``name``'s block replaced by ``table``."""
    try:
        return _blocks.replace_block(text, name, table)
    except ValueError as error:
        raise SystemExit(str(error)) from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="compare, write nothing")
    args = parser.parse_args(argv)
    records = load()
    stale = []
    for name, (page, _) in TABLES.items():
        text = page.read_text(encoding="utf-8")
        new = written(text, name, render(name, records))
        if new != text:
            stale.append(f"{page.relative_to(ROOT)} ({name})")
            if not args.check:
                page.write_text(new, encoding="utf-8")
    if args.check:
        for item in stale:
            print(f"{item} differs from docs/data/suite: run scripts/docs_tables.py",
                  file=sys.stderr)
        return 1 if stale else 0
    print("wrote " + (", ".join(stale) if stale else "nothing (the pages were up to date)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
