"""Summary statistics of Monte Carlo scores: re-exports :mod:`decpomdp.statistics`.

The class lives in the low layer so that planners can use it too; this name stays for
the code and the users that import it from here (the same class object).
"""

from __future__ import annotations

from decpomdp.statistics import Z95, Summary, t_quantile_975

__all__ = ["Summary", "Z95", "t_quantile_975"]
