"""Replicate statistics: the mean of K realisations with its 95 % confidence half-width (Student t), and
the line through points with the confidence interval of its slope.

For n values with mean m and sample standard deviation s (n - 1 in the denominator) the 95 % confidence
interval of the mean is m +- t_{0.975, n-1} s / sqrt(n) (Student 1908; any statistics text, e.g.
Montgomery & Runger, Applied Statistics and Probability for Engineers, sec. 8.2).  The t quantile is
computed here from the regularised incomplete beta function (the CDF of Student's t, Abramowitz &
Stegun 26.7.1 and 26.5.27) by Newton's method, so no statistics library is needed.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np


def to_float(v) -> float:
    """A table cell as a number: the float it holds, nan for an empty, missing or non-numeric one."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _betacf(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (modified Lentz; Numerical Recipes 6.4)."""
    tiny, eps = 1e-300, 1e-15
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c if abs(1.0 + aa / c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c if abs(1.0 + aa / c) > tiny else tiny
        de = d * c
        h *= de
        if abs(de - 1.0) < eps:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """The regularised incomplete beta function I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbeta = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
    front = math.exp(lbeta + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _betacf(a, b, x) / a
    return 1.0 - front * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, df: float) -> float:
    """P(T <= t) for Student's t with ``df`` degrees of freedom: the tail 0.5 I_x(df/2, 1/2), x = df / (df +
    t^2); near the centre (t^2 < df) as 0.5 - 0.5 I_y(1/2, df/2) with y = t^2 / (df + t^2) = 1 - x, which
    keeps the digits that 1 - x would lose when x is within rounding of 1."""
    t2 = t * t
    if t2 < df:
        tail = 0.5 - 0.5 * betainc(0.5, 0.5 * df, t2 / (df + t2))
    else:
        tail = 0.5 * betainc(0.5 * df, 0.5, df / (df + t2))
    return 1.0 - tail if t > 0 else tail


def t_pdf(t: float, df: float) -> float:
    """Student's t density: Gamma((df+1)/2) / (sqrt(df pi) Gamma(df/2)) (1 + t^2/df)^(-(df+1)/2)."""
    return math.exp(math.lgamma(0.5 * (df + 1.0)) - math.lgamma(0.5 * df) - 0.5 * math.log(df * math.pi)
                    - 0.5 * (df + 1.0) * math.log1p(t * t / df))


def t_quantile(p: float, df: float) -> float:
    """The p-quantile of Student's t with ``df`` > 0 degrees of freedom: Newton's method on ``t_cdf`` from
    the Cornish-Fisher expansion about the normal quantile (Abramowitz & Stegun 26.7.5), kept inside the
    bracket of the values tried (a step that leaves it bisects), to a relative 1e-13.  A sequential
    calibration asks for thousands of quantiles at fractional degrees of freedom: this takes a handful
    of CDF evaluations where bisection took some forty."""
    if not 0.0 < p < 1.0 or not df > 0:
        raise ValueError(f"t_quantile(p={p}, df={df}): 0 < p < 1 and df > 0")
    if p < 0.5:
        return -t_quantile(1.0 - p, df)
    if p == 0.5:
        return 0.0
    z = NormalDist().inv_cdf(p)
    t = z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)
    lo, hi = 0.0, math.inf
    for _ in range(200):
        f = t_cdf(t, df) - p
        if f < 0:
            lo = t
        else:
            hi = t
        nxt = t - f / max(t_pdf(t, df), 1e-300)
        if not lo < nxt < hi:  # out of the bracket: bisect it (or double while it has no upper end)
            nxt = 2.0 * t if math.isinf(hi) else 0.5 * (lo + hi)
        if abs(nxt - t) <= 1e-13 * max(1.0, abs(t)):
            return nxt
        t = nxt
    return t


def mean_ci(values, level: float = 0.95) -> tuple[float, float, float, int]:
    """(mean, sample standard deviation, confidence half-width, n) of the finite values; with fewer than
    two values the deviation and the half-width are nan."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(float(x))], dtype=float)
    n = len(v)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    m = float(v.mean())
    if n < 2:
        return m, math.nan, math.nan, n
    s = float(v.std(ddof=1))
    return m, s, t_quantile(0.5 + level / 2.0, n - 1) * s / math.sqrt(n), n


def slope_ci(x, y, level: float = 0.95) -> tuple[float, float, float]:
    """Least-squares line y = a + b x through the points: (b, its confidence half-width, a); the
    half-width is t_{(1+level)/2, n-2} times the standard error of b (nan with fewer than three points)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n < 2 or np.ptp(x) == 0:
        return math.nan, math.nan, math.nan
    xm = x.mean()
    sxx = float(((x - xm) ** 2).sum())
    b = float(((x - xm) * (y - y.mean())).sum() / sxx)
    a = float(y.mean() - b * xm)
    if n < 3:
        return b, math.nan, a
    res = y - (a + b * x)
    se = math.sqrt(float((res**2).sum()) / (n - 2) / sxx)
    return b, t_quantile(0.5 + level / 2.0, n - 2) * se, a


def ols(X, y, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, int]:
    """Least squares y = X beta (X with a column of ones for an intercept): (beta, the confidence
    half-widths of its entries, the residual degrees of freedom n - p); half-widths nan when n <= p.
    Each half-width is t_{(1+level)/2, n-p} sqrt(s^2 (X^T X)^-1_jj), s^2 the residual variance."""
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    n, p = X.shape
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    dof = n - p
    if dof <= 0:
        return beta, np.full(p, math.nan), dof
    res = y - X @ beta
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.inv(X.T @ X)
    return beta, t_quantile(0.5 + level / 2.0, dof) * np.sqrt(np.diag(cov)), dof
