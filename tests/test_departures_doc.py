"""docs/departures.md's results table is the study's report of its committed cell files,
and the preset ``robust`` is the cell its pre-registered rule chooses."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from decpomdp.learning.config import get_preset

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data" / "departures"


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("experiments/departures_study.py")


def test_the_results_table_is_the_report_of_the_committed_cells(script):
    text = (ROOT / "docs" / "departures.md").read_text()
    start, end = "<!-- departures-report:start -->\n", "\n<!-- departures-report:end -->"
    assert start in text and end in text
    quoted = text.split(start, 1)[1].split(end, 1)[0]
    assert quoted == script.report(DATA)


def test_every_registered_cell_ran_on_both_problems_with_the_registered_budget(script):
    study = script
    records = study._load(DATA, "select")
    assert {(r["problem"], r["cell"]) for r in records} == {
        (p, c) for p in study.PROBLEMS for c in study.CELLS}
    for r in records:
        assert r["seed"] == 9100 and r["trials"] == 200 and len(r["scores"]) == 200
        assert r["steps_per_trial"] == 100_000
        selection = r["config"].get("candidates", 1)
        if selection > 1:  # the selection runs are paid from the budget
            assert selection * r["candidate_steps"] + selection * 20 * 50 <= 100_000


def test_the_robust_preset_is_the_chosen_cell(script):
    study = script
    chosen, average = study.choose(study._load(DATA, "select"))
    assert average[chosen] >= max(average.values()) - study.TIE
    assert chosen == "tunednrb-4"  # what docs/departures.md reports
    preset = get_preset("robust")
    assert dict(preset.changes) == study.cell_config(chosen)
    assert preset.steps == study.BUDGET
    assert not preset.config.reward_beliefs


def test_the_confirmation_quotes_the_committed_robust_table():
    text = (ROOT / "docs" / "departures.md").read_text()
    results = (ROOT / "docs" / "results.md").read_text()
    rows = json.loads((ROOT / "docs" / "data" / "table1_robust.json").read_text())["rows"]
    for row in rows:
        quoted = f"{row['mean']:.3f} ± {row['stderr']:.3f}"
        assert quoted in text and quoted in results, row["problem"]
        assert f"{row['decentralized_upper']:.3f}" in text
    record = json.loads((ROOT / "docs" / "data" / "table1_robust.json").read_text())
    assert record["learner"]["candidates"] == 4 and record["steps"] == 100_000


def _summaries(script, stage: str) -> dict[tuple[str, str], dict]:
    return {(r["problem"], r["cell"]): r["summary"] for r in script._load(DATA, stage)}


def _versus(S, problem: str, a: str, b: str) -> tuple[float, float]:
    """The difference of two cells' means and how many standard errors of it that is."""
    x, y = S[(problem, a)], S[(problem, b)]
    diff = x["mean"] - y["mean"]
    return diff, diff / math.hypot(x["stderr"], y["stderr"])


def test_every_number_of_the_results_prose_is_the_data(script):
    """The hypotheses, the choice, the ablation and the confirmation, quoted from the cells."""
    S, A = _summaries(script, "select"), _summaries(script, "ablation")
    T, G = "dectiger", "paper-grid"
    m = lambda p, c, src=S: src[(p, c)]["mean"]  # noqa: E731
    _, average = script.choose(script._load(DATA, "select"))
    d1, z1 = _versus(S, T, "paper-pomdp-1", "paper-1")
    d1s, z1s = _versus(S, T, "paper-pomdp-4", "paper-4")
    d1t, z1t = _versus(S, T, "tunednrb-pomdp-1", "tunednrb-1")
    d1ts, z1ts = _versus(S, T, "tunednrb-pomdp-4", "tunednrb-4")
    grid_pairs = [_versus(S, G, a, b) for a, b in (("paper-4", "paper-1"),
                                                    ("paper-pomdp-4", "paper-pomdp-1"),
                                                    ("tunednrb-4", "tunednrb-1"),
                                                    ("tunednrb-pomdp-4", "tunednrb-pomdp-1"))]
    d2p, z2p = _versus(S, T, "paper-pomdp-4", "paper-pomdp-1")
    d2, z2 = _versus(S, T, "paper-4", "paper-1")
    leak_t, leak_tz = _versus(S, T, "tuned", "tunednrb-1")
    leak_g, leak_gz = _versus(S, G, "tuned", "tunednrb-1")
    best = S[(T, "paper-pomdp-4")]
    grid_best = S[(G, "paper-4")]
    robust = {r["problem"]: r for r in json.loads(
        (ROOT / "docs" / "data" / "table1_robust.json").read_text())["rows"]}
    paper = {r["problem"]: r for r in json.loads(
        (ROOT / "docs" / "data" / "table1.json").read_text())["rows"]}
    chosen = "tunednrb-4"
    quotes = [
        f"{m(T, 'paper-pomdp-1'):.3f} against {m(T, 'paper-1'):.3f}, {d1:+.3f}, {z1:.2f} "
        f"standard errors of the difference; with selection {d1s:+.1f} ({z1s:.1f} s.e.)",
        f"({d1t:+.3f}, {z1t:.2f} s.e.; with selection {d1ts:+.3f}, {z1ts:.1f} s.e.)",
        f"{m(G, 'paper-pomdp-1'):.3f} against {m(G, 'paper-1'):.3f} (SPEC's learner), "
        f"{m(G, 'tunednrb-pomdp-1'):.3f} with the `tuned` base",
        "({:+.1f} / {:.1f} s.e. with SPEC's learner, {:+.1f} / {:.1f} s.e. from the POMDP "
        "initialisation, {:+.1f} / {:.1f} s.e. with the `tuned` base; the fourth, the blind "
        "policy, {:.1f})".format(*grid_pairs[0], *grid_pairs[1], *grid_pairs[2],
                                 grid_pairs[3][0]),
        f"({d2p:+.1f}, {z2p:.1f} s.e.)",
        f"{m(T, 'paper-4'):.3f} against {m(T, 'paper-1'):.3f} ({z2:.1f} s.e.)",
        f"scores {best['mean']:.3f} ± {best['stderr']:.3f} (95% CI [{best['ci95'][0]:.3f}, "
        f"{best['ci95'][1]:.3f}])",
        f"{10.874 - best['mean']:.1f} below the counting controllers' 10.874",
        f"(average normalised score {average[chosen]:.3f}, against "
        f"{average['tunednrb-1']:.3f} for `tunednrb-1` and {average['paper-1']:.3f} for "
        f"`paper-1`)",
        f"({m(G, chosen):.3f}); on Dec-Tiger it listens for ever ({m(T, chosen):.3f},",
        f"{m(G, chosen, A) - m(G, 'without selection', A):+.1f} on the grid "
        f"({m(G, chosen, A):.3f} against {m(G, 'without selection', A):.3f} without it) and "
        f"{m(T, chosen, A) - m(T, 'without selection', A):+.1f} on Dec-Tiger "
        f"({m(T, chosen, A):.3f} against {m(T, 'without selection', A):.3f})",
        f"{m(T, chosen, A) - m(T, 'without base', A):+.0f} on Dec-Tiger (without it, "
        f"{m(T, 'without base', A):.3f}) but costs "
        f"{m(G, 'without base', A) - m(G, chosen, A):.1f} on the grid "
        f"({m(G, 'without base', A):.3f} without it)",
        f"{leak_t:+.1f} on Dec-Tiger ({leak_tz:.1f} s.e.) and {leak_g:+.1f} on the grid "
        f"({leak_gz:.1f} s.e.)",
        f"reaches {grid_best['mean']:.3f} ± {grid_best['stderr']:.3f} (CI up to "
        f"{grid_best['ci95'][1]:.3f})",
        f"({m(G, chosen):.3f} and {m(T, chosen):.3f} on seed 9100, 200 trials)",
        f"{m(G, chosen) - robust[G]['mean']:.2f} lower on the grid",
        f"`paper` {paper[G]['mean']:.3f}", f"`paper` {paper[T]['mean']:.3f}",
    ]
    text = " ".join((ROOT / "docs" / "departures.md").read_text().split())
    for quote in quotes:
        assert quote in text, quote
    results = " ".join((ROOT / "docs" / "results.md").read_text().split())
    for quote in (
        f"the grid's {robust[G]['mean']:.3f} is level with `paper` ({paper[G]['mean']:.3f})",
        f"on Dec-Tiger `robust` listens for ever ({robust[T]['mean']:.3f},",
        f"scored {best['mean']:.1f} ± {best['stderr']:.1f} on the selection seed",
        f"it is {robust[T]['decentralized_upper']:.3f}, against the centralized bound's "
        f"{robust[T]['pomdp_lower']:.3f}-{robust[T]['pomdp_upper']:.3f}",
    ):
        assert quote in results, quote
