"""The one Summary (decpomdp.statistics): mean, standard error, both 95% intervals, n = 1."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from decpomdp.statistics import Z95, Summary, t_quantile_975

SCORES = arrays(
    np.float64,
    st.integers(2, 60),
    elements=st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False),
)


def t_cdf(q: float, df: int, points: int = 20_001) -> float:
    """Student's t CDF at ``q > 0`` by Simpson's rule on its density (an independent reference)."""
    x = np.linspace(0.0, q, points)
    log_c = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    pdf = np.exp(log_c - (df + 1) / 2 * np.log1p(x**2 / df))
    h = q / (points - 1)
    return 0.5 + h / 3 * (pdf[0] + pdf[-1] + 4 * pdf[1:-1:2].sum() + 2 * pdf[2:-1:2].sum())


@pytest.mark.parametrize("df", [1, 2, 3, 5, 10, 29, 30, 31, 45, 100, 1000])
def test_t_quantile_is_the_975_point_of_students_t(df):
    assert t_cdf(t_quantile_975(df), df) == pytest.approx(0.975, abs=1e-7)


def test_z95_is_the_975_point_of_the_normal():
    assert 0.5 * math.erfc(-Z95 / math.sqrt(2)) == pytest.approx(0.975, abs=1e-15)


def test_summary_against_the_textbook_formulas():
    x = np.array([2.0, 3.0, 7.0])
    s = Summary.of(x)
    se = math.sqrt(((x - 4.0) ** 2).sum() / 2) / math.sqrt(3)  # Bessel-corrected, by hand
    assert (s.mean, s.n) == (4.0, 3)
    assert s.stderr == pytest.approx(se, rel=1e-15)
    assert s.ci95 == pytest.approx((4.0 - Z95 * se, 4.0 + Z95 * se), rel=1e-15)
    assert s.ci95_t == pytest.approx((4.0 - 4.302652730 * se, 4.0 + 4.302652730 * se))
    assert s.to_dict() == {"mean": 4.0, "stderr": s.stderr, "ci95": list(s.ci95), "n": 3}
    assert str(s) == f"4.000 ± {se:.3f}"


def test_one_score_has_no_standard_error():
    """The documented n = 1 convention: NaN standard error and intervals, never 0."""
    s = Summary.of([5.0])
    assert s.mean == 5.0 and s.n == 1
    assert math.isnan(s.stderr)
    assert all(math.isnan(v) for v in (*s.ci95, *s.ci95_t))
    assert str(s) == "5.000 ± n/a"


@pytest.mark.parametrize("scores", [[5.0], [1.0, 2.0, 4.0]])
def test_a_json_round_trip_gives_the_same_summary(scores):
    from decpomdp._json import to_jsonable

    s = Summary.of(scores)
    back = json.loads(json.dumps(to_jsonable(s.to_dict())))
    fields = {k: back[k] for k in ("mean", "stderr", "n")}
    for again in (Summary.from_dict(back), Summary(**fields)):
        assert (again.mean, again.n, str(again)) == (s.mean, s.n, str(s))
        assert again.stderr == s.stderr or (math.isnan(again.stderr) and math.isnan(s.stderr))


def test_no_scores_is_an_error():
    with pytest.raises(ValueError, match="no scores"):
        Summary.of([])


@settings(max_examples=200, deadline=None)
@given(SCORES)
def test_intervals_are_centred_and_t_is_wider(x):
    s = Summary.of(x)
    assert s.stderr >= 0 and s.n == x.size
    for lo, hi in (s.ci95, s.ci95_t):
        assert lo <= s.mean <= hi
        assert (lo + hi) / 2 == pytest.approx(s.mean, abs=1e-9 * (1 + abs(s.mean)))
    assert s.ci95_t[1] - s.ci95_t[0] >= s.ci95[1] - s.ci95[0]


@settings(max_examples=100, deadline=None)
@given(SCORES)
def test_summary_matches_numpy(x):
    s = Summary.of(x)
    assert s.mean == float(x.mean())
    assert s.stderr == float(x.std(ddof=1) / np.sqrt(x.size))


def test_evaluation_statistics_is_the_same_class():
    from decpomdp.evaluation import statistics

    assert statistics.Summary is Summary and statistics.Z95 == Z95
