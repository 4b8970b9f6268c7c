"""``decpomdp learn`` and ``decpomdp evaluate``."""

from __future__ import annotations

import json

from decpomdp.cli import main


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_learn_json_and_evaluate(tmp_path, capsys):
    path = tmp_path / "p.npz"
    out = _json(capsys, ["learn", "dectiger", "--steps", "40", "--trials", "3", "--discount",
                         "0.95", "--seed", "5", "--action-estimate", "uniform", "--json",
                         "--quiet", "--save", str(path)])
    for key in ("problem", "steps", "trials", "seed", "engine", "returns", "mean", "stderr",
                "seconds", "agent_steps_per_second", "config", "wins", "losses",
                "impossible_observations"):
        assert key in out, key
    assert len(out["returns"]) == 3 and out["config"]["action_estimate"] == "uniform"
    assert out["config"]["discount"] == 0.95
    again = _json(capsys, ["evaluate", str(path), "--json"])
    assert again["returns"] == out["returns"]  # same testing streams


def test_learn_rejects_bad_config(capsys):
    assert main(["learn", "dectiger", "--steps", "1", "--discount", "0.95",
                 "--alpha-win", "0.5", "--alpha-lose", "0.1"]) == 2
    assert "alpha_lose" in capsys.readouterr().err


def test_evaluate_refuses_a_mismatched_problem(tmp_path, capsys):
    path = tmp_path / "p.npz"
    assert main(["learn", "dectiger", "--steps", "5", "--discount", "0.95", "--quiet",
                 "--save", str(path)]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(path), "--problem", "paper-grid"]) == 2
    assert "learned on" in capsys.readouterr().err
