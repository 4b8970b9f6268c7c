"""The foundation's CLI: info, mmdp, and clean errors with exit code 2."""

import json
import subprocess
import sys

import pytest

from decpomdp.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_info_json_keys(capsys):
    code, out, _ = run_cli(capsys, "info", "paper-grid", "--json")
    record = json.loads(out)
    assert code == 0
    assert record["agents"] == 2 and record["states"] == 81
    assert record["actions"] == [4, 4] and record["observations"] == [3, 3]
    assert record["discount"] == 0.95 and record["transition_independent"] is True


def test_mmdp_dectiger(capsys):
    code, out, _ = run_cli(capsys, "mmdp", "dectiger", "--discount", "0.95", "--json")
    record = json.loads(out)
    assert code == 0 and record["discount"] == 0.95
    assert record["value"] == pytest.approx(20 / (1 - 0.95), abs=1e-9)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["info", "nope"], "unknown problem 'nope'"),
        (["mmdp", "dectiger"], "discount in [0, 1)"),
        (["info", "/no/such/file.dpomdp"], "no such file"),
    ],
)
def test_errors_are_one_line_exit_2(capsys, argv, message):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2
    assert message in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_console_script_exit_code_on_bad_option():
    proc = subprocess.run(
        [sys.executable, "-m", "decpomdp", "mmdp", "dectiger", "--discount", "x"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "invalid float value" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("error", [ValueError("a bug"), KeyError("a bug"), RuntimeError("a bug")])
def test_other_errors_are_bugs_with_a_traceback_exit_1(capsys, monkeypatch, error):
    """Only the library's own errors are user errors: anything else shows its traceback."""
    import decpomdp.commands.info as info

    def broken(args):
        raise error

    monkeypatch.setattr(info, "run", broken)
    code, out, err = run_cli(capsys, "info", "paper-grid")
    assert code == 1
    assert "Traceback" in err and type(error).__name__ in err
    assert err.rstrip().splitlines()[-1].startswith("decpomdp info: internal error: this is a bug")


def test_config_errors_stay_one_line_exit_2(capsys):
    code, _, err = run_cli(capsys, "plan", "dectiger", "--horizon", "2", "--method", "magic")
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err


def test_every_subcommand_prints_its_help(capsys):
    """--help of every subcommand exits 0 (argparse formats help strings: a stray % breaks it)."""
    from decpomdp.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for name in sub.choices:
        with pytest.raises(SystemExit) as done:
            main([name, "--help"])
        assert done.value.code == 0, name
        assert f"usage: decpomdp {name}" in capsys.readouterr().out


def test_add_command_runs_its_function_and_refills_its_description():
    """add_command: the parser runs the function given and keeps the description as one line."""
    import argparse
    import importlib

    from decpomdp.cli import build_parser
    from decpomdp.commands._common import add_command

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for name, parser in sub.choices.items():
        module = importlib.import_module(f"decpomdp.commands.{name}")
        assert parser.get_default("func") is module.run, name
        assert parser.description == " ".join(parser.description.split()), name
    top = argparse.ArgumentParser(prog="x")
    mine = add_command(top.add_subparsers(dest="command"), "demo", len, help="a demo",
                       description="""Two  lines
        of prose.""")
    assert mine.description == "Two lines of prose." and mine.get_default("func") is len
    assert top.parse_args(["demo"]).func is len


def test_a_named_command_loads_only_its_own_modules():
    """``decpomdp plan`` registers plan alone (the same parser and help as the full one) and
    imports no learner; ``decpomdp --help`` and an unknown command still see every command."""
    import subprocess
    import sys

    from decpomdp.cli import build_parser, command_names

    probe = ("import sys; from decpomdp.cli import main; "
             "code = main(['plan', 'dectiger', '--horizon', '2', '--json']); "
             "print(code, 'decpomdp.learning' in sys.modules, 'decpomdp.commands.learn' in "
             "sys.modules, file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=300)
    assert done.stderr.split()[-3:] == ["0", "False", "False"], done.stderr
    full = next(a for a in build_parser()._actions if a.dest == "command")
    assert sorted(full.choices) == command_names() and "learn" in full.choices
    for name in ("plan", "learn"):
        one = next(a for a in build_parser(only=name)._actions if a.dest == "command")
        assert list(one.choices) == [name]
        assert one.choices[name].format_help() == full.choices[name].format_help()
    unknown = subprocess.run([sys.executable, "-m", "decpomdp", "nosuch"], capture_output=True,
                             text=True, timeout=120)
    assert unknown.returncode == 2 and "invalid choice" in unknown.stderr
    assert all(name in unknown.stderr for name in command_names())
