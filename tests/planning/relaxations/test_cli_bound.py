"""``decpomdp bound``: JSON keys, text output, the budget's stderr line, the work limit, the
refusal of a model whose flat form does not fit, progress lines, bad arguments."""

from __future__ import annotations

import json

import pytest

from decpomdp.cli import main
from decpomdp.commands._common import PlannerProgress

KEYS = ("lower", "upper", "horizon", "discount", "seconds", "relaxation", "converged", "budget")


def _json(capsys, argv):
    assert main(argv) == 0
    captured = capsys.readouterr()
    return json.loads(captured.out), captured.err


def test_json_keys_and_values(capsys):
    out, err = _json(capsys, ["bound", "dectiger", "--horizon", "3", "--gap", "0", "--json"])
    for key in KEYS + ("gap", "n_points", "iterations", "problem"):
        assert key in out
    assert out["relaxation"] == "centralized-pomdp"
    assert out["horizon"] == 3 and out["discount"] == 1.0  # the file's discount
    assert out["lower"] == pytest.approx(13.0154875) and out["upper"] == pytest.approx(13.0154875)
    assert out["converged"] is True and out["budget"] is None and err == ""
    # the plan keys of every planner's record, after the bound's own
    assert out["method"] == "bound" and out["value"] == out["lower"] and out["optimal"] is True
    assert out["complete"] is True and out["work_unit"] == "point backups" and out["work"] > 0
    assert out["work_limit"] is None and out["seed"] == 0


def test_discount_option_and_text_output(capsys):
    assert main(["bound", "dectiger", "--horizon", "4", "--discount", "0.95", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "centralized POMDP value in [" in text and "discount 0.95" in text
    assert "converged" in text


def test_time_limit_prints_one_stderr_line_and_the_json(capsys):
    argv = ["bound", "paper-grid", "--horizon", "50", "--discount", "0.95", "--time-limit", "1"]
    out, err = _json(capsys, argv + ["--json", "--quiet"])
    assert out["converged"] is False and out["budget"] == "time"
    assert out["lower"] <= out["upper"]
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "time budget" in lines[0]


def test_memory_limit_is_parsed(capsys):
    argv = ["bound", "dectiger", "--horizon", "2", "--memory-limit", "8G", "--json"]
    out, _ = _json(capsys, argv)
    assert out["converged"] is True


@pytest.mark.parametrize(
    "argv,message",
    [
        (["bound", "dectiger", "--horizon", "0"], "--horizon"),
        (["bound", "dectiger", "--horizon", "2", "--discount", "2"], "--discount"),
        (["bound", "dectiger", "--horizon", "2", "--gap", "-1"], "--gap"),
        (["bound", "dectiger", "--horizon", "2", "--time-limit", "-1"], "--time-limit"),
        (["bound", "dectiger", "--horizon", "2", "--memory-limit", "4X"], "--memory-limit"),
        (["bound", "dectiger", "--horizon", "2", "--seed", "-1"], "--seed"),
        (["bound", "dectiger", "--horizon", "2", "--work-limit", "0"], "--work-limit"),
        (["bound", "no-such-problem", "--horizon", "2"], "unknown problem"),
    ],
)
def test_bad_arguments_give_one_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("decpomdp bound: error:")


def test_missing_horizon_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["bound", "dectiger"])
    assert info.value.code == 2


def test_work_limit_gives_the_same_record_twice_and_one_stderr_line(capsys):
    argv = ["bound", "paper-grid", "--horizon", "50", "--discount", "0.95", "--work-limit",
            "70000", "--json", "--quiet"]
    first, err = _json(capsys, argv)
    second, _ = _json(capsys, argv)
    assert first["budget"] == "work" and first["complete"] is True
    assert 0 < first["work"] <= 70000 and first["work_limit"] == 70000
    assert first["lower"] <= first["upper"]
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "work budget" in lines[0] and "point backups" in lines[0]
    first.pop("seconds"), second.pop("seconds")
    assert first == second  # a work limit makes the record a function of its inputs


def test_a_model_whose_flat_form_does_not_fit_is_refused_in_one_line(capsys):
    argv = ["bound", "twoCorridors_2", "--horizon", "5", "--memory-limit", "1G", "--json"]
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert captured.out == "" and len(lines) == 1
    assert lines[0].startswith("decpomdp bound: error: memory budget exhausted")
    assert "T (9, 6561, 6561)" in lines[0] and "limit of 1.00 GiB" in lines[0]


def test_a_small_factored_model_is_not_announced(capsys):
    out, err = _json(capsys, ["bound", "paper-grid", "--horizon", "3", "--json"])
    assert out["problem"] == "paper-grid" and err == ""


@pytest.mark.parametrize("bar", [False, True])
def test_a_large_flattening_is_announced_unless_quiet(capsys, bar):
    large = {"building": "flat model", "bytes": 2**30, "text": "flattening big: T (1, 2, 2)"}
    small = {"building": "flat model", "bytes": 2**10, "text": "flattening small"}
    progress = PlannerProgress("decpomdp bound", "bound test", quiet=False, bar=bar)
    progress.update(small)
    progress.update({"building": "initial bounds", "bytes": 2**31, "text": "initial"})
    progress.update(large)
    progress.update({"done": 1, "lower": 0.0, "upper": 1.0, "gap": 1.0, "work": 5})
    progress.close()
    err = capsys.readouterr().err
    assert "decpomdp bound: flattening big: T (1, 2, 2)" in err
    assert "decpomdp bound: flattening small" not in err
    assert "decpomdp bound: initial" in err  # anything large being built is announced
    quiet = PlannerProgress("decpomdp bound", "bound test", quiet=True, bar=False)
    quiet.update(large)
    assert capsys.readouterr().err == ""
