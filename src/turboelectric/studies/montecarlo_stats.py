"""The statistics of the Monte Carlo operability study (issue 21): a failure probability with
its confidence interval, the quantiles of a figure over the cases, and which inputs drive
a figure.

    `wilson_interval`  the Wilson score interval of a binomial proportion
    `p_fail`           the share of cases failed, with its 95 % Wilson interval
    `quantiles`        percentiles, min and max of a figure, JSON-ready; a case that never
                       reached a threshold is +inf, and the percentiles stay right with it
    `regression_sensitivities`  standardized linear-regression coefficients of a figure on
                       the inputs (`Regression`), on the cases where all are finite

Percentiles are the order statistics of the inverted empirical CDF (numpy's
"inverted_cdf"): each is a value some case had. An interpolating definition would mix a
finite case with an infinite one, and numpy's linear interpolation turns that into NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtri

from turboelectric.errors import InputError
from turboelectric.report.summary import Record

__all__ = ["PERCENTILES", "FailureProbability", "Regression", "p_fail", "quantiles", "regression_sensitivities", "wilson_interval"]

PERCENTILES = (1, 5, 50, 95, 99)


def _count(x, what: str) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        raise InputError(f"{what} = {x!r} is not an integer")
    return int(x)


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The two-sided Wilson score interval of a proportion: k successes in n trials, at
    `confidence` (0..1, exclusive). Exact 0 below at k = 0 and 1 above at k = n."""
    k, n = _count(k, "k"), _count(n, "n")
    if n < 1 or not 0 <= k <= n:
        raise InputError(f"wilson_interval: k = {k}, n = {n}; needs n >= 1 and 0 <= k <= n")
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) or not 0.0 < confidence < 1.0:
        raise InputError(f"wilson_interval: confidence = {confidence!r} is not within 0..1 (exclusive)")
    z = float(ndtri(0.5 + 0.5 * confidence))
    p = k / n
    # Newcombe (1998), method 3: the interval is the two roots of |p - P| = z sqrt(P (1 - P) / n)
    denom = 2.0 * (n + z * z)
    center = (2.0 * n * p + z * z) / denom
    delta = z / denom * math.sqrt(4.0 * n * p * (1.0 - p) + z * z)
    # at the ends one root is exactly 0 or 1; the formula would leave a rounding error there
    lo = 0.0 if k == 0 else center - delta
    hi = 1.0 if k == n else center + delta
    return lo, hi


@dataclass(frozen=True)
class FailureProbability(Record):
    """The share of cases failed, its 95 % Wilson interval, the cases failed and run."""

    p: float
    ci95: tuple[float, float]
    cases: int
    n: int


def p_fail(failed) -> FailureProbability:
    """The failure probability from a boolean array, one element per case."""
    failed = np.asarray(failed)
    if failed.dtype != bool or failed.ndim != 1 or failed.size == 0:
        raise InputError(f"p_fail needs a non-empty 1-D boolean array, one per case; got dtype {failed.dtype}, "
                         f"shape {failed.shape}")
    k, n = int(failed.sum()), int(failed.size)
    lo, hi = wilson_interval(k, n)
    return FailureProbability(p=k / n, ci95=(lo, hi), cases=k, n=n)


def _figure(values, figure: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size == 0:
        raise InputError(f"{figure}: needs a non-empty 1-D array of cases, got shape {v.shape}")
    if np.isnan(v).any():
        raise InputError(f"{figure}: {int(np.isnan(v).sum())} of {v.size} cases are NaN; a case's figure is a "
                         "number, or +inf where it never happened")
    return v


def quantiles(values, ps=PERCENTILES, figure: str = "values") -> dict[str, float]:
    """{"p1": ..., "p5": ..., "min": ..., "max": ...}: percentiles ps (0..100) of the cases'
    `values` (module notes: each is a case's value; inf allowed, never NaN out), keys
    f"p{p:g}". NaN in `values` is an InputError (a ValueError) naming `figure`."""
    v = _figure(values, figure)
    ps = tuple(ps)
    if not all(isinstance(p, (int, float)) and not isinstance(p, bool) and 0 <= p <= 100 for p in ps):
        raise InputError(f"{figure}: percentiles {ps!r} must be numbers within 0..100")
    at = np.percentile(v, ps, method="inverted_cdf") if ps else ()
    out = {f"p{p:g}": float(q) for p, q in zip(ps, at)}
    return out | {"min": float(v.min()), "max": float(v.max())}


@dataclass(frozen=True)
class Regression:
    """A linear regression of a figure on the inputs, each standardized (less its mean, over
    its standard deviation).

    coefficients  input name -> standardized coefficient: the figure's change, in its
                  standard deviations, per standard deviation of the input, the others
                  held; 0.0 for an input that does not vary over the cases
    r2            the share of the figure's variance the fit explains (0.0 for a figure
                  that does not vary: there is nothing to explain)
    cases         the cases fitted: those where the figure and every input are finite
    """

    coefficients: dict[str, float]
    r2: float
    cases: int


def regression_sensitivities(inputs: dict[str, np.ndarray], y, figure: str = "y") -> Regression:
    """The standardized least-squares regression of y on `inputs` (name -> (N,) array), over
    the cases where all are finite (`Regression`). Fewer such cases than the varying inputs
    plus two is an InputError: the fit would have no residual to judge it by."""
    y = np.asarray(y, dtype=float)
    if y.ndim != 1:
        raise InputError(f"{figure}: needs a 1-D array of cases, got shape {y.shape}")
    x = {}
    for name, a in inputs.items():
        a = np.asarray(a, dtype=float)
        if a.shape != y.shape:
            raise InputError(f"{figure}: input {name} has shape {a.shape}, the figure {y.shape}")
        x[name] = a
    keep = np.isfinite(y)
    for a in x.values():
        keep &= np.isfinite(a)
    y = y[keep]
    x = {name: a[keep] for name, a in x.items()}
    varying = [name for name, a in x.items() if a.size and np.ptp(a) > 0.0]
    if y.size < len(varying) + 2:
        raise InputError(f"{figure}: {y.size} cases with every value finite, too few to fit {len(varying)} "
                         "varying inputs (needs that many plus two)")
    coefficients = dict.fromkeys(x, 0.0)
    if np.ptp(y) == 0.0:
        return Regression(coefficients, 0.0, int(y.size))
    ys = (y - y.mean()) / y.std()
    # standardized, so every column is centred and the fit needs no intercept
    xs = np.column_stack([(x[n] - x[n].mean()) / x[n].std() for n in varying]) if varying \
        else np.zeros((y.size, 0))
    beta = np.linalg.lstsq(xs, ys, rcond=None)[0]
    residual = ys - xs @ beta
    coefficients |= {n: float(b) for n, b in zip(varying, beta)}
    # ys has unit variance: its sum of squares is the case count
    return Regression(coefficients, float(1.0 - residual @ residual / y.size), int(y.size))
