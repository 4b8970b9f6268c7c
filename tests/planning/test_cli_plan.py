"""``decpomdp plan``: JSON keys, methods, saving, time limits, bad arguments."""

from __future__ import annotations

import json

import pytest

import decpomdp
from decpomdp.cli import main


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_default_method_json(capsys):
    """No --method: the default exact planner (FB-HSVI) with its defaults, proven optimal."""
    out = _json(capsys, ["plan", "dectiger", "--horizon", "3", "--discount", "1", "--json"])
    for key in ("value", "horizon", "method", "discount", "seconds", "optimal"):
        assert key in out
    assert out["value"] == pytest.approx(5.1908125)
    assert out["method"] == "fbhsvi" and out["optimal"] is True and out["discount"] == 1.0


def test_exact_json(capsys):
    out = _json(capsys, ["plan", "dectiger", "--horizon", "3", "--discount", "1", "--method",
                         "exact", "--json"])
    assert out["value"] == pytest.approx(5.1908125)
    assert out["method"] == "exact" and out["optimal"] is True


@pytest.mark.parametrize("value,recursion", [("auto", 4), ("0", 0), ("3", 3)])
def test_recursion_flag_takes_auto_and_zero(capsys, value, recursion):
    """``--recursion 0`` is off (it was refused as "must be >= 1"); ``auto`` resolves to
    ``H - 1`` on Dec-Tiger."""
    out = _json(capsys, ["plan", "dectiger", "--horizon", "5", "--discount", "1",
                         "--recursion", value, "--json", "--quiet"])
    assert out["optimal"] is True and out["value"] == pytest.approx(7.02645, abs=1e-4)
    assert out["recursion"] == recursion


@pytest.mark.parametrize("value", ["2", "x", "-1"])
def test_recursion_flag_refuses_bad_values(capsys, value):
    try:
        code = main(["plan", "dectiger", "--horizon", "5", "--recursion", value, "--quiet"])
    except SystemExit as stop:  # argparse's own refusal of a value that is not a number
        code = stop.code
    assert code == 2
    assert "recursion" in capsys.readouterr().err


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


@pytest.mark.parametrize(
    "method,extra",
    [("mmdp", []), ("bound", ["--gap", "0"]), ("controllers", ["--controller-size", "2",
                                                               "--restarts", "2"])],
)
def test_every_registered_method_runs_from_the_cli(capsys, method, extra):
    """The command is a loop over the registry: the relaxations and the controllers run
    under --horizon too, with the plan keys, and the bound/MMDP bracket the optimum."""
    argv = ["plan", "dectiger", "--horizon", "3", "--discount", "0.95" if method ==
            "controllers" else "1", "--method", method, "--json", "--quiet", *extra]
    out = _json(capsys, argv)
    assert out["method"] == method and out["horizon"] == 3
    for key in ("value", "upper_bound", "upper", "work", "work_unit", "complete", "budget"):
        assert key in out
    if method in ("mmdp", "bound"):
        assert out["upper"] >= 5.1908125 - 1e-9  # the published optimum at horizon 3


def test_work_limit_is_deterministic_and_reported(capsys):
    argv = ["plan", "dectiger", "--horizon", "5", "--discount", "1", "--work-limit", "10",
            "--json", "--quiet"]
    first = _json(capsys, argv)
    second = _json(capsys, argv)
    assert first["budget"] == "work" and first["complete"] is True and first["work"] <= 10
    first.pop("seconds"), second.pop("seconds")
    assert first == second
    assert main(argv[:-2]) == 0
    text = capsys.readouterr()
    assert "the work limit stopped the search: NOT proven optimal" in text.out
    assert "work budget ran out" in text.err


def test_an_option_of_another_method_is_ignored_with_a_warning(capsys):
    assert main(["plan", "dectiger", "--horizon", "2", "--max-trees", "3", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "--max-trees applies to --method mbdp, not fbhsvi; ignored" in err


def test_saved_plan_is_evaluated_by_the_evaluate_command(capsys, tmp_path):
    path = tmp_path / "p.json"
    assert main(["plan", "dectiger", "--horizon", "3", "--discount", "1", "--save", str(path),
                 "--quiet"]) == 0
    capsys.readouterr()
    saved = json.loads(path.read_text())
    assert saved["kind"] == "policy-tree" and saved["method"] == "fbhsvi"
    assert main(["evaluate", str(path), "--episodes", "20000", "--discount", "1",
                 "--test-steps", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    mean = out.get("mean", out.get("score"))
    assert mean == pytest.approx(5.1908125, abs=4 * out.get("stderr", 0.05) + 1e-9)


def test_mmdp_command_gives_the_finite_horizon_value(capsys):
    from decpomdp.planning import solve_mmdp_finite

    out = _json(capsys, ["mmdp", "paper-grid", "--horizon", "50", "--discount", "0.95",
                         "--json"])
    expected = solve_mmdp_finite(decpomdp.load("paper-grid"), 50, 0.95).value
    assert out["horizon"] == 50 and out["value"] == pytest.approx(expected, rel=1e-12)
    assert out["value"] == pytest.approx(37.452, abs=1e-3)  # Table 1's MMDP column
    assert main(["mmdp", "paper-grid", "--horizon", "0"]) == 2
