"""Sweep files: read a TOML file (stdlib ``tomllib``) into a validated :class:`SweepSpec`.

The format (``docs/sweeps.md`` has the full reference)::

    [sweep]
    name = "example"                 # default: the file's stem
    problems = ["paper-grid", "dectiger"]   # names for decpomdp.load, or paths
    discount = 0.95                  # model discount override (omit: each model's own)
    seed = 2008                      # the sweep's seed; every cell's seeds derive from it
    trials = 8                       # trials per cell (one task = one batch of trials)
    steps = 2000                     # learning steps per trial
    test_steps = 50                  # length of each test run
    episodes = 1                     # test runs per trial
    greedy = false                   # greedy test actions instead of sampled ones
    engine = "compiled"
    where = ["alpha_lose > alpha_win"]   # keep only the points that satisfy these
    task = "decpomdp.sweeps.tasks:learn_and_evaluate"   # what one cell runs
    config_class = "decpomdp.learning:LearnerConfig"    # the fields [config]/[grid] may set

    [config]                         # LearnerConfig fields fixed for every cell
    tau = 1.0

    [grid]                           # the product of these value lists
    beta = [0.01, 0.05]

    [[points]]                       # explicit points, each crossed with the grid
    alpha_win = 0.001
    alpha_lose = 0.004

    [figure]
    x = "beta"                       # default: the first axis that varies
    lines = "alpha_win"              # default: the second one

Every mistake is a :class:`~decpomdp.errors.ConfigError` that names the file
and the key.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import operator
import os
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from decpomdp.engine.spec import Fail, read_head
from decpomdp.errors import ConfigError

__all__ = ["SweepSpec", "load_sweep", "parse_sweep", "DEFAULT_TASK", "DEFAULT_CONFIG_CLASS"]

#: The task a cell runs unless the file names another: learn, then evaluate.
DEFAULT_TASK = "decpomdp.sweeps.tasks:learn_and_evaluate"
#: The config dataclass whose fields a sweep sets, unless the file names another.
DEFAULT_CONFIG_CLASS = "decpomdp.learning:LearnerConfig"

_SWEEP_KEYS = {
    "name": "a name for the sweep (default: the file's stem)",
    "problems": "a non-empty list of problem names or paths",
    "discount": "a model discount override in [0, 1]",
    "seed": "a non-negative integer",
    "trials": "an integer >= 1",
    "steps": "an integer >= 0",
    "test_steps": "an integer >= 1",
    "episodes": "an integer >= 1",
    "greedy": "true or false",
    "engine": '"compiled" or "reference"',
    "where": 'a list of conditions such as "alpha_lose > alpha_win"',
    "task": '"module:function" run for each cell',
    "config_class": '"module:Class", the config dataclass the task takes',
    "out": "the results folder (relative to the current directory)",
}
_TABLES = ("sweep", "config", "grid", "points", "figure")
_FIGURE_KEYS = ("x", "lines")
_OPS = {
    "<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge,
    "==": operator.eq, "!=": operator.ne,
}
#: ``fail(where, message)`` raises the ConfigError that names the file, table and key.

_CONDITION = re.compile(r"^\s*([A-Za-z_]\w*)\s*(<=|>=|==|!=|<|>)\s*(\S+)\s*$")


@dataclass(frozen=True)
class Condition:
    """``left OP right``: ``left`` a config field, ``right`` a field or a number."""

    left: str
    op: str
    right: str | float
    text: str

    def holds(self, values: dict[str, Any], fail: Fail) -> bool:
        """Whether the condition holds for the config ``values`` (defaults included)."""
        try:
            right = values[self.right] if isinstance(self.right, str) else self.right
            return bool(_OPS[self.op](values[self.left], right))
        except KeyError as error:
            fail("[sweep] where", f"{self.text!r}: {error} has no value (set it or give a default)")
        except TypeError as error:
            fail("[sweep] where", f"{self.text!r}: cannot compare ({error})")


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: problems × config points, and how each cell runs.

    Attributes
    ----------
    path : the file it was read from (``"<string>"`` for text).
    name : the sweep's name.
    problems : problem names or paths, as written (they are part of each cell's identity).
    problem_paths : where each problem is loaded from (paths resolved against the file's folder).
    discount : model discount override, or ``None``.
    seed, trials, steps, test_steps, episodes, greedy, engine : see the module docstring.
    fixed : the ``[config]`` values.
    points : the config points, each a dict of the swept fields only, in file order
        (grid product, last key fastest, crossed with ``[[points]]``).
    axes : the swept fields that take more than one value, in file order.
    figure_x, figure_lines : the figure's axes (``None``: none to draw).
    task : ``"module:function"``.
    out : the results folder from the file, or ``None``.
    configs : the full resolved config of each point (every field of the config class).
    """

    path: str
    name: str
    problems: tuple[str, ...]
    problem_paths: tuple[str, ...]
    discount: float | None
    seed: int
    trials: int
    steps: int
    test_steps: int
    episodes: int
    greedy: bool
    engine: str
    fixed: dict[str, Any]
    points: tuple[dict[str, Any], ...]
    axes: tuple[str, ...]
    figure_x: str | None
    figure_lines: str | None
    task: str
    out: str | None
    configs: tuple[dict[str, Any], ...] = field(repr=False)

    @property
    def n_cells(self) -> int:
        """``len(problems) * len(points)``."""
        return len(self.problems) * len(self.points)


def load_sweep(path: str | os.PathLike, config_cls: type | None = None) -> SweepSpec:
    """Read and validate a sweep file.

    ``config_cls`` is the config dataclass whose fields may be swept (default:
    the file's ``config_class``, else :class:`decpomdp.learning.LearnerConfig`).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not a UTF-8 text file ({error.reason} at byte "
                          f"{error.start})") from None
    return parse_sweep(text, path=str(path), base=path.parent, default_name=path.stem,
                       config_cls=config_cls)


def parse_sweep(
    text: str,
    *,
    path: str = "<string>",
    base: str | os.PathLike = ".",
    default_name: str = "sweep",
    config_cls: type | None = None,
) -> SweepSpec:
    """Parse sweep TOML ``text``; ``base`` is the folder that relative problem paths start from."""
    data, sweep, fail = read_head(text, path, _TABLES, "sweep", tuple(_SWEEP_KEYS))

    def integer(key: str, default: int | None, low: int) -> int:
        if key not in sweep:
            if default is None:
                fail(f"[sweep] {key}", f"missing: {_SWEEP_KEYS[key]}")
            return default
        value = sweep[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            fail(f"[sweep] {key}", f"expected {_SWEEP_KEYS[key]}, got {value!r}")
        return value

    problems = sweep.get("problems")
    if (not isinstance(problems, list) or not problems
            or not all(isinstance(p, str) and p for p in problems)):
        fail("[sweep] problems", f"expected {_SWEEP_KEYS['problems']}, got {problems!r}")
    if len(set(problems)) != len(problems):
        fail("[sweep] problems", f"a problem is listed twice: {problems}")
    discount = sweep.get("discount")
    if discount is not None and (
        isinstance(discount, bool) or not isinstance(discount, (int, float))
        or not 0.0 <= discount <= 1.0
    ):
        fail("[sweep] discount", f"expected {_SWEEP_KEYS['discount']}, got {discount!r}")
    greedy = sweep.get("greedy", False)
    if not isinstance(greedy, bool):
        fail("[sweep] greedy", f"expected true or false, got {greedy!r}")
    engine = sweep.get("engine", "compiled")
    if engine not in ("compiled", "reference"):
        fail("[sweep] engine", f"expected {_SWEEP_KEYS['engine']}, got {engine!r}")
    task = sweep.get("task", DEFAULT_TASK)
    if not isinstance(task, str) or not re.fullmatch(r"[\w.]+:\w+", task):
        fail("[sweep] task", f'expected "module:function", got {task!r}')
    class_name = sweep.get("config_class", DEFAULT_CONFIG_CLASS)
    if not isinstance(class_name, str) or not re.fullmatch(r"[\w.]+:\w+", class_name):
        fail("[sweep] config_class", f'expected "module:Class", got {class_name!r}')
    name = sweep.get("name", default_name)
    out = sweep.get("out")
    for key, value in (("name", name), ("out", out)):
        if value is not None and (not isinstance(value, str) or not value):
            fail(f"[sweep] {key}", f"expected a non-empty string, got {value!r}")

    if config_cls is None:
        config_cls = _config_class(class_name, fail)
    fields = {f.name: f for f in dataclasses.fields(config_cls) if f.init}
    hints = typing.get_type_hints(config_cls)

    def value_of(where: str, key: str, value: Any) -> Any:
        if key not in fields:
            fail(where, f"{key!r} is not a {config_cls.__name__} field "
                        f"(fields: {', '.join(fields)})")
        if isinstance(value, (dict, list)):
            fail(f"{where} {key}", f"expected a single value, got {value!r}")
        return _coerce(hints[key], value)

    fixed = {k: value_of("[config]", k, v) for k, v in _table(data, "config", fail).items()}
    grid = _table(data, "grid", fail)
    axes_values: dict[str, list[Any]] = {}
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            fail(f"[grid] {key}", f"expected a non-empty list of values, got {values!r}")
        coerced = [value_of("[grid]", key, v) for v in values]
        if len({_canonical(v) for v in coerced}) != len(coerced):
            fail(f"[grid] {key}", f"a value is listed twice: {values}")
        axes_values[key] = coerced
    raw_points = data.get("points", [])
    if not isinstance(raw_points, list) or not all(isinstance(p, dict) for p in raw_points):
        fail("[[points]]", "expected an array of tables ([[points]] ...)")
    listed = [
        {k: value_of(f"[[points]] #{i + 1}", k, v) for k, v in p.items()}
        for i, p in enumerate(raw_points)
    ]
    for i, p in enumerate(listed):
        for key in p:
            if key in axes_values:
                fail(f"[[points]] #{i + 1} {key}", "also swept in [grid]; set it in one place")
    for key in fixed:
        if key in axes_values or any(key in p for p in listed):
            fail(f"[config] {key}", "also swept in [grid] or [[points]]; set it in one place")

    combos = itertools.product(*axes_values.values())
    grid_points = [dict(zip(axes_values, combo)) for combo in combos]
    points = [{**g, **p} for p in (listed or [{}]) for g in grid_points]

    conditions = _conditions(sweep.get("where", []), fields, fail)
    configs = []
    kept = []
    defaults: dict[str, Any] = {}
    for field_name, f in fields.items():
        if f.default is not dataclasses.MISSING:
            defaults[field_name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            defaults[field_name] = f.default_factory()
    for point in points:
        values = {**fixed, **point}
        # filter before building the config: the dropped points are the ones it would reject
        if not all(c.holds({**defaults, **values}, fail) for c in conditions):
            continue
        kept.append(point)
        configs.append(_resolve(config_cls, values, path, point))
    if not kept:
        fail("[sweep] where", "no config point satisfies the conditions")
    keys = {_canonical(c) for c in configs}
    if len(keys) != len(configs):
        fail("[[points]]", "two points give the same config")

    swept = list(axes_values) + [k for p in listed for k in p if k not in axes_values]
    swept = list(dict.fromkeys(swept))
    axes = tuple(k for k in swept if len({_canonical(p.get(k)) for p in kept}) > 1)
    figure = _table(data, "figure", fail)
    for key in figure:
        if key not in _FIGURE_KEYS:
            fail(f"[figure] {key}", f"unknown key (known: {', '.join(_FIGURE_KEYS)})")
        if figure[key] not in axes:
            fail(f"[figure] {key}",
                 f"{figure[key]!r} is not a swept axis (axes: {', '.join(axes)})")
    figure_x = figure.get("x", axes[0] if axes else None)
    rest = [a for a in axes if a != figure_x]
    figure_lines = figure.get("lines", rest[0] if rest else None)
    if figure_lines is not None and figure_lines == figure_x:
        fail("[figure] lines", "must differ from [figure] x")

    base = Path(base)
    problem_paths = tuple(
        str((base / p).resolve()) if (base / p).exists() and not Path(p).is_absolute() else p
        for p in problems
    )
    return SweepSpec(
        path=path,
        name=name,
        problems=tuple(problems),
        problem_paths=problem_paths,
        discount=None if discount is None else float(discount),
        seed=integer("seed", None, 0),
        trials=integer("trials", None, 1),
        steps=integer("steps", None, 0),
        test_steps=integer("test_steps", 50, 1),
        episodes=integer("episodes", 1, 1),
        greedy=greedy,
        engine=engine,
        fixed=fixed,
        points=tuple(kept),
        axes=axes,
        figure_x=figure_x,
        figure_lines=figure_lines,
        task=task,
        out=out,
        configs=tuple(configs),
    )


def _table(data: dict, name: str, fail: Fail) -> dict:
    table = data.get(name, {})
    if name != "points" and not isinstance(table, dict):
        fail(f"[{name}]", "expected a table")
    return table


def _config_class(name: str, fail: Fail) -> type:
    import importlib

    module_name, _, attr = name.partition(":")
    try:
        cls = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as error:
        fail("[sweep] config_class", f"cannot import {name} ({error})")
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        fail("[sweep] config_class", f"{name} is not a dataclass")
    return cls


def _coerce(hint: Any, value: Any) -> Any:
    """An integer written for a float field becomes a float, so ``1`` and ``1.0`` are one cell."""
    union = typing.get_origin(hint) in (typing.Union, types.UnionType)
    floats = hint is float or (union and float in typing.get_args(hint))
    if floats and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _resolve(config_cls: type, values: dict[str, Any], path: str, point: dict) -> dict[str, Any]:
    """Every field of ``config_cls(**values)``, or a ConfigError naming the point."""
    try:
        config = config_cls(**values)
    except (ConfigError, ValueError, TypeError) as error:
        shown = ", ".join(f"{k}={v!r}" for k, v in point.items()) or "the fixed config"
        raise ConfigError(
            f"{path}: point {shown}: {error} (drop such points with [sweep] where = [...])"
        ) from None
    return {f.name: getattr(config, f.name) for f in dataclasses.fields(config) if f.init}


def _conditions(raw: Any, fields: dict, fail: Fail) -> list[Condition]:
    if not isinstance(raw, list) or not all(isinstance(c, str) for c in raw):
        fail("[sweep] where", f"expected {_SWEEP_KEYS['where']}, got {raw!r}")
    out = []
    for text in raw:
        match = _CONDITION.match(text)
        if not match:
            fail("[sweep] where", f"cannot read {text!r} (expected FIELD OP FIELD-or-NUMBER, "
                                  f"OP one of {' '.join(_OPS)})")
        left, op, right = match.groups()
        if left not in fields:
            fail("[sweep] where", f"{text!r}: {left!r} is not a config field")
        rvalue: str | float = right
        if right not in fields:
            try:
                number = float(right)
            except ValueError:
                number = math.nan
            if not math.isfinite(number):
                fail("[sweep] where", f"{text!r}: {right!r} is neither a config field nor a number")
            rvalue = number
        out.append(Condition(left, op, rvalue, text))
    return out


def _canonical(value: Any) -> str:
    import json

    return json.dumps(value, sort_keys=True, separators=(",", ":"))
