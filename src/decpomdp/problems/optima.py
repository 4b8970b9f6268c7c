"""Known optimal values of the bundled problems (``optima.csv``): what exact planners must reach.

Each row is ``(problem, discount, horizon, value, source)``: the value of the best
deterministic joint policy from ``b0`` over ``horizon`` steps, ``sum_{t<H} gamma^t E[r_t]``,
taken from a source outside this library's exact planners, or proven by them and by an
independent planner (the file's header lists them: MADP's optimal-value database, the JAIR
2016 table of FB-HSVI, brute force and closed forms computed in the tests, and values
proven here that RS-MAA*'s reference implementation proves too).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

__all__ = ["Optimum", "optima", "known_optimum"]


@dataclass(frozen=True)
class Optimum:
    """One known optimum.

    Attributes
    ----------
    problem, discount, horizon : the criterion (discount as printed at the source).
    value : the optimal value.
    source : where it comes from (``;``-separated tags, see ``optima.csv``).
    tolerance : how far a computed optimum may lie from ``value`` and still match it:
        one unit of the last digit printed for values published to a few decimals
        (``published`` alone: the JAIR table prints Dec-Tiger h7's 9.993568 as 9.9935,
        truncated), else ``1e-6`` (the other sources print 7 or more significant digits).
    """

    problem: str
    discount: float
    horizon: int
    value: float
    source: str
    tolerance: float

    def matches(self, value: float) -> bool:
        """Whether ``value`` equals this optimum within :attr:`tolerance`."""
        return abs(float(value) - self.value) <= self.tolerance


def _tolerance(text: str, source: str) -> float:
    if set(source.split(";")) == {"published"}:
        decimals = len(text.partition(".")[2])
        return 10.0**-decimals
    return 1e-6


@lru_cache(maxsize=1)
def optima() -> tuple[Optimum, ...]:
    """Every row of ``optima.csv``, in file order."""
    text = (resources.files("decpomdp.problems") / "optima.csv").read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    return tuple(
        Optimum(r["problem"], float(r["discount"]), int(r["horizon"]), float(r["value"]),
                r["source"], _tolerance(r["value"], r["source"]))
        for r in csv.DictReader(lines)
    )


def known_optimum(problem: str, discount: float, horizon: int) -> Optimum | None:
    """The known optimum of ``problem`` at ``(discount, horizon)``, or ``None``.

    The discount must equal the row's to 12 digits: MADP's single-precision
    ``0.8999999761581421`` is a criterion of its own, not ``0.9``.
    """
    for row in optima():
        if row.problem == problem and row.horizon == horizon and abs(
            row.discount - float(discount)
        ) <= 1e-12:
            return row
    return None
