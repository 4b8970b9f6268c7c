"""Built-in problems and the bundled benchmark files; :func:`load` finds either."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from decpomdp.errors import ConfigError, ProblemNotFound
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.problems.dectiger import dec_tiger
from decpomdp.problems.grid import GridMap, grid_world, paper_grid
from decpomdp.problems.robot_grid import RobotGrid, robot_grid

__all__ = [
    "load",
    "available",
    "bundled_path",
    "parameters",
    "split_name",
    "Parameter",
    "paper_grid",
    "grid_world",
    "GridMap",
    "dec_tiger",
    "robot_grid",
    "RobotGrid",
]

#: Bundled files whose numbers are syntax examples, not distributions.
SYNTAX_ONLY = frozenset({"example"})
_SUFFIXES = (".dpomdp.gz", ".dpomdp", ".toi-dpomdp")


@dataclass(frozen=True)
class Parameter:
    """One parameter of a built-in problem (SPEC 3, "Problem parameters").

    ``kind`` is ``"choice"`` (one of ``choices``), ``"int"`` (an integer >= ``low``)
    or ``"float"`` (a finite number, within ``[low, high]`` where given).
    """

    name: str
    kind: str
    default: Any
    doc: str
    choices: tuple[str, ...] = ()
    low: float | None = None
    high: float | None = None

    def valid(self) -> str:
        """What values are valid, in words (for error messages)."""
        if self.kind == "choice":
            return " | ".join(self.choices)
        if self.kind == "int":
            return f"an integer >= {int(self.low or 0)}"
        if self.low is not None and self.high is not None:
            return f"a number in [{self.low:g}, {self.high:g}]"
        return "a finite number"

    def convert(self, problem: str, value: Any) -> Any:
        """``value`` (text from a name, or a Python value) as this parameter's type; checked."""
        bad = ConfigError(
            f"{problem}: parameter {self.name}={value!r} is invalid; expected {self.valid()}"
        )
        if self.kind == "choice":
            if str(value) not in self.choices:
                raise bad
            return str(value)
        if isinstance(value, bool):
            raise bad
        try:
            number = float(value) if self.kind == "float" else _integer(value)
        except (TypeError, ValueError):
            raise bad from None
        if not math.isfinite(number):
            raise bad
        if (self.low is not None and number < self.low) or (
            self.high is not None and number > self.high
        ):
            raise bad
        return number

    def text(self, value: Any) -> str:
        """``value`` as it appears in a model's name (``repr`` of floats round-trips)."""
        return repr(float(value)) if self.kind == "float" else str(value)


def _integer(value: Any) -> int:
    if isinstance(value, str):
        return int(value.strip())
    if isinstance(value, float) and not value.is_integer():
        raise ValueError(value)
    return int(value)


_REWARDS = (
    Parameter("success", "float", 0.8, "probability that a move succeeds", low=0.0, high=1.0),
    Parameter("goal_reward", "float", 20.0, "reward of reaching the goals"),
    Parameter("collision_reward", "float", -10.0, "reward of two robots in one cell"),
    Parameter("step_reward", "float", -1.0, "reward of any other step"),
)

_GRID_PARAMETERS = (
    Parameter(
        "reward", "choice", "arrival",
        "arrival: 20 from the state a step reaches; being: from the state it starts in",
        choices=("arrival", "being"),
    ),
    Parameter(
        "reset", "choice", "next-step",
        "next-step: the step after the arrival returns to the start; same-step: the arrival itself",
        choices=("next-step", "same-step"),
    ),
    *_REWARDS,
)

_ROBOT_PARAMETERS = (
    Parameter("agents", "int", 2, "number of robots (two per 3x3 tile)", low=1),
    *_REWARDS,
)


def _paper_grid(**params: Any) -> TIDecPOMDP:
    return paper_grid(**params)


def _robot_grid(**params: Any) -> RobotGrid:
    return robot_grid(**params)


#: Problems built in code, with their parameters. ``dectiger`` equals the bundled
#: ``dectiger.dpomdp`` entry by entry (tested), so either source gives the same model.
_BUILT_IN: dict[str, tuple[Callable[..., Any], tuple[Parameter, ...]]] = {
    "paper-grid": (_paper_grid, _GRID_PARAMETERS),
    "robot-grid": (_robot_grid, _ROBOT_PARAMETERS),
    "dectiger": (dec_tiger, ()),
}


def parameters(name: str) -> tuple[Parameter, ...]:
    """The parameters built-in problem ``name`` takes (in canonical order)."""
    if name not in _BUILT_IN:
        raise ProblemNotFound(_unknown(name))
    return _BUILT_IN[name][1]


def split_name(text: str) -> tuple[str, dict[str, str]]:
    """``"NAME:key=value,key=value"`` -> ``("NAME", {"key": "value", ...})`` (SPEC 3)."""
    base, sep, rest = text.partition(":")
    if not sep:
        return text, {}
    out: dict[str, str] = {}
    for item in rest.split(","):
        key, eq, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not key or not value:
            raise ConfigError(
                f"{text!r}: parameter {item!r} is not of the form key=value "
                "(problem parameters are NAME:key=value,key=value)"
            )
        if key in out:
            raise ConfigError(f"{text!r}: parameter {key!r} is given twice")
        out[key] = value
    return base, out


def _built_in(
    base: str, named: dict[str, str], keywords: dict[str, Any]
) -> DecPOMDP | TIDecPOMDP | RobotGrid:
    """Build problem ``base`` with the (checked) parameters given; name it canonically."""
    build, params = _BUILT_IN[base]
    by_name = {p.name: p for p in params}
    unknown = sorted((set(named) | set(keywords)) - set(by_name))
    if unknown:
        valid = ", ".join(f"{p.name}={p.valid()}" for p in params) or "none"
        raise ConfigError(
            f"{base}: unknown parameter(s) {', '.join(unknown)}; valid parameters: {valid}"
        )
    values = {k: by_name[k].convert(base, v) for k, v in named.items()}
    for key, value in keywords.items():
        value = by_name[key].convert(base, value)
        if key in values and values[key] != value:
            raise ConfigError(
                f"{base}: parameter {key} is {named[key]!r} in the name but {value!r} by keyword"
            )
        values[key] = value
    changed = {k: v for k, v in values.items() if v != by_name[k].default}
    canonical = base
    if changed:
        canonical += ":" + ",".join(
            f"{p.name}={p.text(changed[p.name])}" for p in params if p.name in changed
        )
    try:
        model = build(**changed)
    except ConfigError:
        raise
    except ValueError as error:  # a ModelError: inconsistent parameters
        raise type(error)(f"{canonical}: {error}") from None
    if model.name != canonical:
        model = dataclasses.replace(model, name=canonical, validate=False)
    return model


def _data_dir() -> Path:
    return Path(str(resources.files("decpomdp.problems") / "data"))


def _bundled() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for path in sorted(_data_dir().iterdir()):
        name = path.name
        if name.endswith(".toi-dpomdp.base"):
            out[name[: -len(".toi-dpomdp.base")]] = path.with_name(name[: -len(".base")])
            continue
        for suffix in (".dpomdp.gz", ".dpomdp"):
            if name.endswith(suffix):
                out[name[: -len(suffix)]] = path
                break
    return out


def available() -> list[str]:
    """Names :func:`load` accepts: the built-in problems and every bundled file."""
    return sorted({*_BUILT_IN, *_bundled()})


def bundled_path(name: str) -> Path:
    """Path of the bundled file for problem ``name`` (``.toi-dpomdp`` sets: the set's stem)."""
    try:
        return _bundled()[name]
    except KeyError:
        raise ProblemNotFound(_unknown(name)) from None


def _unknown(name: str) -> str:
    return f"unknown problem {name!r}; available: {', '.join(available())} (or a path to a file)"


def load(
    name_or_path: str | os.PathLike,
    *,
    discount: float | None = None,
    validate: bool | None = None,
    **params: Any,
) -> DecPOMDP | TIDecPOMDP | RobotGrid:
    """Load a problem by bundled name (with parameters, SPEC 3) or by path.

    Parameters
    ----------
    name_or_path : a built-in name (``paper-grid``), optionally with parameters
        (``paper-grid:reset=same-step``, ``robot-grid:agents=16,success=0.9``), a
        bundled file's name without extension (``dectiger``, ``GridSmall``,
        ``twoCorridors_2``, ...), or a path to a ``.dpomdp``, ``.dpomdp.gz`` or
        ``.toi-dpomdp`` file.
    discount : override the problem's own discount.
    validate : check distributions on construction (default: on, except for
        the syntax-only ``example``).
    **params : problem parameters, the same as in the name
        (``load("paper-grid", reset="same-step")``); see :func:`parameters`.

    Raises
    ------
    ProblemNotFound
        For an unknown name or a missing file.
    ConfigError
        For an unknown parameter or value (the message lists the valid ones), or for
        parameters given to a problem that takes none.

    Notes
    -----
    The model's name is the canonical form: the base name, then the parameters
    that differ from their defaults, in the problem's order
    (``load("paper-grid:reset=next-step")`` is ``load("paper-grid")``).
    """
    text = os.fspath(name_or_path)
    base, named = text, dict[str, str]()
    if not os.path.exists(text) and ":" in text:
        prefix = text.partition(":")[0]
        if prefix in _BUILT_IN or prefix in _bundled():
            base, named = split_name(text)
    if base in _BUILT_IN:
        return _built_in(base, named, params).with_discount(discount)
    if named or params:
        raise ConfigError(
            f"{base!r} takes no parameters (only the built-in problems "
            f"{', '.join(n for n, (_, p) in _BUILT_IN.items() if p)} do)"
        )
    if os.path.exists(text) or (text.endswith(".toi-dpomdp") and os.path.exists(text + ".base")):
        path, check = Path(text), True if validate is None else validate
    elif text.endswith(_SUFFIXES) or os.sep in text:
        raise ProblemNotFound(f"{text}: no such file")
    else:
        path = bundled_path(text)
        check = (text not in SYNTAX_ONLY) if validate is None else validate
    from decpomdp.io import read_model  # the readers are only needed for files

    return read_model(path, validate=check).with_discount(discount)
