"""The one converter to plain JSON types, used by the CLI, the reports and the sweeps."""

from __future__ import annotations

import dataclasses
import math
from pathlib import PurePath
from typing import Any

__all__ = ["to_jsonable"]


def to_jsonable(value: Any) -> Any:
    """``value`` with only JSON types left: dicts, lists, str, int, float, bool, ``None``.

    Dataclass instances become dicts of their fields, tuples lists, NumPy arrays
    and scalars (anything with ``tolist``) Python values, paths strings, and NaN and
    infinities ``None`` (strict JSON has neither). Dict keys become strings.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # NumPy arrays and scalars
        return to_jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, PurePath):
        return str(value)
    return value
