"""docs/relay4.md quotes benchmarks/bench_relay4.py's tables from the committed record
docs/data/relay4.json: every table line on the page is a line the record's runs printed,
and every command the page names ran into the record."""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = (ROOT / "docs" / "relay4.md").read_text()
RECORD = json.loads((ROOT / "docs" / "data" / "relay4.json").read_text())


def _blocks() -> list[list[str]]:
    """The page's code blocks but the one that shows a ``decpomdp`` command."""
    blocks = re.findall(r"```\n(.*?)\n```", PAGE, flags=re.S)
    return [b.splitlines() for b in blocks if not b.lstrip().startswith("decpomdp ")]


def test_every_table_line_on_the_page_is_in_the_record():
    printed = {line for run in RECORD["runs"] for line in run["output"].splitlines()}
    blocks = _blocks()
    assert len(blocks) >= 4
    for block in blocks:
        for line in block:
            assert line in printed, f"docs/relay4.md: {line!r} is not in docs/data/relay4.json"


def test_every_command_the_page_names_ran_into_the_record():
    named = re.findall(r"`\.venv/bin/python (benchmarks/bench_relay4\.py[^`]*)`", PAGE)
    assert named
    ran = {run["command"] for run in RECORD["runs"]}
    for command in named:
        assert f"{command} --record docs/data/relay4.json" in ran, command


def _suite(method: str) -> dict:
    records = json.loads((ROOT / "docs" / "data" / "suite" / "records.json").read_text())
    return next(r for r in records["records"] if (r["problem"], r["criterion"], r["method"])
                == ("relay4", "paper", method))


def test_the_bounds_the_page_quotes_are_the_suites():
    decentralized, centralized = _suite("fbhsvi-bound"), _suite("bound")
    assert f"{decentralized['upper']:.3f}" == "89.312" and "upper bound of 89.312" in PAGE
    assert (f"[{centralized['value']:.3f}, {centralized['upper']:.3f}]" == "[88.431, 89.312]"
            and "[88.431, 89.312]" in PAGE)


def test_the_optimal_policys_stage_rewards_are_the_pages():
    import numpy as np

    import decpomdp
    from decpomdp.planning import plan
    from decpomdp.planning.policies.evaluate import stage_rewards

    model = decpomdp.load("relay4")
    rewards = stage_rewards(model, plan(model, 8, "exact", discount=0.95).policy)
    assert np.allclose(rewards[:7], -1.0) and f"{rewards[7]:.4f}" == "29.0748"
    assert "29.0748 at `t = 7`" in PAGE
