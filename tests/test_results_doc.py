"""The numbers docs/results.md's prose quotes are the committed data's (or the model's).

Its tables are checked where they are generated (tests/reproduce/test_committed_table.py,
tests/test_suite_docs.py) and its benchmark rows by tests/test_doc_data.py and
tests/test_doc_numbers.py; here, the sentences around Table 1 and the presets' tables,
each built from ``docs/data/table1*.json`` and the suite's records, and the MMDP optima of
the grid's readings, computed from the models. The ablation table has no committed record:
its numbers are not checked here.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"
PAGE = ROOT / "docs" / "results.md"
#: Constants of the theory the page quotes: always-listen on Dec-Tiger at 50 steps and gamma
#: 0.95 (-2 per step), and SPEC 7's margin-3 counting controllers.
ALWAYS_LISTEN = -2 * (1 - 0.95**50) / (1 - 0.95)
COUNTING = 10.874


def _rows(name: str) -> dict[str, dict]:
    return {r["problem"]: r for r in json.loads((DATA / f"{name}.json").read_text())["rows"]}


def _text() -> str:
    return " ".join(PAGE.read_text(encoding="utf-8").split())


def _quotes() -> list[str]:
    from decpomdp.suite.report import best_decentralized, group_rows

    paper, tuned, robust = _rows("table1"), _rows("table1_tuned"), _rows("table1_robust")
    g, t = paper["paper-grid"], paper["dectiger"]
    suite = json.loads((DATA / "suite" / "records.json").read_text())
    best = best_decentralized(group_rows(suite["records"])[("paper-grid", "paper")],
                              suite["checks"])["value"]
    grid_controllers = max(x["score"] for x in g["planner_detail"]["tried"]
                           if x["method"] == "controllers")
    tg, tt = tuned["paper-grid"], tuned["dectiger"]
    rg = robust["paper-grid"]
    return [
        # What the reference rows say
        f"scores at most {g['pomdp_upper']:.3f} there (the bound's upper end; its lower end "
        f"{g['pomdp_lower']:.3f} is achieved by a centralized policy), so no decentralized "
        f"policy can score {g['paper']:.3f}",
        f"planner row (MBDP, 5 trees) finds {g['planner']:.3f}, above the learner's "
        f"{g['mean']:.3f}",
        f"{best - g['mean']:.3f} above the learner and {g['pomdp_lower'] - best:.3f} below the "
        "centralized bound's lower end",
        f"MBDP scores {t['planner']:.3f} (its exact value",
        f"counting controllers' {COUNTING}",
        f"The centralized bound, [{t['pomdp_lower']:.3f}, {t['pomdp_upper']:.3f}], says little",
        f"the decentralized upper bound (FB-HSVI) is {t['decentralized_upper']:.3f}",
        f"({t['mean']:.3f} against {t['init_only']:.3f} untrained)",
        # the presets
        f"above always-listen (−{-ALWAYS_LISTEN:.2f})",
        f"the grid's {rg['mean']:.3f} is level with `paper` ({g['mean']:.3f}) and "
        f"{tg['mean'] - rg['mean']:.3f} below `tuned` ({tg['mean']:.3f})",
        f"always-listen scores −{-ALWAYS_LISTEN:.2f})",
        # where the numbers differ
        f"SPEC 3's default ({g['mmdp_bound']:.2f})",
        f"**Grid world: {g['mean']:.2f}, against the paper's {g['paper']:.2f}.**",
        f"optimistic initialisation ({g['init_only']:.2f}) in 10⁴ steps",
        f"every decentralized policy at {g['pomdp_upper']:.2f}, and the `tuned` preset's 10^5 "
        f"steps reach {tg['mean']:.2f}",
        f"({grid_controllers:.3f}) but not MBDP ({g['planner']:.3f})",
        f"**Dec-Tiger: −{-t['mean']:.2f}, against the paper's {t['paper']:.2f}.**",
        f"(−{-t['init_only']:.2f}, the untrained row)",
        f"below always-listen (−{-ALWAYS_LISTEN:.2f}), the paper's {t['paper']:.2f}, the "
        f"{COUNTING} of simple counting controllers",
        f"and MBDP's {t['planner']:.2f}",
        f"(−{-tt['mean']:.2f} above)",
    ]


@pytest.mark.parametrize("quote", _quotes())
def test_the_prose_quotes_the_data(quote):
    assert " ".join(quote.split()) in _text(), quote


def test_the_readings_mmdp_optima_are_the_models():
    import decpomdp
    from decpomdp.planning import plan

    for name, quote in (("paper-grid:reset=same-step", "`reset=same-step` ({:.2f})"),
                        ("paper-grid:reward=being", "`reward=being` ({:.2f}) has not")):
        value = plan(decpomdp.load(name), 50, "mmdp", discount=0.95).value
        assert quote.format(value) in _text(), name
