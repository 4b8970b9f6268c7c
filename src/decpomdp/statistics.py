"""The one summary of Monte Carlo scores: mean, standard error and 95% confidence interval.

Every mean / standard error / confidence interval the library reports comes
from :class:`Summary` (Table 1, the ablations, ``decpomdp learn`` and
``evaluate``, the sweeps' cells; the planners' Monte Carlo estimates should
too). It lives at the bottom of the package, beside ``errors``, so that every
layer may import it; ``decpomdp.evaluation.statistics`` re-exports it.

For ``n`` independent scores ``x_1 .. x_n`` (one per trial or test run):

- ``mean = (1/n) Σ x_i``;
- ``stderr = s / sqrt(n)`` with ``s`` the sample standard deviation
  (``ddof = 1``, Bessel's correction);
- ``ci95 = mean ± z_{0.975} stderr`` (normal approximation, ``z = 1.95996``),
  the interval of Table 1 (SPEC 6), or ``ci95_t = mean ± t_{0.975, n-1}
  stderr`` (Student's t), the interval of the sweeps, which run few trials.

**The n = 1 convention.** One score carries no estimate of its spread: for
``n = 1`` the standard error and both ends of either interval are ``NaN``
(written ``null`` in JSON, ``nan`` in CSV), never 0, which would claim a
certainty the data do not have. Zero scores are an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Summary", "Z95", "t_quantile_975"]

#: Two-sided 95% quantile of the standard normal (the CI uses the normal approximation).
Z95 = 1.959963984540054

# t_{0.975} for 1..30 degrees of freedom.
_T975 = (
    12.706204736, 4.302652730, 3.182446305, 2.776445105, 2.570581836, 2.446911851,
    2.364624252, 2.306004135, 2.262157163, 2.228138852, 2.200985160, 2.178812830,
    2.160368656, 2.144786688, 2.131449546, 2.119905299, 2.109815578, 2.100922040,
    2.093024054, 2.085963447, 2.079613845, 2.073873068, 2.068657610, 2.063898562,
    2.059538553, 2.055529439, 2.051830516, 2.048407142, 2.045229642, 2.042272456,
)


def t_quantile_975(df: int) -> float:
    """The 0.975 quantile of Student's t with ``df`` degrees of freedom (``NaN`` for ``df < 1``).

    A table up to 30, then the Cornish-Fisher expansion in ``1/df`` (error
    below 1e-6 there; Abramowitz & Stegun 26.7.5).
    """
    if df < 1:
        return math.nan
    if df <= len(_T975):
        return _T975[df - 1]
    z = Z95
    g1 = (z**3 + z) / 4
    g2 = (5 * z**5 + 16 * z**3 + 3 * z) / 96
    g3 = (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384
    g4 = (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / 92160
    return z + g1 / df + g2 / df**2 + g3 / df**3 + g4 / df**4


@dataclass(frozen=True)
class Summary:
    """Mean of ``n`` independent scores with its standard error and 95% CIs.

    ``stderr = std(scores, ddof=1) / sqrt(n)``; ``ci95 = mean ± 1.96 stderr``;
    ``ci95_t = mean ± t_{0.975, n-1} stderr``. For ``n = 1``, ``stderr`` and
    the intervals are ``NaN`` (see the module docstring).
    """

    mean: float
    stderr: float
    n: int

    def __post_init__(self) -> None:
        # JSON writes the n = 1 NaN as null: read it back as NaN, so that
        # Summary(**json.loads(...)) is the summary that was written
        stderr = math.nan if self.stderr is None else float(self.stderr)
        object.__setattr__(self, "mean", float(self.mean))
        object.__setattr__(self, "stderr", stderr)
        object.__setattr__(self, "n", int(self.n))

    @classmethod
    def from_dict(cls, record: dict) -> Summary:
        """The summary of a :meth:`to_dict` record, also after a JSON round trip (``null``)."""
        return cls(mean=record["mean"], stderr=record["stderr"], n=record["n"])

    @classmethod
    def of(cls, scores: Any) -> Summary:
        """Summarise scores ``(n,)`` (any shape is flattened: one score per independent run).

        Raises ``ValueError`` when there are no scores.
        """
        scores = np.asarray(scores, dtype=np.float64).ravel()
        if scores.size == 0:
            raise ValueError("no scores to summarise")
        n = int(scores.size)
        stderr = float(scores.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
        return cls(mean=float(scores.mean()), stderr=stderr, n=n)

    @property
    def ci95(self) -> tuple[float, float]:
        """``(low, high)`` of the normal-approximation 95% interval of the mean."""
        return (self.mean - Z95 * self.stderr, self.mean + Z95 * self.stderr)

    @property
    def ci95_t(self) -> tuple[float, float]:
        """``(low, high)`` of the Student-t 95% interval of the mean (``n - 1`` d.o.f.)."""
        half = t_quantile_975(self.n - 1) * self.stderr
        return (self.mean - half, self.mean + half)

    def to_dict(self) -> dict:
        """``{"mean", "stderr", "ci95", "n"}`` for JSON (NaN becomes ``null`` there)."""
        return {"mean": self.mean, "stderr": self.stderr, "ci95": list(self.ci95), "n": self.n}

    def __str__(self) -> str:
        """``"mean ± stderr"`` to 3 decimals; ``"mean ± n/a"`` for one score."""
        err = "n/a" if math.isnan(self.stderr) else f"{self.stderr:.3f}"
        return f"{self.mean:.3f} ± {err}"
