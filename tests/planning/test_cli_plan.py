"""``decpomdp plan``: JSON keys, methods, saving, time limits, bad arguments."""

from __future__ import annotations

import json

import pytest

from decpomdp.cli import main


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_exact_json(capsys):
    out = _json(capsys, ["plan", "dectiger", "--horizon", "3", "--discount", "1", "--json"])
    for key in ("value", "horizon", "method", "discount", "seconds", "optimal"):
        assert key in out
    assert out["value"] == pytest.approx(5.1908125)
    assert out["method"] == "exact" and out["optimal"] is True and out["discount"] == 1.0


def test_discount_defaults_to_the_file(capsys):
    out = _json(capsys, ["plan", "recycling", "--horizon", "3", "--json"])
    assert out["discount"] == 0.9
    assert out["value"] == pytest.approx(9.76470125)


@pytest.mark.parametrize("method", ["jesp", "bruteforce"])
def test_other_methods(capsys, method):
    out = _json(
        capsys,
        [
            "plan",
            "dectiger",
            "--horizon",
            "2",
            "--method",
            method,
            "--json",
            "--seed",
            "3",
            "--restarts",
            "20",
        ],
    )
    assert out["method"] == method
    assert out["value"] == pytest.approx(-4.0)


def test_text_output_and_save(capsys, tmp_path):
    path = tmp_path / "policy.json"
    assert main(["plan", "dectiger", "--horizon", "2", "--save", str(path)]) == 0
    text = capsys.readouterr().out
    assert "optimal" in text and "-4.000000" in text
    saved = json.loads(path.read_text())
    assert saved["policy"]["horizon"] == 2 and len(saved["policy"]["actions"]) == 2


def test_time_limit_is_reported(capsys):
    argv = ["plan", "dectiger", "--horizon", "8", "--time-limit", "0.5", "--quiet"]
    out = _json(capsys, argv + ["--json"])
    assert out["optimal"] is False and out["upper_bound"] >= out["value"]
    assert main(argv) == 0
    assert "NOT proven optimal" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv,message",
    [
        (["plan", "dectiger"], "exactly one of"),
        (["plan", "dectiger", "--horizon", "0"], "--horizon"),
        (["plan", "dectiger", "--horizon", "2", "--method", "magic"], "--method"),
        (["plan", "dectiger", "--horizon", "2", "--discount", "2"], "--discount"),
        (["plan", "dectiger", "--horizon", "2", "--time-limit", "-1"], "--time-limit"),
        (["plan", "no-such-problem", "--horizon", "2"], "unknown problem"),
        (["plan", "dectiger", "--controller-size", "2"], "discount"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
