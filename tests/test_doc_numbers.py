"""The measured numbers that the docs quote are the committed data's.

``docs/data/table1.json`` (with ``table1.provenance.json``) is the default reproduction;
``docs/data/measurements.json`` holds the other timings of the same session, each with
the command that gave it; ``docs/data/suite/records.json`` the suite benchmark's
values. Every quotation below is built from those files and must stand
in its page as it is, so a number changes in the data first and in the text through this
test, never by hand alone.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"


def _load(name: str) -> dict:
    return json.loads((DATA / name).read_text())


WORDS = {2: "two", 3: "three", 4: "four", 5: "five"}


def _bound_row(row: dict) -> str:
    """A row of docs/bound.md's results table: Table 1's bound run of that problem."""
    d = row["pomdp_detail"]
    seconds = f"{d['seconds']:.0f}" if d["seconds"] >= 10 else f"{d['seconds']:.1f}"
    return (f"| {row['problem']} | {d['horizon']} | {d['discount']:g} | {d['value']:.4f} | "
            f"{d['upper_bound']:.4f} | {d['gap'] * 100:.3f}% | {seconds} | {d['n_points']:,} | "
            f"{row['mmdp_bound']:.3f} |")


def _quotes() -> list[tuple[str, str]]:
    """(file, text) pairs: each text, made from the data, must appear in its file."""
    table = {row["problem"]: row for row in _load("table1.json")["rows"]}
    grid, tiger = table["paper-grid"], table["dectiger"]
    wall = _load("table1.provenance.json")["wall_seconds"]
    m = _load("measurements.json")
    load = {row["command"].split(" --")[0]: row for row in m["bench_load"]["rows"]}
    bound = load["decpomdp bound paper-grid"]["seconds_alone"]
    backups = f"{grid['pomdp_detail']['work'] / 1e6:.2f} million point backups"
    bracket = f"[{grid['pomdp_lower']:.3f}, {grid['pomdp_upper']:.3f}]"
    results = "docs/results.md"
    return [
        (results, f"here {grid['diagnostics']['reference_seconds']:.0f} s for the grid, "
                  f"{tiger['diagnostics']['reference_seconds']:.0f} s for Dec-Tiger"),
        (results, f"paper-grid h = 50: {bracket} (converged to 1%, {backups}) in {bound:.0f} s"),
        ("docs/getting-started.md", f"about {wall:.0f} s measured with a cold cache, of which "
                                    f"learning took {grid['diagnostics']['learn_seconds']:.0f} s"),
        ("docs/getting-started.md", f"and {tiger['diagnostics']['learn_seconds']:.0f} s"
                                    f" (Dec-Tiger) and the reference rows "
                                    f"{grid['diagnostics']['reference_seconds']:.0f} s (grid) "
                                    f"and {tiger['diagnostics']['reference_seconds']:.0f} s"),
        (results, f"the decentralized bound's {grid['decentralized_detail']['seconds']:.0f} s"),
        ("docs/getting-started.md", f"the decentralized bound's "
                                    f"{grid['decentralized_detail']['seconds']:.0f} s"),
        ("docs/getting-started.md", f"CI\nmeasured {m['ci_seconds']['value']} s from a clean"),
        ("docs/getting-started.md", f"any warning fails; {m['docs_build_seconds']['value']:.1f} s"),
        ("docs/bound.md", f"target at {bracket} after {backups}, in "
                          f"{grid['pomdp_detail']['seconds']:.0f} s in Table 1's run"),
        ("docs/bound.md", f"ran the grid's command in {bound:.0f} s alone and in "
                          f"{load['decpomdp bound paper-grid']['seconds_loaded']:.0f} s beside "
                          f"{WORDS[m['bench_load']['burners']]} CPU burners"),
        *[("docs/bound.md", _bound_row(row)) for row in (grid, tiger)],
        ("docs/learner.md", f"In that run learning took {grid['diagnostics']['learn_seconds']:.0f} "
                            f"s on the grid and {tiger['diagnostics']['learn_seconds']:.0f} s on "
                            "Dec-Tiger"),
        ("docs/learner.md", f"(Table 1's run above learned the same size in "
                            f"{grid['diagnostics']['learn_seconds']:.0f} s"),
        ("docs/bound.md", f"above {grid['pomdp_upper']:.3f} (discounted,\n  50 steps; {backups})"),
    ]


def _suite_quotes() -> list[tuple[str, str]]:
    """The best decentralized values the suite benchmark found, where the prose quotes them."""
    from decpomdp.suite.report import best_decentralized, group_rows

    data = _load("suite/records.json")
    groups = group_rows(data["records"])
    grid = best_decentralized(groups[("paper-grid", "paper")], data["checks"])
    tiger = best_decentralized(groups[("dectiger", "paper")], data["checks"])
    g = f"{grid['value']:.3f} ({grid['method']}"
    return [("docs/results.md", g), ("docs/results.md", f"{tiger['value']:.3f} ({tiger['method']}"),
            ("docs/bound.md", g), ("docs/fidelity.md", g), ("docs/learner.md", g)]


def _preset_quotes() -> list[tuple[str, str]]:
    """`tuned`'s numbers where the pages quote them: Table 1's (2,000 trials, table1_tuned.json)
    or the suite's (200 trials, records.json), each labelled as such."""
    tuned = {row["problem"]: row for row in _load("table1_tuned.json")["rows"]}
    grid, tiger = tuned["paper-grid"], tuned["dectiger"]
    records = _load("suite/records.json")["records"]

    def suite(problem, method):
        return next(r for r in records
                    if (r["problem"], r["criterion"], r["method"]) == (problem, "paper", method))

    small, bound = suite("GridSmall", "tuned"), suite("GridSmall", "bound")
    assert small["trials"] == 200 and small["value"] > bound["upper"]
    minus = lambda x: f"{x:.2f}".replace("-", "−")  # noqa: E731  (the page's minus sign)
    table = [line for line in (DATA / "table1_tuned.md").read_text().splitlines()
             if line.startswith("|")]
    return [
        ("docs/departures.md", f"({grid['mean']:.2f} with `tuned`, Table 1's {grid['n']:,} trials"),
        ("docs/departures.md", f"`tuned` {grid['mean']:.3f}"),
        ("docs/departures.md", f"`tuned` {tiger['mean']:.3f}"),
        ("docs/departures.md", f"(the suite's {small['trials']} trials: {small['value']:.3f} "
                               f"against its upper end {bound['upper']:.3f}"),
        ("docs/fidelity.md", f"**Grid world: {grid['mean']:.2f} ± {grid['stderr']:.2f} "
                             "(reward-conditioned beliefs)"),
        ("docs/fidelity.md", f"**Dec-Tiger: {minus(tiger['mean'])} ± {tiger['stderr']:.2f} "
                             "(reward-conditioned beliefs)"),
        *[("docs/fidelity.md", line) for line in table],
    ]


def _marl_quotes() -> list[tuple[str, str]]:
    """docs/guide/marl.md's install and speed numbers (docs/data/marl.json)."""
    data = _load("marl.json")
    rows = {(r["problem"], r["algorithm"]): r["frames_per_second"]
            for r in data["throughput"]["rows"]}
    install = data["install"]["rows"]
    hours = [r["suite_cell_hours"] for r in data["throughput"]["rows"]]
    page = "docs/guide/marl.md"
    out = [(page, f"| {p} | {rows[p, 'ippo']} | {rows[p, 'mappo']} | {rows[p, 'qmix']} |")
           for p in ("dectiger", "paper-grid")]
    out += [(page, f"`make setup-marl` from nothing: {install[0]['seconds']} s without pip's "
                   f"cache, {install[0]['venv_mb']:,} MB"),
            (page, f"(of which torch's CPU build {install[3]['venv_mb']} MB); the default "
                   f"`make setup`: {install[2]['seconds']} s, {install[2]['venv_mb']} MB"),
            (page, f"takes {min(hours):.1f} to {max(hours):.1f} hours")]
    return out


@pytest.mark.parametrize("path,text",
                         _quotes() + _suite_quotes() + _preset_quotes() + _marl_quotes())
def test_the_page_quotes_the_data(path, text):
    page = " ".join((ROOT / path).read_text().split())  # line breaks are not part of a number
    assert " ".join(text.split()) in page, f"{path} does not say {text!r} (from docs/data)"
