"""The statistics of a calibration: the value of a parameter x (e.g. rolling.mu_r) at which a simulated
quantity y (e.g. the angle of repose) reproduces a measured target T, with its 95 % interval from both the
run-to-run scatter of the simulations and the laboratory's own uncertainty of T; and where to run next.

The model (a local polynomial).  Near the target the response is smooth and monotone: y = f(x) + e,
e ~ N(0, sigma^2) the run-to-run scatter (the same at every x: one seed's pile differs from another's by
its packing, not by x).  f is a parabola where the runs can fix one (the angle of repose flattens as
mu_r grows, and a line through levels 0.1 apart misses the truth), else a straight line, fitted by least squares to the runs at the design levels nearest the
estimate (``local_runs``: within a bandwidth of it, at least one level on each side where the design has
one), so that the shape of the whole response far from the target plays no part.  Why not a global curve or a monotone
spline: two or three parameters are fixed by a handful of runs, the interval below has a form whose
coverage can be checked (``tests/test_calibration.py``), and a local fit needs no assumption about the
response away from the target.  In the centred basis u = x - c (c the mean of the x used),
y = beta_0 + beta_1 u (+ beta_2 u^2); s^2 = RSS / (n - p), M = (X^T X)^-1.

The target.  The laboratory reports T with a 95 % half-width U (0: exact), read as a normal error of
standard deviation sigma_T = U / 1.96, independent of the simulations.

The interval (Fieller 1954's argument, with the target's error added).  At the true x*, g(x*) = T - f^(x*)
is normal with mean 0 and variance V(x*) = sigma_T^2 + sigma^2 phi(u*)^T M phi(u*), phi(u) = (1, u, u^2).
With s^2 for sigma^2, g / sqrt(V^) is close to Student's t with the Welch-Satterthwaite degrees of freedom
nu = V^^2 / ((s^2 phi^T M phi)^2 / (n - p)) (nu -> infinity as the laboratory's part dominates, n - p when
it is absent).  The 95 % interval is the connected set {x : g(x)^2 <= q^2 V^(x)}, q = t_{0.975, nu},
around the estimate x^ (the root of f^(x) = T nearest the runs' centre).  For a line it is the quadratic
inequality of Fieller's theorem; here it is found on a fine grid over the runs' range widened by twice
its span on each side, its ends refined by linear interpolation.  A set that reaches the grid's edge is
unbounded: the runs do not identify x (the slope is not significant at this level): more runs, a wider
bracket, or another quantity.

Where to run next (``next_run``).  For each candidate (another seed at a level already run, a new level at
x^ or at either end of the current interval), the interval the fit would have with one more run there (the
same curve, scatter and target: only the design matrix changes) is computed; the candidate with the
narrowest wins, a level already run winning a tie.  This puts runs where they shrink the calibrated
value's interval most: first to fix the slope, then around the estimate.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .stats import t_quantile

Z95 = 1.959963984540054  # the normal 97.5 % quantile: a laboratory's 95 % half-width U is 1.96 sigma_T
GRID = 4001  # points of the grid on which the interval is found


@dataclasses.dataclass(frozen=True)
class CurveFit:
    """f(x) = sum_k beta_k (x - c)^k (degree 1 or 2) fitted to n runs: residual variance s2 with n - p
    degrees of freedom, M = (X^T X)^-1, the distinct x used (``levels``) and their range."""
    beta: tuple
    c: float
    s2: float
    n: int
    M: np.ndarray
    levels: tuple
    s2_dof: float | None = None  # the degrees of freedom of s2 where it is not the residuals' (``pure_error``)

    def value(self, x):
        u = np.asarray(x, dtype=float) - self.c
        return sum(b * u**k for k, b in enumerate(self.beta))

    def variance_factor(self, x):
        """phi(u)^T M phi(u): the fitted value's variance over sigma^2."""
        u = np.asarray(x, dtype=float) - self.c
        phi = np.stack([u**k for k in range(len(self.beta))], axis=-1)
        return np.einsum("...i,ij,...j->...", phi, self.M, phi)


@dataclasses.dataclass(frozen=True)
class Calibrated:
    """The calibrated x: estimate, 95 % interval (lo, hi; -inf / inf where unbounded), whether it is
    bounded, the degrees of freedom used and the half-width the laboratory's U alone would give
    (U / |f'(x^)|)."""
    x: float
    lo: float
    hi: float
    bounded: bool
    dof: float
    lab_floor: float

    @property
    def half_width(self) -> float:
        return 0.5 * (self.hi - self.lo) if self.bounded else math.inf


def _design(x, c, degree):
    u = np.asarray(x, dtype=float) - c
    return np.stack([u**k for k in range(degree + 1)], axis=1)


def fit_curve(x, y, degree: int = 1) -> CurveFit:
    """Least squares of degree 1 or 2 in u = x - c, c the mean of x; needs degree + 1 distinct x and
    degree + 2 runs."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    levels = tuple(sorted(set(x.tolist())))
    if len(x) < degree + 2 or len(levels) < degree + 1:
        raise ValueError(f"a curve of degree {degree} needs {degree + 2} runs at {degree + 1} or more distinct values")
    c = float(x.mean())
    X = _design(x, c, degree)
    M = np.linalg.inv(X.T @ X)
    beta = M @ (X.T @ y)
    res = y - X @ beta
    return CurveFit(tuple(float(b) for b in beta), c, float(res @ res) / (len(x) - degree - 1), len(x), M, levels)


def fit_line(x, y) -> CurveFit:
    return fit_curve(x, y, 1)


def _crossing(fit: CurveFit, target: float, xs: np.ndarray) -> float:
    """The root of f(x) = target on the grid xs nearest the runs' centre (nan where there is none)."""
    g = target - fit.value(xs)
    k = np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) <= 0)
    if not len(k):
        return math.nan
    roots = xs[k] + (xs[k + 1] - xs[k]) * g[k] / np.where(g[k] != g[k + 1], g[k] - g[k + 1], 1.0)
    return float(roots[np.argmin(np.abs(roots - fit.c))])


def calibrate(fit: CurveFit, target: float, u95: float = 0.0, level: float = 0.95) -> Calibrated:
    """The x at which the fitted curve reaches ``target`` (measured with 95 % half-width ``u95``), with its
    ``level`` interval (module docstring)."""
    sigma_t2 = (u95 / Z95) ** 2
    span = max(fit.levels) - min(fit.levels)
    xs = np.linspace(min(fit.levels) - 2 * span, max(fit.levels) + 2 * span, GRID)
    x_hat = _crossing(fit, target, xs)
    p = len(fit.beta)
    if not math.isfinite(x_hat):
        return Calibrated(math.nan, -math.inf, math.inf, False, math.nan, math.inf)
    slope = float(sum(k * b * (x_hat - fit.c) ** (k - 1) for k, b in enumerate(fit.beta) if k))
    floor = abs(u95 / slope) if slope else math.inf
    sim = fit.s2 * float(fit.variance_factor(x_hat))
    total = sigma_t2 + sim
    s2_dof = fit.s2_dof if fit.s2_dof is not None else fit.n - p
    dof = math.inf if sim == 0 else total**2 / (sim**2 / s2_dof)
    if total == 0:
        return Calibrated(x_hat, x_hat, x_hat, True, dof, floor)
    q = Z95 if dof > 1e7 else t_quantile(0.5 + level / 2.0, dof)
    h = (target - fit.value(xs)) ** 2 - q * q * (sigma_t2 + fit.s2 * fit.variance_factor(xs))  # <= 0 inside
    k0 = int(np.clip(np.searchsorted(xs, x_hat), 1, GRID - 1))
    k0 = k0 if h[k0] <= h[k0 - 1] else k0 - 1  # the grid point beside x^ that is inside (h(x^) < 0)
    if h[k0] > 0:
        return Calibrated(x_hat, x_hat, x_hat, True, dof, floor)  # narrower than the grid's step
    lo_k, hi_k = k0, k0
    while lo_k > 0 and h[lo_k - 1] <= 0:
        lo_k -= 1
    while hi_k < GRID - 1 and h[hi_k + 1] <= 0:
        hi_k += 1
    if lo_k == 0 or hi_k == GRID - 1:
        return Calibrated(x_hat, -math.inf if lo_k == 0 else float(xs[lo_k]), math.inf if hi_k == GRID - 1
                          else float(xs[hi_k]), False, dof, floor)

    def edge(inside, outside):
        return float(xs[inside] + (xs[outside] - xs[inside]) * h[inside] / (h[inside] - h[outside]))

    return Calibrated(x_hat, edge(lo_k, lo_k - 1), edge(hi_k, hi_k + 1), True, dof, floor)


def local_runs(x, x_hat: float, bandwidth: float | None) -> np.ndarray:
    """A mask of the runs within ``bandwidth`` of ``x_hat`` (None: all), widened where needed to the
    nearest level on each side of it and to three levels at least (where the design has them), so that
    the curve interpolates and can be fitted."""
    x = np.asarray(x, dtype=float)
    if bandwidth is None or not math.isfinite(x_hat):
        return np.ones(len(x), dtype=bool)
    levels = np.array(sorted(set(x.tolist())))
    chosen = set(levels[np.abs(levels - x_hat) <= bandwidth].tolist())
    below, above = levels[levels <= x_hat], levels[levels >= x_hat]
    if len(below) and not any(v <= x_hat for v in chosen):
        chosen.add(float(below.max()))
    if len(above) and not any(v >= x_hat for v in chosen):
        chosen.add(float(above.min()))
    for v in levels[np.argsort(np.abs(levels - x_hat), kind="stable")]:
        if len(chosen) >= 3:
            break
        chosen.add(float(v))
    return np.isin(x, sorted(chosen))


def pure_error(x, y) -> tuple[float, int]:
    """(s^2, degrees of freedom) of the run-to-run scatter from the seeds alone: the pooled variance of the
    runs about their own level's mean (levels with two runs or more).  It does not depend on any curve, so a
    curve that misses the response cannot pass its miss off as scatter, and it has every level's seeds
    behind it, not only the window's; (nan, 0) without replicates."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ss, dof = 0.0, 0
    for v in np.unique(x):
        g = y[x == v]
        if len(g) > 1:
            ss += float(((g - g.mean()) ** 2).sum())
            dof += len(g) - 1
    return (ss / dof, dof) if dof else (math.nan, 0)


def choose_fit(x, y) -> CurveFit:
    """The parabola where the runs can fix one (three or more levels, five or more runs), else the line.
    Always the parabola rather than a test of its curvature: with levels 0.1 apart such a test seldom
    finds the angle's curvature, and the line it then keeps misses the truth (measured in
    ``tests/test_calibration.py``); on a straight response the parabola costs width, not coverage."""
    if len(set(np.asarray(x, dtype=float).tolist())) >= 3 and len(x) >= 5:
        return fit_curve(x, y, 2)
    return fit_curve(x, y, 1)


def estimate(x, y, target: float, u95: float = 0.0, bandwidth: float | None = None, level: float = 0.95):
    """(CurveFit, Calibrated) of the runs (x, y): the curve (``choose_fit``) through all of them first, then
    through the runs within ``bandwidth`` of its estimate (``local_runs``; None: all runs), refitted until
    the set of levels no longer changes (at most a few rounds)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    fit = choose_fit(x, y)
    cal = calibrate(fit, target, u95, level)
    if bandwidth is None:
        return fit, cal
    for _ in range(5):
        mask = local_runs(x, cal.x, bandwidth)
        if mask.sum() < 3 or len(set(x[mask].tolist())) < 2 or tuple(sorted(set(x[mask].tolist()))) == fit.levels:
            break
        fit = choose_fit(x[mask], y[mask])
        cal = calibrate(fit, target, u95, level)
    return fit, cal


def predicted_half_width(fit: CurveFit, target: float, u95: float, x_new: float, level: float = 0.95) -> float:
    """The half-width of the interval after one more run at ``x_new``, the curve and its scatter as now."""
    phi = np.array([(x_new - fit.c) ** k for k in range(len(fit.beta))])
    XtX = np.linalg.inv(fit.M) + np.outer(phi, phi)
    levels = tuple(sorted(set(fit.levels) | {float(x_new)}))
    grown = dataclasses.replace(fit, n=fit.n + 1, M=np.linalg.inv(XtX), levels=levels)
    return calibrate(grown, target, u95, level).half_width


def candidates(fit: CurveFit, cal: Calibrated, lo: float, hi: float, resolution: float,
               bandwidth: float | None = None) -> list[float]:
    """Where the next run may go: the levels of the fit (first: they win a tie), then the estimate, the
    ends of its interval and the ends of the window (``bandwidth`` either side of the estimate; the
    bracket's ends without one), inside [lo, hi] and rounded to ``resolution``."""
    out = list(fit.levels)
    windowed = bandwidth is not None and math.isfinite(cal.x)
    reach = [cal.x - 0.9 * bandwidth, cal.x + 0.9 * bandwidth] if windowed else [lo, hi]
    for v in [cal.x, cal.lo, cal.hi, *reach]:
        if math.isfinite(v):
            v = round(round(min(max(v, lo), hi) / resolution) * resolution, 12)
            # a new level inside the window only: one outside it would not enter the fit
            if v not in out and lo <= v <= hi and (not windowed or abs(v - cal.x) <= bandwidth):
                out.append(v)
    return out


def next_run(fit: CurveFit, cal: Calibrated, target: float, u95: float, lo: float, hi: float,
             resolution: float | None = None, bandwidth: float | None = None) -> float:
    """The candidate (``candidates``) whose run shrinks the interval most (``predicted_half_width``); with
    no bounded interval yet, the end of the bracket farthest from the runs' centre (to fix the slope).
    New levels lie on a lattice of ``resolution`` (default a twentieth of the bracket), so that the runs
    gather as seeds at a few levels near the estimate rather than at ever new ones, whose nearest few
    would span too little to fix the curve."""
    resolution = resolution or (hi - lo) / 20.0
    best, best_w = None, math.inf
    options = candidates(fit, cal, lo, hi, resolution, bandwidth)
    for v in options:
        w = predicted_half_width(fit, target, u95, v)
        if best is None or w < best_w - 1e-15:
            best, best_w = v, w
    if not math.isfinite(best_w):  # the farthest option from the runs' centre: the most leverage
        best = max(options, key=lambda v: abs(v - fit.c))
    return best


def next_runs(fit: CurveFit, cal: Calibrated, target: float, u95: float, lo: float, hi: float, k: int,
              resolution: float | None = None, bandwidth: float | None = None) -> list[float]:
    """``k`` runs to make at once (one per free worker): ``next_run``, then again with the design grown by
    the runs chosen so far (their results unknown: the curve and its scatter as now, only the design
    matrix grows), so that the batch spreads where one run after another would go."""
    out = []
    for _ in range(k):
        v = next_run(fit, cal, target, u95, lo, hi, resolution, bandwidth)
        out.append(v)
        phi = np.array([(v - fit.c) ** j for j in range(len(fit.beta))])
        fit = dataclasses.replace(fit, n=fit.n + 1, M=np.linalg.inv(np.linalg.inv(fit.M) + np.outer(phi, phi)),
                                  levels=tuple(sorted(set(fit.levels) | {float(v)})))
        cal = calibrate(fit, target, u95)
    return out
