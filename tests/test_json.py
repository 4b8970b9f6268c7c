"""The one JSON converter (decpomdp._json.to_jsonable), used by the CLI, reports and sweeps."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from decpomdp._json import to_jsonable


@dataclass
class _Point:
    x: float
    tags: tuple


def test_every_kind_becomes_plain_json():
    value = {
        1: np.float64(0.5),
        "ints": np.arange(3, dtype=np.int64),
        "matrix": np.eye(2, dtype=np.float32),
        "flag": np.bool_(True),
        "bad": [math.nan, math.inf, -math.inf, np.float64("nan")],
        "point": _Point(1.5, (1, "a")),
        "path": Path("results") / "x.json",
        "none": None,
    }
    out = to_jsonable(value)
    assert out == {
        "1": 0.5,
        "ints": [0, 1, 2],
        "matrix": [[1.0, 0.0], [0.0, 1.0]],
        "flag": True,
        "bad": [None, None, None, None],
        "point": {"x": 1.5, "tags": [1, "a"]},
        "path": str(Path("results") / "x.json"),
        "none": None,
    }
    assert type(out["ints"][0]) is int and type(out["flag"]) is bool
    json.dumps(out, allow_nan=False)  # strict JSON


def test_the_cli_and_the_cell_engine_share_it():
    from decpomdp.commands import _common
    from decpomdp.engine import folder

    assert _common.to_jsonable is to_jsonable
    assert folder.to_jsonable is to_jsonable
