"""Built-in problems and the bundled benchmark files; :func:`load` finds either."""

from __future__ import annotations

import os
from collections.abc import Callable
from importlib import resources
from pathlib import Path

from decpomdp.errors import ProblemNotFound
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.problems.dectiger import dec_tiger
from decpomdp.problems.grid import GridMap, grid_world, paper_grid

__all__ = ["load", "available", "bundled_path", "paper_grid", "grid_world", "GridMap", "dec_tiger"]

#: Bundled files whose numbers are syntax examples, not distributions.
SYNTAX_ONLY = frozenset({"example"})
_SUFFIXES = (".dpomdp.gz", ".dpomdp", ".toi-dpomdp")
#: Problems built in code. ``dectiger`` equals the bundled ``dectiger.dpomdp``
#: entry by entry (tested), so either source gives the same model.
_BUILT_IN: dict[str, Callable[[], DecPOMDP | TIDecPOMDP]] = {
    "paper-grid": paper_grid,
    "dectiger": dec_tiger,
}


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
) -> DecPOMDP | TIDecPOMDP:
    """Load a problem by bundled name or by path.

    Parameters
    ----------
    name_or_path : a built-in name (``paper-grid``), a bundled file's name
        without extension (``dectiger``, ``GridSmall``, ``twoCorridors_2``, ...),
        or a path to a ``.dpomdp``, ``.dpomdp.gz`` or ``.toi-dpomdp`` file.
    discount : override the problem's own discount.
    validate : check distributions on construction (default: on, except for
        the syntax-only ``example``).
    """
    text = os.fspath(name_or_path)
    if text in _BUILT_IN:
        return _BUILT_IN[text]().with_discount(discount)
    if os.path.exists(text) or (text.endswith(".toi-dpomdp") and os.path.exists(text + ".base")):
        path, check = Path(text), True if validate is None else validate
    elif text.endswith(_SUFFIXES) or os.sep in text:
        raise ProblemNotFound(f"{text}: no such file")
    else:
        path = bundled_path(text)
        check = (text not in SYNTAX_ONLY) if validate is None else validate
    from decpomdp.io import read_model  # the readers are only needed for files

    return read_model(path, validate=check).with_discount(discount)
