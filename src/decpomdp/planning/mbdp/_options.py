"""MBDP's own options, checked (private to :mod:`~decpomdp.planning.mbdp.planner`).

:func:`_check_options` turns :func:`~decpomdp.planning.mbdp.planner.mbdp`'s keyword options
into an :class:`_Options` (a :class:`~decpomdp.errors.ConfigError` names the bad one),
the portfolio's weights included (:func:`_check_heuristics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from decpomdp.errors import ConfigError
from decpomdp.planning.mbdp.beliefs import DEFAULT_HEURISTICS, HEURISTICS


@dataclass(frozen=True)
class _Options:
    """MBDP's own options, checked (:func:`_check_options`); ``weights`` the portfolio's."""

    max_trees: int
    max_observations: int | None
    weights: dict[str, float]
    belief_tries: int
    own_belief_probability: float
    distinct: bool
    passes: int
    improve_rounds: int


def _is_count(value: Any, low: int) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= low


def _check_options(
    max_trees: Any,
    max_observations: Any,
    heuristics: Any,
    belief_tries: Any,
    own_belief_probability: Any,
    distinct: Any,
    passes: Any,
    improve_rounds: Any,
) -> _Options:
    """The checked options (a :class:`ConfigError` names the bad one)."""
    for name, value, low in (
        ("max_trees", max_trees, 1),
        ("belief_tries", belief_tries, 1),
        ("passes", passes, 1),
        ("improve_rounds", improve_rounds, 0),
    ):
        if not _is_count(value, low):
            raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    if max_observations is not None and not _is_count(max_observations, 1):
        raise ConfigError(
            f"max_observations must be an integer >= 1 or None, got {max_observations!r}"
        )
    p = own_belief_probability
    if isinstance(p, bool) or not (isinstance(p, int | float) and 0 <= p <= 1):
        raise ConfigError(f"own_belief_probability must lie in [0, 1], got {p!r}")
    if not isinstance(distinct, bool | np.bool_):
        raise ConfigError(f"distinct must be True or False, got {distinct!r}")
    return _Options(
        int(max_trees),
        None if max_observations is None else int(max_observations),
        _check_heuristics(heuristics),
        int(belief_tries),
        float(p),
        bool(distinct),
        int(passes),
        int(improve_rounds),
    )


def _check_heuristics(heuristics: Any) -> dict[str, float]:
    """The portfolio's weights (default :data:`DEFAULT_HEURISTICS`), checked."""
    try:
        weights = dict(DEFAULT_HEURISTICS if heuristics is None else heuristics)
    except (TypeError, ValueError):
        raise ConfigError(
            f"heuristics must be a {{name: weight}} dict, got {heuristics!r}"
        ) from None
    for name, weight in weights.items():
        if name not in HEURISTICS:
            raise ConfigError(
                f"heuristics: unknown heuristic {name!r}; choose from {', '.join(HEURISTICS)}"
            )
        ok = isinstance(weight, int | float) and not isinstance(weight, bool)
        if not (ok and math.isfinite(weight) and weight >= 0):
            raise ConfigError(f"heuristics: weight of {name!r} must be >= 0, got {weight!r}")
    if not sum(weights.values()) > 0:
        raise ConfigError("heuristics: the weights must not all be 0")
    return weights
