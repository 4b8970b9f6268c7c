"""The ablation table (``reproduce --ablations``): same seeds, each distinct learner run once."""

import dataclasses
import json

import numpy as np
import pytest

from decpomdp.cli import main
from decpomdp.evaluation.report import ProtocolConfig
from decpomdp.learning import LearnerConfig
from decpomdp.suite import ablations
from decpomdp.suite.ablations import run_ablations
from decpomdp.suite.table1 import run_problem

TINY = ProtocolConfig(
    trials=6, steps=150, planner_sizes="", bound_work_limit=5000, mbdp_max_trees=1,
    record_curves=False,
)
TRACKING = (
    ("full algorithm", {}),
    ("joint tracking", {"tracking": "joint"}),
    ("independent tracking", {"tracking": "independent"}),
)


@pytest.fixture
def tracking_only(monkeypatch):
    monkeypatch.setattr(ablations, "ABLATIONS", TRACKING)


def by_label(rows):
    return {r.label: r for r in rows}


def test_a_shared_row_is_what_running_it_gives(tracking_only):
    rows = by_label(run_ablations(TINY, problems=("dectiger",)))
    full, joint = rows["full algorithm"], rows["joint tracking"]
    assert full.note == "" and "'full algorithm'" in joint.note
    assert joint.summary == full.summary
    assert rows["independent tracking"].summary is None
    assert rows["independent tracking"].note.startswith("n/a: tracking")
    # run on its own, the joint-tracking learner gives the scores the table shares
    alone = run_problem("dectiger", TINY, LearnerConfig(tracking="joint"))
    assert joint.summary == alone.learned


def test_on_a_transition_independent_model_independent_tracking_is_the_full_algorithm(
    tracking_only,
):
    rows = by_label(run_ablations(dataclasses.replace(TINY, trials=2, steps=30),
                                  problems=("paper-grid",)))
    assert "'full algorithm'" in rows["independent tracking"].note
    assert rows["independent tracking"].summary == rows["full algorithm"].summary
    assert rows["joint tracking"].note == ""  # a learner of its own, run


def test_reused_scores_stand_for_the_full_algorithm(tracking_only):
    given = np.array([1.0, 2.0, 4.0])
    rows = by_label(run_ablations(TINY, problems=("dectiger",), reuse={"dectiger": given}))
    for label in ("full algorithm", "joint tracking"):
        assert rows[label].summary.mean == pytest.approx(7.0 / 3.0)
        assert rows[label].summary.n == 3 and "Table 1's learned row" in rows[label].note


def test_the_one_policy_reading_tests_one_learner_trials_times(tracking_only):
    config = dataclasses.replace(TINY, reading="one-policy", trials=5)
    rows = by_label(run_ablations(config, problems=("dectiger",)))
    assert rows["full algorithm"].summary.n == 5
    assert rows["full algorithm"].summary == run_problem("dectiger", config).learned


def test_the_cli_says_each_row_and_writes_its_seconds(tmp_path, capsys, tracking_only):
    out = tmp_path / "res"
    argv = ["reproduce", "--problems", "dectiger", "--trials", "4", "--steps", "100",
            "--planner-sizes", "0", "--bound-time-limit", "1", "--mbdp-max-trees", "1",
            "--no-record-curves", "--ablations", "--out", str(out)]
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "dectiger, fixed step alpha_win: " not in said  # not in the patched ABLATIONS
    joint = [line for line in said.splitlines() if "dectiger, joint tracking: " in line]
    assert len(joint) == 1 and joint[0].endswith("(the same learner as Table 1's learned row: "
                                                 "not run again)")
    rows = {r["label"]: r for r in json.loads((out / "ablations.json").read_text())}
    assert rows["full algorithm"]["seconds"] == 0.0 and rows["joint tracking"]["seconds"] == 0.0
    assert rows["independent tracking"]["mean"] is None
    table = json.loads((out / "table1.json").read_text())["rows"][0]
    assert rows["full algorithm"]["mean"] == table["mean"]
