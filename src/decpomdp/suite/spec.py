"""Suite files: which problems, criteria and methods the suite benchmark runs (SPEC 11).

The format (``sweeps/suite.toml`` is the default suite; docs/guide/benchmarks.md has
the reference)::

    [suite]
    name = "suite"              # default: the file's stem
    seed = 0                    # every cell's seed (the protocol's, SPEC 6)
    trials = 2000               # sampled rows: trials (learners) or test runs (random, init)
    time_limit = 900            # safety stop per cell, seconds (a row it ends says so)
    memory_limit = "6G"         # per cell

    [criteria.paper]            # a criterion: a horizon and a discount for every problem
    horizon = 50
    discount = 0.95

    [criteria.literature]       # or one per problem: [problems.NAME] literature = {...}
    per_problem = true

    [problems.dectiger]
    literature = { horizon = 6, discount = 1.0 }
    [problems.twoCorridors_2]
    literature = "no published optimum"     # a string: the criterion is skipped, this is why
    trials = { paper = 8, random = 200 }    # per-method trials here (an integer: all methods)
    skip = { bound = "the flat model needs 3 GiB" }
    options = { mbdp-k5 = { work_limit = 1000 } }   # a row's options on this problem

    [methods.mbdp-k5]           # a row: a method kind and its options
    kind = "mbdp"
    max_trees = 5
    work_limit = 2000000
    problems = ["dectiger"]     # optional: the only problems it runs on (others: skipped)

Kinds: ``random`` (``config``), ``init`` (``preset``, ``config``), ``learner`` (``preset``,
``steps``, ``config``), the three tested as ``reading`` and ``greedy`` say (default: one
sampled test run per trial), ``factored`` (``steps``, ``config``), ``marl`` (BenchMARL's
IPPO, MAPPO or QMIX: ``algorithm``, ``frames``, ``seeds`` and BenchMARL's settings), and
the planners ``exact``, ``fbhsvi``, ``jesp``, ``periodic``, ``mbdp``, ``controllers``,
``bound``, ``mmdp`` with their registry options (:data:`decpomdp.planning.PLANNERS`) and
``work_limit``; every row may also name the only ``problems`` it runs on. Every mistake is a
:class:`~decpomdp.errors.ConfigError` naming the file and the key. A kind of one's own
joins this table through :func:`decpomdp.suite.register_kind`.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from decpomdp.engine.spec import Fail, read_head
from decpomdp.errors import ConfigError
from decpomdp.marl import ALGORITHMS

__all__ = ["SuiteSpec", "Criterion", "MethodSpec", "ProblemSpec", "load_suite", "parse_suite",
           "KINDS", "SAMPLED_KINDS", "default_suite_path", "quick_suite_path",
           "marl_suite_path"]

#: Method kinds and the options each takes (besides ``kind``), with what they must be.
_TESTS = {"greedy": "true or false (test with greedy instead of sampled actions)",
          "reading": "trials | one-policy (one learned policy tested over `trials` runs)"}
KINDS: dict[str, dict[str, str]] = {
    "random": {"trials": "an integer >= 1",
               "config": "a table of LearnerConfig fields (init is zero)", **_TESTS},
    "init": {"trials": "an integer >= 1", "preset": "a learner preset name",
             "config": "a table of LearnerConfig fields", **_TESTS},
    "learner": {"trials": "an integer >= 1", "preset": "a learner preset name",
                "steps": "an integer >= 0 (default: the preset's)",
                "config": "a table of LearnerConfig fields", **_TESTS},
    "factored": {"trials": "an integer >= 1", "steps": "an integer >= 0",
                 "config": "a table of FactoredConfig fields"},
    "ctde": {"trials": "an integer >= 1", "steps": "an integer >= 0 (default 10^5)",
             "config": "a table of CtdeConfig fields (docs/ctde.md)"},
    "marl": {"trials": "an integer >= 1 (test runs, split between the seeds' policies)",
             "algorithm": "ippo | mappo | qmix (default: the row's name)",
             "frames": "an integer >= 1 (environment steps per seed; default 10^6)",
             "seeds": "an integer >= 1 (independent BenchMARL runs; default 3)",
             "experiment": "a table of BenchMARL ExperimentConfig fields",
             "algorithm_config": "a table of the algorithm's BenchMARL config fields",
             "model": "a table of BenchMARL GruConfig fields",
             "greedy": "true or false (PPO: test with the argmax, not sampled actions)",
             "max_states": "an integer >= 1 (skip larger models; default 2500)"},
    "exact": {"work_limit": "an integer >= 1", "heuristic": "auto | qbg | qpomdp | qmdp",
              "max_horizon": "an integer >= 1 (skip longer horizons)"},
    "jesp": {"work_limit": "an integer >= 1", "restarts": "an integer >= 1",
             "max_horizon": "an integer >= 1 (skip longer horizons)",
             "max_tree_nodes": "an integer >= 1 (skip when a policy tree has more nodes)"},
    "periodic": {"work_limit": "an integer >= 1", "period": "an integer >= 1",
                 "restarts": "an integer >= 1",
                 "max_tree_nodes": "an integer >= 1 (skip when a period's policy tree has "
                                   "more nodes)"},
    "mbdp": {"work_limit": "an integer >= 1", "max_trees": "an integer >= 1",
             "max_observations": "an integer >= 1 (IMBDP)",
             "min_observations": "an integer >= 1 (skip unless an agent has this many)",
             "max_combinations": "an integer >= 1 (skip when K^|Z_i| exceeds it)"},
    "controllers": {"work_limit": "an integer >= 1", "n_nodes": "an integer >= 1",
                    "restarts": "an integer >= 1", "iterations": "an integer >= 1",
                    "max_system": "an integer >= 1 (skip when N^2 |S| exceeds it)"},
    "fbhsvi": {"work_limit": "an integer >= 1",
               "heuristic": "auto | qbg | qpomdp | qmdp | bound", "gap": "a number >= 0",
               "max_horizon": "an integer >= 1 (skip longer horizons)",
               "min_horizon": "an integer >= 1 (skip shorter horizons)",
               "bound_work_limit": "an integer >= 1 (the centralized bound's point backups)",
               "bound_gap": "a number > 0 (the centralized bound's relative gap)",
               "recursion": "auto, 0 or an integer >= 3 (the recursive payoffs' steps to go)"},
    "bound": {"work_limit": "an integer >= 1", "gap": "a number >= 0"},
    "mmdp": {},
}
#: The kinds whose value is a mean of test runs (they take ``trials``).
SAMPLED_KINDS = {"random", "init", "learner", "factored", "ctde", "marl"}
#: The kinds :func:`decpomdp.suite.register_kind` added: the row options they check are
#: ``work_limit``, ``max_horizon`` and ``min_horizon``; their own, the kind checks itself.
REGISTERED_KINDS: set[str] = set()
#: The row options the suite itself reads, whatever the kind.
ROW_OPTIONS = ("work_limit", "max_horizon", "min_horizon")
_SUITE_KEYS = {
    "name": "a non-empty string",
    "seed": "an integer >= 0",
    "trials": "an integer >= 1",
    "time_limit": "a number of seconds > 0",
    "memory_limit": 'a size such as "6G"',
    "out": "the results folder (relative to the current directory)",
}
_CRITERION_KEYS = ("horizon", "discount", "per_problem", "about")
_PROBLEM_KEYS = ("trials", "skip", "options", "about")
_TABLES = ("suite", "criteria", "problems", "methods")


@dataclass(frozen=True)
class Criterion:
    """A criterion: ``horizon`` steps of ``sum gamma^t r_t`` from ``b0`` (``per_problem``:
    each problem gives its own ``horizon`` and ``discount``)."""

    name: str
    horizon: int | None
    discount: float | None
    per_problem: bool
    about: str = ""


@dataclass(frozen=True)
class MethodSpec:
    """A row of the suite: a method kind and its options, as written; ``problems``, when
    given, the only problems the row runs on (its other cells are skipped, saying so)."""

    name: str
    kind: str
    options: dict[str, Any]
    problems: tuple[str, ...] = ()

    @property
    def sampled(self) -> bool:
        """Whether the row's value is a sample mean (learners, random, init)."""
        return self.kind in SAMPLED_KINDS


@dataclass(frozen=True)
class ProblemSpec:
    """A problem of the suite: its per-problem criteria, trials and skips."""

    name: str
    criteria: dict[str, tuple[int, float] | str] = field(default_factory=dict)
    trials: dict[str, int] = field(default_factory=dict)
    trials_all: int | None = None
    skip: dict[str, str] = field(default_factory=dict)
    options: dict[str, dict[str, Any]] = field(default_factory=dict)

    def options_of(self, method: MethodSpec) -> dict[str, Any]:
        """``method``'s options on this problem: the row's, updated by ``[problems] options``."""
        return {**method.options, **self.options.get(method.name, {})}

    def trials_of(self, method: MethodSpec, default: int) -> int:
        """The trials of sampled row ``method`` on this problem."""
        n = int(method.options.get("trials", default))
        if method.name in self.trials:
            return self.trials[method.name]
        if self.trials_all is not None:
            return min(n, self.trials_all)
        return n


@dataclass(frozen=True)
class SuiteSpec:
    """A validated suite file."""

    path: str
    name: str
    seed: int
    trials: int
    time_limit: float
    memory_limit: int
    out: str | None
    criteria: tuple[Criterion, ...]
    problems: tuple[ProblemSpec, ...]
    methods: tuple[MethodSpec, ...]

    def criterion_for(self, problem: ProblemSpec, criterion: Criterion) -> tuple[int, float] | str:
        """``(horizon, discount)`` of ``criterion`` on ``problem``, or why it does not apply."""
        if not criterion.per_problem:
            return int(criterion.horizon), float(criterion.discount)  # type: ignore[arg-type]
        given = problem.criteria.get(criterion.name)
        if given is None:
            return f"no {criterion.name} horizon given for {problem.name} in the suite file"
        return given


def default_suite_path() -> Path:
    """The shipped default suite (every bundled problem but the syntax example)."""
    return Path(__file__).with_name("suite.toml")


def quick_suite_path() -> Path:
    """The shipped ``--quick`` suite (a few small problems, small budgets: minutes)."""
    return Path(__file__).with_name("quick.toml")


def marl_suite_path(quick: bool = False) -> Path:
    """The shipped MARL suite (BenchMARL's IPPO, MAPPO, QMIX on every bundled problem at the
    paper's criterion), or its ``--quick`` version (Dec-Tiger and the paper's grid, a few
    thousand steps)."""
    return Path(__file__).with_name("marl-quick.toml" if quick else "marl.toml")


def load_suite(path: str | os.PathLike) -> SuiteSpec:
    """Read and validate a suite file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such suite file") from None
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not a UTF-8 text file ({error.reason})") from None
    return parse_suite(text, path=str(path), default_name=path.stem)


def _size(text: Any, where: str, fail: Fail) -> int:
    from decpomdp.budget import parse_memory

    try:
        return int(parse_memory(text))
    except (ConfigError, ValueError, TypeError) as error:
        fail(where, f"expected {_SUITE_KEYS['memory_limit']}, got {text!r} ({error})")


def parse_suite(text: str, *, path: str = "<string>", default_name: str = "suite") -> SuiteSpec:
    """Parse suite TOML ``text`` (``path`` names it in errors)."""
    data, suite, fail = read_head(text, path, _TABLES, "suite", tuple(_SUITE_KEYS))
    name = suite.get("name", default_name)
    if not isinstance(name, str) or not name:
        fail("[suite] name", f"expected {_SUITE_KEYS['name']}, got {name!r}")
    out = suite.get("out")
    if out is not None and (not isinstance(out, str) or not out):
        fail("[suite] out", f"expected a non-empty string, got {out!r}")
    seed = _integer(suite.get("seed", 0), 0, "[suite] seed", fail)
    trials = _integer(suite.get("trials", 2000), 1, "[suite] trials", fail)
    time_limit = suite.get("time_limit", 900.0)
    if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float)) or not (
        time_limit > 0
    ):
        fail("[suite] time_limit", f"expected {_SUITE_KEYS['time_limit']}, got {time_limit!r}")
    memory = _size(suite.get("memory_limit", "6G"), "[suite] memory_limit", fail)

    criteria = []
    for cname, raw, where in _entries(data, "criteria", fail):
        for key in raw:
            if key not in _CRITERION_KEYS:
                fail(f"{where} {key}", f"unknown key (known: {', '.join(_CRITERION_KEYS)})")
        per_problem = raw.get("per_problem", False)
        if not isinstance(per_problem, bool):
            fail(f"{where} per_problem", f"expected true or false, got {per_problem!r}")
        if per_problem:
            if "horizon" in raw or "discount" in raw:
                fail(where, "per_problem criteria take horizon and discount from [problems]")
            criteria.append(Criterion(cname, None, None, True, str(raw.get("about", ""))))
            continue
        horizon, discount = _criterion_pair(raw, where, fail)
        criteria.append(Criterion(cname, horizon, discount, False, str(raw.get("about", ""))))
    if not criteria:
        fail("[criteria]", "no criterion: add e.g. [criteria.paper] horizon = 50, discount = 0.95")
    names = {c.name for c in criteria}

    methods = []
    for mname, raw, where in _entries(data, "methods", fail):
        kind = raw.get("kind", mname)
        if kind not in KINDS:
            fail(f"{where} kind", f"unknown kind {kind!r} (known: {', '.join(KINDS)})")
        only = raw.get("problems", [])
        if not isinstance(only, list) or not all(isinstance(p, str) and p for p in only):
            fail(f"{where} problems", f"expected a list of problem names, got {only!r}")
        options = {k: v for k, v in raw.items() if k not in ("kind", "problems")}
        for key, value in options.items():
            if key not in KINDS[kind]:
                fail(f"{where} {key}", f"not an option of kind {kind!r} (options: "
                                       f"{', '.join(KINDS[kind]) or 'none'})")
            _check_option(kind, key, value, f"{where} {key}", fail)
        if kind == "marl" and "algorithm" not in options and mname not in ALGORITHMS:
            fail(f"{where} algorithm", "a marl row named other than ippo, mappo or qmix "
                                       "needs algorithm = ...")
        methods.append(MethodSpec(mname, kind, options, tuple(only)))
    if not methods:
        fail("[methods]", "no method: add e.g. [methods.random]")
    method_names = {m.name for m in methods}

    problems = []
    for pname, raw, where in _entries(data, "problems", fail,
                                      "expected a table (use {} for a problem with no settings)"):
        per: dict[str, tuple[int, float] | str] = {}
        for key, value in raw.items():
            if key in names:
                per[key] = (value if isinstance(value, str)
                            else _criterion_pair(value, f"{where} {key}", fail)
                            if isinstance(value, dict) else fail(
                                f"{where} {key}", "expected {horizon = H, discount = g} or a "
                                "string saying why the criterion does not apply"))
                continue
            if key not in _PROBLEM_KEYS:
                fail(f"{where} {key}", f"unknown key (known: {', '.join(_PROBLEM_KEYS)} and the "
                                       f"per-problem criteria {', '.join(sorted(names))})")
        for key in per:
            if not next(c for c in criteria if c.name == key).per_problem:
                fail(f"{where} {key}", f"criterion {key!r} is the same for every problem")
        trials_raw = raw.get("trials", {})
        trials_all, per_method = None, {}
        if isinstance(trials_raw, int):
            trials_all = _integer(trials_raw, 1, f"{where} trials", fail)
        elif isinstance(trials_raw, dict):
            for m, n in trials_raw.items():
                if m not in method_names:
                    fail(f"{where} trials", f"{m!r} is not a method of this suite")
                per_method[m] = _integer(n, 1, f"{where} trials.{m}", fail)
        else:
            fail(f"{where} trials", "expected an integer or a table {method = trials}")
        skip = raw.get("skip", {})
        if not isinstance(skip, dict) or not all(
            isinstance(v, str) and v for v in skip.values()
        ):
            fail(f"{where} skip", "expected a table {method = \"the reason\"}")
        for m in skip:
            if m not in method_names:
                fail(f"{where} skip", f"{m!r} is not a method of this suite")
        overrides = raw.get("options", {})
        if not isinstance(overrides, dict) or not all(
            isinstance(v, dict) for v in overrides.values()
        ):
            fail(f"{where} options", "expected a table {method = {option = value}}")
        by_name = {m.name: m for m in methods}
        for m, given in overrides.items():
            if m not in by_name:
                fail(f"{where} options", f"{m!r} is not a method of this suite")
            kind = by_name[m].kind
            for key, value in given.items():
                if key not in KINDS[kind]:
                    fail(f"{where} options.{m} {key}", f"not an option of kind {kind!r}")
                _check_option(kind, key, value, f"{where} options.{m} {key}", fail)
        problems.append(ProblemSpec(pname, per, per_method, trials_all, dict(skip),
                                    {m: dict(v) for m, v in overrides.items()}))
    if not problems:
        fail("[problems]", "no problem: add e.g. [problems.dectiger]")
    problem_names = {p.name for p in problems}
    for method in methods:
        for only in method.problems:
            if only not in problem_names:
                fail(f"[methods.{method.name}] problems", f"{only!r} is not a problem of this "
                                                          "suite")
    return SuiteSpec(path, name, seed, trials, float(time_limit), memory, out,
                     tuple(criteria), tuple(problems), tuple(methods))


def _table(data: dict, name: str, where: str, fail: Fail) -> dict:
    table = data.get(name, {})
    if not isinstance(table, dict):
        fail(where, "expected a table")
    return table


def _entries(data: dict, name: str, fail: Fail,
             expected: str = "expected a table") -> Iterator[tuple[str, dict, str]]:
    """``(key, table, where)`` of each ``[name.KEY]`` table (``expected``: the message
    when one is not a table)."""
    for key, raw in _table(data, name, f"[{name}]", fail).items():
        where = f"[{name}.{key}]"
        if not isinstance(raw, dict):
            fail(where, expected)
        yield key, raw, where


def _integer(value: Any, low: int, where: str, fail: Fail) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        fail(where, f"expected an integer >= {low}, got {value!r}")
    return value


def _criterion_pair(raw: dict, where: str, fail: Fail) -> tuple[int, float]:
    for key in raw:
        if key not in _CRITERION_KEYS:
            fail(f"{where} {key}", "unknown key (known: horizon, discount)")
    if "horizon" not in raw or "discount" not in raw:
        fail(where, "needs horizon (an integer >= 1) and discount (in [0, 1])")
    horizon = _integer(raw["horizon"], 1, f"{where} horizon", fail)
    discount = raw["discount"]
    if isinstance(discount, bool) or not isinstance(discount, (int, float)) or not (
        0.0 <= discount <= 1.0
    ):
        fail(f"{where} discount", f"expected a number in [0, 1], got {discount!r}")
    return horizon, float(discount)


def _check_option(kind: str, key: str, value: Any, where: str, fail: Fail) -> None:
    want = KINDS[kind][key]
    if kind in REGISTERED_KINDS and key not in ROW_OPTIONS:
        return  # a registered kind's own option: its run checks it
    if key == "preset":
        from decpomdp.learning import PRESETS

        if value not in PRESETS:
            fail(where, f"unknown preset {value!r} (known: {', '.join(PRESETS)})")
    elif key == "algorithm":
        if value not in ALGORITHMS:
            fail(where, f"expected {want}, got {value!r}")
    elif key in ("config", "experiment", "algorithm_config", "model"):
        if not isinstance(value, dict):
            fail(where, f"expected {want}")
    elif key == "greedy":
        if not isinstance(value, bool):
            fail(where, f"expected {want}, got {value!r}")
    elif key == "reading":
        if value not in ("trials", "one-policy"):
            fail(where, f"expected {want}, got {value!r}")
    elif key == "heuristic":
        if value not in ("auto", "qbg", "qpomdp", "qmdp") + (("bound",) if kind == "fbhsvi"
                                                             else ()):
            fail(where, f"expected {want}, got {value!r}")
    elif key in ("gap", "bound_gap"):
        if (isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0
                or (key == "bound_gap" and value == 0)):
            fail(where, f"expected {want}, got {value!r}")
    elif key == "recursion":
        if value == "auto":
            return
        if isinstance(value, bool) or not isinstance(value, int) or value in (1, 2) or value < 0:
            fail(where, f"expected {want}, got {value!r}")
    else:
        _integer(value, 0 if key == "steps" else 1, where, fail)
