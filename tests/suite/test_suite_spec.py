"""decpomdp.suite.spec: suite files, and errors that name the file and the key."""

from __future__ import annotations

import pytest

from decpomdp.errors import ConfigError
from decpomdp.suite import default_suite_path, load_suite, parse_suite, quick_suite_path
from decpomdp.suite.runner import cells_of

BASE = """
[suite]
seed = 3
trials = 10
[criteria.paper]
horizon = 5
discount = 0.95
[criteria.literature]
per_problem = true
[methods.random]
[methods.mbdp-k2]
kind = "mbdp"
max_trees = 2
work_limit = 100
[problems.dectiger]
literature = { horizon = 3, discount = 1.0 }
trials = { random = 4 }
[problems.recycling]
literature = "no value here"
"""


def test_a_suite_file_reads_back_what_it_says():
    spec = parse_suite(BASE, path="s.toml")
    assert spec.name == "suite" and spec.seed == 3 and spec.trials == 10
    assert [c.name for c in spec.criteria] == ["paper", "literature"]
    assert [m.name for m in spec.methods] == ["random", "mbdp-k2"]
    tiger, recycling = spec.problems
    assert spec.criterion_for(tiger, spec.criteria[1]) == (3, 1.0)
    assert spec.criterion_for(recycling, spec.criteria[1]) == "no value here"
    assert spec.criterion_for(recycling, spec.criteria[0]) == (5, 0.95)
    assert tiger.trials_of(spec.methods[0], spec.trials) == 4
    assert recycling.trials_of(spec.methods[0], spec.trials) == 10


@pytest.mark.parametrize(
    "change,where",
    [
        (("[suite]", "[suite]\nbogus = 1"), "[suite] bogus"),
        (("seed = 3", "seed = -1"), "[suite] seed"),
        (("[methods.random]", "[methods.random]\nwork_limit = 5"), "[methods.random] work_limit"),
        (('kind = "mbdp"', 'kind = "mdbp"'), "[methods.mbdp-k2] kind"),
        (("max_trees = 2", "max_trees = 0"), "[methods.mbdp-k2] max_trees"),
        (("trials = { random = 4 }", "trials = { randum = 4 }"), "[problems.dectiger] trials"),
        (("horizon = 3, discount = 1.0", "horizon = 3, discount = 2.0"),
         "[problems.dectiger] literature discount"),
        (("horizon = 5\n", ""), "[criteria.paper]"),
        (("[problems.recycling]", "[problems.recycling]\nskip = { exact = \"x\" }"),
         "[problems.recycling] skip"),
        (("[criteria.literature]", "[criteria.literature]\nhorizon = 3"),
         "[criteria.literature]"),
        (("work_limit = 100", "work_limit = 100\nproblems = \"dectiger\""),
         "[methods.mbdp-k2] problems"),
        (("work_limit = 100", "work_limit = 100\nproblems = [\"nosuch\"]"),
         "[methods.mbdp-k2] problems"),
    ],
)
def test_every_mistake_names_the_file_and_the_key(change, where):
    old, new = change
    assert old in BASE
    with pytest.raises(ConfigError) as error:
        parse_suite(BASE.replace(old, new, 1), path="my-suite.toml")
    assert str(error.value).startswith(f"my-suite.toml: {where}")


def test_a_row_with_problems_runs_on_those_only():
    spec = parse_suite(BASE.replace("work_limit = 100", "work_limit = 100\nproblems = "
                                    "[\"recycling\"]"), path="s.toml")
    assert spec.methods[1].problems == ("recycling",) and "problems" not in spec.methods[1].options
    assert spec.name == "suite"
    skipped = {(c.problem, c.criterion): c.skipped for c in cells_of(spec)
               if c.method == "mbdp-k2"}
    assert skipped[("dectiger", "paper")] == (
        "this row runs on recycling only (the problems its entry in the suite file names)")
    assert skipped[("recycling", "paper")] is None
    # the key of a cell that runs is the same as without the restriction
    plain = {(c.problem, c.criterion, c.method): c.key for c in cells_of(parse_suite(BASE))}
    assert all(plain[(c.problem, c.criterion, c.method)] == c.key for c in cells_of(spec)
               if c.problem == "recycling")


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="x.toml: invalid TOML"):
        parse_suite("[suite", path="x.toml")
    with pytest.raises(ConfigError, match="no such suite file"):
        load_suite(tmp_path / "missing.toml")


def test_an_unknown_problem_names_its_entry():
    with pytest.raises(ConfigError, match=r"s.toml: \[problems.nosuch\]"):
        cells_of(parse_suite(BASE.replace("[problems.recycling]", "[problems.nosuch]"),
                             path="s.toml"))


def test_the_shipped_suites_read_and_cover_every_bundled_problem():
    from decpomdp.problems import SYNTAX_ONLY, available

    default = load_suite(default_suite_path())
    assert {p.name for p in default.problems} == set(available()) - SYNTAX_ONLY
    assert [(c.name, c.per_problem) for c in default.criteria] == [
        ("paper", False), ("literature", True)]
    paper = default.criteria[0]
    assert (paper.horizon, paper.discount) == (50, 0.95)
    kinds = {m.kind for m in default.methods}
    assert kinds == {"random", "init", "learner", "factored", "mbdp", "jesp", "periodic", "exact",
                     "fbhsvi", "controllers", "bound", "mmdp"}
    for method in default.methods:  # every planner row of the default suite has a work budget
        if not method.sampled and method.kind != "mmdp":
            assert "work_limit" in method.options, method.name
    quick = load_suite(quick_suite_path())
    assert {m.kind for m in quick.methods} == kinds


def test_every_literature_horizon_has_a_known_optimum():
    """The literature's criterion is where published optima are: each one given names one."""
    from decpomdp.problems.optima import known_optimum

    spec = load_suite(default_suite_path())
    for problem in spec.problems:
        setting = spec.criterion_for(problem, spec.criteria[1])
        if isinstance(setting, str):
            continue
        assert known_optimum(problem.name, setting[1], setting[0]) is not None, problem.name
