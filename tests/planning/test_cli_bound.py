"""``decpomdp bound``: JSON keys, text output, the budget's stderr line, bad arguments."""

from __future__ import annotations

import json

import pytest

from decpomdp.cli import main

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
