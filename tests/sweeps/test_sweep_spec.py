"""decpomdp.sweeps.spec: reading sweep files, and every mistake named with its file and key."""

from __future__ import annotations

import subprocess
import sys

import pytest
from sweep_standin import STANDIN

from decpomdp.errors import ConfigError
from decpomdp.sweeps import cells_of, load_sweep, parse_sweep


def parse(text: str):
    return parse_sweep(text, path="bad.toml")


def standin(**replace: str) -> str:
    """The stand-in sweep with some lines replaced (``old=new``)."""
    text = STANDIN
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def test_reads_the_standin_sweep(standin_file):
    spec = load_sweep(standin_file)
    assert spec.name == "standin" and spec.problems == ("paper-grid", "dectiger")
    # 2 x 2 x 2 grid minus the two points with alpha_lose <= alpha_win (WoLF), kept in file order
    assert spec.points == (
        {"beta": 0.01, "alpha_win": 0.001, "alpha_lose": 0.004},
        {"beta": 0.01, "alpha_win": 0.001, "alpha_lose": 0.02},
        {"beta": 0.01, "alpha_win": 0.01, "alpha_lose": 0.02},
        {"beta": 0.1, "alpha_win": 0.001, "alpha_lose": 0.004},
        {"beta": 0.1, "alpha_win": 0.001, "alpha_lose": 0.02},
        {"beta": 0.1, "alpha_win": 0.01, "alpha_lose": 0.02},
    )
    assert spec.n_cells == 12
    assert spec.axes == ("beta", "alpha_win", "alpha_lose")
    assert (spec.figure_x, spec.figure_lines) == ("beta", "alpha_win")
    assert spec.configs[0] == {"beta": 0.01, "alpha_win": 0.001, "alpha_lose": 0.004,
                               "actor": "natural"}
    assert (spec.trials, spec.steps, spec.test_steps, spec.episodes) == (5, 100, 50, 2)


def test_points_cross_the_grid():
    spec = parse(standin(**{
        "alpha_win = [0.001, 0.01]\nalpha_lose = [0.004, 0.02]\n":
        "\n[[points]]\nalpha_win = 0.001\nalpha_lose = 0.004\n"
        "[[points]]\nalpha_win = 0.002\nalpha_lose = 0.03\n",
    }))
    assert [p["alpha_win"] for p in spec.points] == [0.001, 0.001, 0.002, 0.002]
    assert [p["beta"] for p in spec.points] == [0.01, 0.1, 0.01, 0.1]
    assert spec.axes == ("beta", "alpha_win", "alpha_lose")


def test_integers_for_float_fields_are_the_same_cell():
    a = cells_of(parse(standin(**{"beta = [0.01, 0.1]": "beta = [1, 2]"})))
    b = cells_of(parse(standin(**{"beta = [0.01, 0.1]": "beta = [1.0, 2.0]"})))
    assert [c.key for c in a] == [c.key for c in b]


@pytest.mark.parametrize(
    "replace, expected",
    [
        ({"trials = 5": "trails = 5"}, r"bad\.toml: \[sweep\] trails: unknown key"),
        ({"trials = 5": "trials = 0"}, r"\[sweep\] trials: expected an integer >= 1, got 0"),
        ({"trials = 5": "trials = true"}, r"\[sweep\] trials: expected"),
        ({"seed = 7\n": ""}, r"\[sweep\] seed: missing"),
        ({'problems = ["paper-grid", "dectiger"]': "problems = []"}, r"\[sweep\] problems"),
        ({'problems = ["paper-grid", "dectiger"]': 'problems = ["dectiger", "dectiger"]'},
         r"listed twice"),
        ({"beta = [0.01, 0.1]": "betaa = [0.01, 0.1]"},
         r"\[grid\]: 'betaa' is not a StandinConfig field"),
        ({"beta = [0.01, 0.1]": "beta = 0.01"}, r"\[grid\] beta: expected a non-empty list"),
        ({"beta = [0.01, 0.1]": "beta = [0.01, 0.01]"}, r"\[grid\] beta: a value is listed twice"),
        ({'actor = "natural"': 'actor = "natural"\nbeta = 0.3'},
         r"\[config\] beta: also swept"),
        ({'actor = "natural"': 'actorr = "natural"'}, r"\[config\]: 'actorr' is not"),
        ({'where = ["alpha_lose > alpha_win"]': 'where = ["alpha_lose >> 1"]'},
         r"\[sweep\] where: cannot read"),
        ({'where = ["alpha_lose > alpha_win"]': 'where = ["gamma > 1"]'},
         r"'gamma' is not a config field"),
        ({'where = ["alpha_lose > alpha_win"]\n': ""},
         r"point beta=0.01, alpha_win=0.01, alpha_lose=0.004: .*where"),
        ({'where = ["alpha_lose > alpha_win"]': 'where = ["beta > 5"]'},
         r"no config point satisfies"),
        ({"[config]": "[configs]"}, r"\[configs\]: unknown table"),
        ({"steps = 100": 'steps = 100\nengine = "fast"'}, r"\[sweep\] engine"),
        ({'task = "sweep_standin:standin_task"': 'task = "nope"'}, r'\[sweep\] task: expected'),
        ({'config_class = "sweep_standin:StandinConfig"':
          'config_class = "sweep_standin:Missing"'}, r"\[sweep\] config_class: cannot import"),
        ({"[grid]": "[figure]\nx = \"actor\"\n\n[grid]"}, r"\[figure\] x: 'actor' is not a swept"),
        ({"seed = 7": "seed = 7\n[broken"}, r"bad\.toml: invalid TOML"),
    ],
)
def test_bad_files_name_the_file_and_key(replace, expected):
    with pytest.raises(ConfigError, match=expected):
        parse(standin(**replace))


def test_cli_reports_a_bad_file_in_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(standin(**{"trials = 5": "trails = 5"}))
    out = subprocess.run([sys.executable, "-m", "decpomdp", "sweep", str(bad)],
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1
    assert "bad.toml: [sweep] trails: unknown key" in out.stderr


def test_a_file_that_is_not_utf8_is_a_config_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe[sweep]\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: not a UTF-8 text file"):
        load_sweep(bad)


def test_problem_paths_resolve_against_the_file(tmp_path):
    model = tmp_path / "models" / "tiger.dpomdp"
    model.parent.mkdir()
    from decpomdp.problems import bundled_path

    model.write_text(bundled_path("dectiger").read_text())
    (tmp_path / "s.toml").write_text(
        standin(**{'problems = ["paper-grid", "dectiger"]': 'problems = ["models/tiger.dpomdp"]'})
    )
    spec = load_sweep(tmp_path / "s.toml")
    assert spec.problems == ("models/tiger.dpomdp",)
    assert spec.problem_paths == (str(model.resolve()),)
