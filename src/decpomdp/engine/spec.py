"""The head of an experiment file (TOML) that the sweeps' and the suite's parsers share."""

from __future__ import annotations

import tomllib
import typing
from collections.abc import Sequence
from typing import Any

from decpomdp.errors import ConfigError

__all__ = ["Fail", "read_head"]

#: ``fail(where, message)`` raises a :class:`ConfigError` naming the file, then ``where``.
Fail = typing.Callable[[str, str], typing.NoReturn]


def read_head(text: str, path: str, tables: Sequence[str], head: str,
              keys: Sequence[str]) -> tuple[dict[str, Any], dict[str, Any], Fail]:
    """``(data, data[head], fail)`` of TOML ``text`` (``path`` names it in errors): every
    top-level table one of ``tables``, the ``[head]`` table a table of ``keys`` only."""

    def fail(where: str, message: str) -> typing.NoReturn:
        raise ConfigError(f"{path}: {where}: {message}")

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: invalid TOML: {error}") from None
    for table in data:
        if table not in tables:
            fail(f"[{table}]", f"unknown table (expected {', '.join(f'[{t}]' for t in tables)})")
    main = data.get(head, {})
    if not isinstance(main, dict):
        fail(f"[{head}]", "expected a table")
    for key in main:
        if key not in keys:
            fail(f"[{head}] {key}", f"unknown key (known: {', '.join(keys)})")
    return data, main, fail
