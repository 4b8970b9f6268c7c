"""Summary statistics of Monte Carlo scores: mean, standard error, 95% confidence interval."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Summary", "Z95"]

#: Two-sided 95% quantile of the standard normal (the CI uses the normal approximation).
Z95 = 1.959963984540054


@dataclass(frozen=True)
class Summary:
    """Mean of ``n`` independent scores with its standard error and 95% CI.

    ``stderr = std(scores, ddof=1) / sqrt(n)``; ``ci95 = mean ± 1.96 stderr``.
    """

    mean: float
    stderr: float
    n: int

    @classmethod
    def of(cls, scores: np.ndarray) -> Summary:
        """Summarise a 1-D array of scores (one per independent run)."""
        scores = np.asarray(scores, dtype=np.float64).ravel()
        if scores.size == 0:
            raise ValueError("no scores to summarise")
        stderr = float(scores.std(ddof=1) / np.sqrt(scores.size)) if scores.size > 1 else 0.0
        return cls(mean=float(scores.mean()), stderr=stderr, n=int(scores.size))

    @property
    def ci95(self) -> tuple[float, float]:
        """``(low, high)`` of the 95% confidence interval of the mean."""
        return (self.mean - Z95 * self.stderr, self.mean + Z95 * self.stderr)

    def to_dict(self) -> dict:
        """``{"mean", "stderr", "ci95", "n"}`` for JSON."""
        return {"mean": self.mean, "stderr": self.stderr, "ci95": list(self.ci95), "n": self.n}

    def __str__(self) -> str:
        return f"{self.mean:.3f} ± {self.stderr:.3f}"
