"""The Monte Carlo study's statistics (studies.montecarlo_stats), each against an independent
reference: the Wilson interval against scipy's binomtest, the quantiles against the order
statistics they are defined as (and numpy), staying right with infinite cases, and the
regression against the coefficients a known linear model has analytically."""

import json
import math

import numpy as np
import pytest
from scipy.stats import binomtest

from turboelectric.errors import InputError
from turboelectric.report.writer import jsonable
from turboelectric.studies.montecarlo_stats import (PERCENTILES, Regression, p_fail, quantiles,
                                                    regression_sensitivities, wilson_interval)


@pytest.mark.parametrize("k, n", [(0, 1), (1, 1), (0, 10), (3, 10), (10, 10), (0, 10000), (1, 10000),
                                  (37, 10000), (5000, 10000), (10000, 10000), (2, 7)])
def test_the_wilson_interval_is_scipy_s(k, n):
    for confidence in (0.95, 0.99, 0.5):
        ref = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
        lo, hi = wilson_interval(k, n, confidence)
        assert lo == pytest.approx(ref.low, rel=1e-10, abs=1e-300)
        assert hi == pytest.approx(ref.high, rel=1e-10)
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    assert (lo == 0.0) == (k == 0) and (hi == 1.0) == (k == n)


def test_the_rule_of_three_bounds_no_failure_in_many_cases():
    # no failure in n cases: the 95 % upper bound is near 3/n (the "rule of three") and,
    # for Wilson, exactly z^2 / (n + z^2)
    z = 1.959963984540054
    n = 10000
    assert wilson_interval(0, n)[1] == pytest.approx(z * z / (n + z * z), rel=1e-12)
    assert wilson_interval(0, n)[1] == pytest.approx(3.0 / n, rel=0.4)


@pytest.mark.parametrize("args", [(0, 0), (3, 2), (-1, 5), (1.0, 5), (1, True), (1, 5, 1.0), (1, 5, 0.0)])
def test_a_bad_count_or_confidence_is_refused(args):
    with pytest.raises(InputError):
        wilson_interval(*args)


def test_p_fail_counts_the_failed_cases_with_their_interval():
    failed = np.zeros(10000, dtype=bool)
    failed[[3, 99, 5000]] = True
    out = p_fail(failed)
    ref = binomtest(3, 10000).proportion_ci(method="wilson")
    assert out.p == 3 / 10000 and out.cases == 3 and out.n == 10000
    assert out.ci95 == pytest.approx((ref.low, ref.high), rel=1e-10)
    assert json.loads(json.dumps(jsonable(out))) == {"p": out.p, "ci95": list(out.ci95), "cases": 3, "n": 10000}
    assert p_fail(np.zeros(5, dtype=bool)).ci95[0] == 0.0
    for bad in (np.zeros(5), np.zeros((2, 2), dtype=bool), np.zeros(0, dtype=bool)):
        with pytest.raises(InputError, match="boolean"):
            p_fail(bad)


def _order_statistic(values, p):
    """The inverted-CDF percentile by its definition: the smallest x with F(x) >= p/100."""
    s = sorted(values)
    return s[max(math.ceil(p / 100.0 * len(s)) - 1, 0)]


def test_quantiles_are_the_order_statistics_and_numpy_s():
    x = np.random.default_rng(1).normal(size=1001)
    q = quantiles(x)
    assert list(q) == [f"p{p}" for p in PERCENTILES] + ["min", "max"]
    for p in PERCENTILES:
        assert q[f"p{p}"] == _order_statistic(x, p)
        assert q[f"p{p}"] == np.percentile(x, p, method="inverted_cdf")
    assert q["min"] == x.min() and q["max"] == x.max()
    assert q["p50"] == np.median(x)  # an odd count: the middle case
    assert all(type(v) is float for v in q.values())
    assert quantiles([4.0, 1.0, 3.0, 2.0], ps=(25, 2.5, 100)) == {"p25": 1.0, "p2.5": 1.0, "p100": 4.0,
                                                                "min": 1.0, "max": 4.0}


def test_quantiles_with_cases_that_never_got_there_stay_right():
    # a tenth of the cases never reach the threshold: +inf
    x = np.concatenate([np.linspace(2.0, 4.0, 90), np.full(10, np.inf)])
    q = quantiles(x)
    assert not any(math.isnan(v) for v in q.values())
    assert math.isfinite(q["p50"]) and q["p50"] == _order_statistic(x, 50)
    assert q["p5"] == _order_statistic(x, 5) and q["p1"] == 2.0
    assert q["p95"] == math.inf and q["p99"] == math.inf and q["max"] == math.inf and q["min"] == 2.0
    assert quantiles(np.full(5, np.inf))["p50"] == math.inf


def test_nan_is_refused_naming_the_figure():
    with pytest.raises(ValueError, match=r"t95_total_s: 1 of 3 cases are NaN"):
        quantiles([1.0, np.nan, 2.0], figure="t95_total_s")
    with pytest.raises(InputError, match="non-empty"):
        quantiles([], figure="t95_total_s")
    with pytest.raises(InputError, match="percentiles"):
        quantiles([1.0], ps=(101,))


@pytest.fixture(scope="module")
def linear():
    rng = np.random.default_rng(21)
    n, s1, s2, sn = 5000, 1.5, 3.0, 0.2
    x1, x2 = rng.normal(0.0, s1, n), rng.normal(10.0, s2, n)
    y = 2.0 * x1 - 0.5 * x2 + rng.normal(0.0, sn, n)
    return x1, x2, y, (s1, s2, sn)


def test_the_regression_recovers_a_linear_model_s_standardized_coefficients(linear):
    x1, x2, y, (s1, s2, sn) = linear
    fit = regression_sensitivities({"x1": x1, "x2": x2, "flat": np.full(y.size, 3.0)}, y)
    assert isinstance(fit, Regression) and fit.cases == y.size
    # analytically: coefficient_i = b_i sd(x_i) / sd(y), R^2 = explained over total variance
    explained = (2.0 * s1) ** 2 + (0.5 * s2) ** 2
    sd_y = math.sqrt(explained + sn**2)
    assert fit.coefficients["x1"] == pytest.approx(2.0 * s1 / sd_y, abs=0.02)
    assert fit.coefficients["x2"] == pytest.approx(-0.5 * s2 / sd_y, abs=0.02)
    assert fit.coefficients["flat"] == 0.0
    assert fit.r2 == pytest.approx(explained / (explained + sn**2), abs=0.005)
    assert list(fit.coefficients) == ["x1", "x2", "flat"]


def test_the_regression_fits_the_finite_cases_only(linear):
    x1, x2, y, _ = linear
    y_inf, x2_nan = y.copy(), x2.copy()
    y_inf[:100] = np.inf
    x2_nan[100:150] = np.nan
    fit = regression_sensitivities({"x1": x1, "x2": x2_nan}, y_inf)
    ref = regression_sensitivities({"x1": x1[150:], "x2": x2[150:]}, y[150:])
    assert fit.cases == y.size - 150
    assert fit.coefficients == pytest.approx(ref.coefficients, rel=1e-12) and fit.r2 == pytest.approx(ref.r2)
    # an input the figure does not depend on gets a coefficient near 0
    noise = np.random.default_rng(5).normal(size=y.size)
    assert abs(regression_sensitivities({"x1": x1, "x2": x2, "noise": noise}, y).coefficients["noise"]) < 0.02


def test_the_regression_refuses_too_few_cases_and_a_flat_figure_explains_nothing():
    with pytest.raises(InputError, match="too few"):
        regression_sensitivities({"a": np.arange(3.0), "b": np.arange(3.0) ** 2}, np.array([1.0, 2.0, np.inf]))
    flat = regression_sensitivities({"a": np.arange(10.0)}, np.ones(10))
    assert flat.coefficients == {"a": 0.0} and flat.r2 == 0.0
    with pytest.raises(InputError, match="shape"):
        regression_sensitivities({"a": np.arange(4.0)}, np.ones(5))
