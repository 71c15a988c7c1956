"""Two parameters from two measurements: the joint 95 % region of (x1, x2) (e.g. contact.mu and
rolling.mu_r) in which two simulated quantities (e.g. the angle of repose and the pile's 2H/D angle)
reproduce two measured targets T1 +- U1, T2 +- U2; and whether the pair is identifiable from them.

The model.  Each quantity is a polynomial surface in the scaled u = ((x1 - c1) / h1, (x2 - c2) / h2) (c the
design's centre, h the half-spans of its box), y_q = phi(u)^T b_q + e_q, fitted by least squares to the same
runs: the quadratic phi = (1, u1, u2, u1^2, u1 u2, u2^2) on a design of at least six distinct points
(``tests/test_calibration_joint.py`` uses 3 x 3), and the full cubic (phi and u1^3, u1^2 u2, u1 u2^2, u2^3)
once the design carries it (``cubic_supported``: four or more levels of each key, ten or more distinct
points, a well-conditioned design matrix and six or more residual degrees of freedom).  A response that
saturates (the pile's angle in mu) bends between three levels in a way no quadratic through them follows:
the cubic follows it where the design has looked.

The scatter.  The two errors of one run are correlated: Sigma (2 x 2).  Where design points are repeated
(the start grid runs each twice) Sigma is their pure error, the scatter of runs at one point about their
mean, with nu = n - m degrees of freedom (m distinct points), and what the surface leaves unexplained
beyond it is its lack of fit (Draper & Smith, Applied Regression Analysis, 3rd ed., sec. 2.1): SS_lof =
SS_res - SS_pe with m - p degrees of freedom, E SS_lof = (m - p) sigma^2 + sum_i n_i b_i^2 (b_i the
surface's bias at point i).  Its excess over the pure error, Delta_q = max(0, SS_lof,q - (m - p) Sigma_qq) / n,
is the mean squared bias per run at the design's points (the model discrepancy of Kennedy & O'Hagan 2001,
J. R. Stat. Soc. B 63, 425; the discrepancy variance of history matching, Vernon, Goldstein & Bower 2010,
Bayesian Analysis 5, 619).  Without repeats, Sigma is the residuals' (nu = n - p) and Delta = 0: the
residuals then hold the lack of fit themselves.

A mean over the design says little where the answer is: on a response whose parts are separable (1/x in mu,
linear in mu_r) a 3 x 3 grid sees an exact quadratic, and the one run between its levels that shows the bias
is averaged with every other.  So the discrepancy is also measured where it matters, by holding each design
point out (cross-validation, Stone 1974, J. R. Stat. Soc. B 36, 111): e_i = ybar_i - f^_(-i)(x_i), the surface
refitted without point i's n_i runs, has E e_i^2 = Sigma_qq (1 / n_i + phi_i^T M_(-i) phi_i) + b_i^2; its excess
h_i = e_i^2 - Sigma_qq (1 / n_i + phi_i^T M_(-i) phi_i) estimates b_i^2 where the surface has not seen the point.
Delta_q(x) = max(0, sum_i w_i(x) h_i,q / sum_i w_i(x)), with Gaussian weights w_i = exp(-|x - x_i|^2 / (2
LOCAL_SCALE^2)) in the box scaled to a unit square (averaged before it is floored, so that noise alone does
not inflate it), and the region takes max(Delta_q(x), Delta_q) at each x.  A point whose removal leaves the
surface undetermined has no h_i.  On a quadratic truth with noise the region's coverage stays that of the
mean discrepancy (``tests/test_calibration_joint.py``); on deterministic curved responses it holds the truth
where the mean alone did not.

The region (the two-dimensional form of ``calibration.py``'s Fieller argument; history matching's
non-implausible set).  At the true x, D(x) = T - f^(x) has mean 0 (up to the discrepancy) and covariance
V(x) = diag(U / 1.96)^2 + phi^T M phi Sigma + diag(Delta(x)) (M = (X^T X)^-1); the statistic Q(x) = D^T V^-1 D is
then Hotelling-like: with Sigma estimated, Q <= (2 nu / (nu - 1)) F_(0.95)(2, nu - 1) (exact without the
targets' errors and the discrepancy; conservative as they dominate, where Q tends to chi^2_2, whose
quantile is smaller).  The region is {x : Q(x) <= q} on a grid over the design's box widened by a tenth of
its span on each side (``WIDEN``: the surfaces are fitted inside the box, and far outside it a
polynomial's curvature invents patches); its projections on the two axes are simultaneous 95 % intervals
of each parameter.  Delta measures the bias where the design has runs; ``probe`` is where the design has
none inside the region, so that the sequential design (``rollsim/studies/calibrate_joint.py``) puts runs
where the answer is claimed and the lack of fit there is measured, not assumed away.

Identifiable means the region is one patch inside the widened box, not reaching its edge: two measurements that
depend on the parameters in different proportions pin both.  Where they move together (the gradients
of the two surfaces nearly parallel) the region is a ridge reaching the box's edge: the measurements
fix one combination of the parameters, not each (``identifiable`` is False and the region says along
which line).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

Z95 = 1.959963984540054
GRID = 241  # points per axis of the region's grid
WIDEN = 0.1  # the grid covers the design's box widened by this fraction of its span on each side: beyond
# it the surfaces extrapolate, and their curvature there makes patches that are not the data's
CUBIC_DOF = 6  # residual degrees of freedom the cubic must leave, as the quadratic on the 3 x 3 start grid
# with two seeds leaves 12: fewer and Sigma, with it the region's threshold, rests on too few runs
CUBIC_SPARE = 3  # distinct design points beyond the cubic's ten: with fewer it interpolates them, and a held-out
# point cannot show how far it swings between them
CUBIC_COND = 1e4  # the scaled cubic design's largest condition number: above it a term is set by one run
PROBE_GAP = 0.125  # a region point this far (the box scaled to a unit square) from every run is unlooked at
LOCAL_SCALE = 0.2  # the length (the box scaled to a unit square) over which a design point's held-out error
# speaks for the surface's bias: a fifth of the box, under the start grid's spacing of a half


def f_quantile_2(p: float, m: float) -> float:
    """The p-quantile of F(2, m): its CDF is 1 - (1 + 2 x / m)^(-m / 2) (closed form for 2 numerator
    degrees of freedom)."""
    return 0.5 * m * ((1.0 - p) ** (-2.0 / m) - 1.0)


def _phi(u1, u2, degree: int = 2):
    u1 = np.asarray(u1, dtype=float)
    u2 = np.asarray(u2, dtype=float)
    terms = [np.ones_like(u1), u1, u2, u1 * u1, u1 * u2, u2 * u2]
    if degree == 3:
        terms += [u1 ** 3, u1 * u1 * u2, u1 * u2 * u2, u2 ** 3]
    return np.stack(terms, axis=-1)


@dataclasses.dataclass(frozen=True)
class SurfaceFit:
    """Both surfaces: coefficients B (p x 2) of the polynomial of ``degree`` in u = (x - c) / h, M =
    (X^T X)^-1, the scatter Sigma (2 x 2) with nu degrees of freedom (pure error where points repeat), the
    discrepancy variances Delta (2,), the design's box and its distinct points."""
    B: np.ndarray
    c: tuple
    M: np.ndarray
    sigma: np.ndarray
    nu: int
    box: tuple
    degree: int = 2
    h: tuple = (1.0, 1.0)
    delta: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    points: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
    held_out: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))  # (m, 2): e^2 - s^2

    def discrepancy(self, x1, x2) -> np.ndarray:
        """The surfaces' discrepancy variance at (x1, x2) (shape (..., 2)): the held-out squared errors of the
        design points less their scatter, averaged with Gaussian weights of LOCAL_SCALE (the box scaled to a
        unit square) and then floored at zero (module docstring)."""
        x1, x2 = np.asarray(x1, dtype=float), np.asarray(x2, dtype=float)
        h = self._held()
        if h is None:
            return np.zeros(x1.shape + (2,))
        w = self._weights(x1, 0) * self._weights(x2, 1)
        return np.maximum(0.0, (w @ h) / np.maximum(w.sum(axis=-1), 1e-300)[..., None])

    def discrepancy_grid(self, g1, g2) -> np.ndarray:
        """``discrepancy`` on the grid g1 x g2, shape (len(g2), len(g1), 2): the Gaussian weights factor into
        one per axis, so the sums are matrix products."""
        h = self._held()
        if h is None:
            return np.zeros((len(g2), len(g1), 2))
        w1, w2 = self._weights(np.asarray(g1, dtype=float), 0), self._weights(np.asarray(g2, dtype=float), 1)
        norm = w2 @ w1.T  # (G2, G1)
        num = np.stack([(w2 * h[:, q]) @ w1.T for q in range(2)], axis=-1)
        return np.maximum(0.0, num / np.maximum(norm, 1e-300)[..., None])

    def _held(self):
        """The held-out excesses of the points that have one, or None."""
        ok = np.all(np.isfinite(self.held_out), axis=1)
        return self.held_out[ok] if ok.any() else None

    def _weights(self, v, axis: int):
        """The Gaussian weight along key ``axis`` of each point with a held-out excess, at the values v
        (shape v.shape + (points,)), the box scaled to a unit square."""
        ok = np.all(np.isfinite(self.held_out), axis=1)
        lo, hi = self.box[2 * axis], self.box[2 * axis + 1]
        s = max(hi - lo, 1e-300)
        return np.exp(-0.5 * (((v - lo) / s)[..., None] - (self.points[ok, axis] - lo) / s) ** 2 / LOCAL_SCALE ** 2)

    def basis(self, x1, x2) -> np.ndarray:
        return _phi((np.asarray(x1) - self.c[0]) / self.h[0], (np.asarray(x2) - self.c[1]) / self.h[1], self.degree)

    def value(self, x1, x2) -> np.ndarray:
        return self.basis(x1, x2) @ self.B


def _levels(v) -> int:
    return len(np.unique(np.round(np.asarray(v, dtype=float), 9)))


def cubic_supported(x1, x2) -> bool:
    """Whether a design carries the full cubic (the module docstring): four or more levels of each key, ten
    + CUBIC_SPARE or more distinct points, CUBIC_DOF residual degrees of freedom, a condition number under CUBIC_COND."""
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    if _levels(x1) < 4 or _levels(x2) < 4 or len(x1) - 10 < CUBIC_DOF:
        return False
    if len({(round(a, 9), round(b, 9)) for a, b in zip(x1, x2)}) < 10 + CUBIC_SPARE:
        return False
    h1 = max(0.5 * (x1.max() - x1.min()), 1e-300)
    h2 = max(0.5 * (x2.max() - x2.min()), 1e-300)
    X = _phi((x1 - x1.mean()) / h1, (x2 - x2.mean()) / h2, 3)
    return bool(np.linalg.cond(X) < CUBIC_COND)


def fit_surfaces(x1, x2, y, degree: int | None = None) -> SurfaceFit:
    """Least squares of both quantities (y: n x 2) on the polynomial surface (``degree`` 2 or 3; None: the
    cubic where ``cubic_supported``), the pure error and the lack of fit (module docstring); the quadratic
    needs six distinct points and more than seven runs."""
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    y = np.asarray(y, dtype=float)
    keys = [(round(a, 9), round(b, 9)) for a, b in zip(x1, x2)]
    distinct = sorted(set(keys))
    if len(distinct) < 6 or len(x1) < 8:
        raise ValueError("a quadratic surface needs six distinct design points and at least eight runs")
    if degree is None:
        degree = 3 if cubic_supported(x1, x2) else 2
    c = (float(x1.mean()), float(x2.mean()))
    h = (max(0.5 * float(x1.max() - x1.min()), 1e-300), max(0.5 * float(x2.max() - x2.min()), 1e-300))
    X = _phi((x1 - c[0]) / h[0], (x2 - c[1]) / h[1], degree)
    p = X.shape[1]
    M = np.linalg.inv(X.T @ X)
    B = M @ X.T @ y
    res = y - X @ B
    n, m = len(x1), len(distinct)
    at_point = [np.array([kk == k for kk in keys]) for k in distinct]  # each distinct point's runs
    pe = np.zeros((2, 2))
    for at in at_point:
        d = y[at] - y[at].mean(axis=0)
        pe += d.T @ d
    delta = np.zeros(2)
    if n - m >= 3:  # repeats enough to tell the scatter from the surface's bias
        nu = n - m
        sigma = pe / nu
        lof = np.diag(res.T @ res) - np.diag(pe)
        delta = np.maximum(0.0, lof - (m - p) * np.diag(sigma)) / n
    else:
        nu = n - p
        sigma = res.T @ res / nu
    held = np.full((m, 2), np.nan)
    for a, at in enumerate(at_point):
        Xr = X[~at]
        if np.linalg.matrix_rank(Xr) < p:  # without this point the surface is not determined: no word on it
            continue
        Mr = np.linalg.inv(Xr.T @ Xr)
        phi = X[at][0]
        e = y[at].mean(axis=0) - phi @ (Mr @ Xr.T @ y[~at])
        held[a] = e * e - np.diag(sigma) * (1.0 / at.sum() + phi @ Mr @ phi)
    return SurfaceFit(B, c, M, sigma, nu, (float(x1.min()), float(x1.max()), float(x2.min()), float(x2.max())),
                      degree, h, delta, np.array(distinct, dtype=float), held)


@dataclasses.dataclass(frozen=True)
class Region:
    """The joint 95 % region on a grid: its mask over (g1, g2), the estimate (the grid point of least Q),
    each parameter's simultaneous interval (the region's projection; None where it reaches the grid's
    edge) and whether the pair is identifiable (one bounded patch)."""
    g1: np.ndarray
    g2: np.ndarray
    inside: np.ndarray  # (len(g2), len(g1)) bool
    q: np.ndarray  # the statistic on the grid
    threshold: float
    estimate: tuple
    interval1: tuple | None
    interval2: tuple | None
    identifiable: bool


_BASIS_CACHE: dict = {}


def _statistic(fit: SurfaceFit, targets, u95, level: float):
    """The region's grid g1, g2, its statistic Q on it and the threshold (module docstring)."""
    lo1, hi1, lo2, hi2 = fit.box
    s1, s2 = hi1 - lo1, hi2 - lo2
    g1 = np.linspace(lo1 - WIDEN * s1, hi1 + WIDEN * s1, GRID)
    g2 = np.linspace(lo2 - WIDEN * s2, hi2 + WIDEN * s2, GRID)
    key = (fit.box, fit.c, fit.h, fit.degree, GRID)
    if key not in _BASIS_CACHE:  # the sequential design asks for one box's grid once per candidate run
        _BASIS_CACHE.clear()
        _BASIS_CACHE[key] = fit.basis(*np.meshgrid(g1, g2))  # (G2, G1, p)
    P = _BASIS_CACHE[key]
    D = np.asarray(targets, dtype=float) - P @ fit.B  # (G2, G1, 2)
    lev = np.einsum("...i,ij,...j->...", P, fit.M, P)
    dis = np.maximum(fit.discrepancy_grid(g1, g2), np.asarray(fit.delta, dtype=float))  # (G2, G1, 2)
    lab = (np.asarray(u95, dtype=float) / Z95) ** 2
    v11 = lev * fit.sigma[0, 0] + lab[0] + dis[..., 0]
    v22 = lev * fit.sigma[1, 1] + lab[1] + dis[..., 1]
    v12 = lev * fit.sigma[0, 1]
    d1, d2 = D[..., 0], D[..., 1]
    q = (d1 * d1 * v22 - 2.0 * d1 * d2 * v12 + d2 * d2 * v11) / (v11 * v22 - v12 * v12)  # D^T V^-1 D
    nu = fit.nu
    thr = 2.0 * nu / (nu - 1) * f_quantile_2(level, nu - 1) if nu > 1 else math.inf
    return g1, g2, q, thr


def area(fit: SurfaceFit, targets, u95, level: float = 0.95) -> float:
    """The fraction of the region's grid inside the region (what the sequential design shrinks)."""
    _, _, q, thr = _statistic(fit, targets, u95, level)
    return float((q <= thr).mean())


def region(fit: SurfaceFit, targets, u95, level: float = 0.95) -> Region:
    """The joint ``level`` region of the module docstring for targets (T1, T2) with 95 % half-widths u95."""
    g1, g2, q, thr = _statistic(fit, targets, u95, level)
    inside = q <= thr
    k = np.unravel_index(np.argmin(q), q.shape)
    est = (float(g1[k[1]]), float(g2[k[0]]))
    cols, rows = np.flatnonzero(inside.any(axis=0)), np.flatnonzero(inside.any(axis=1))

    def span(idx, g):
        if not len(idx) or idx[0] == 0 or idx[-1] == len(g) - 1:
            return None
        return float(g[idx[0]]), float(g[idx[-1]])

    i1, i2 = span(cols, g1), span(rows, g2)
    one_patch = _patches(inside) == 1
    return Region(g1, g2, inside, q, thr, est, i1, i2, bool(one_patch and i1 is not None and i2 is not None))


def probe(fit: SurfaceFit, reg: Region) -> tuple[tuple | None, float]:
    """The region's point inside the design's box farthest from every design point, and that distance (the
    box scaled to a unit square): where the design has not looked at the surfaces the region rests on; (None,
    0) for an empty region."""
    lo1, hi1, lo2, hi2 = fit.box
    s1, s2 = hi1 - lo1, hi2 - lo2
    X1, X2 = np.meshgrid(reg.g1, reg.g2)
    inbox = reg.inside & (X1 >= lo1) & (X1 <= hi1) & (X2 >= lo2) & (X2 <= hi2)
    if not (inbox.any() and len(fit.points) and s1 > 0 and s2 > 0):
        return None, 0.0
    a, b = (X1[inbox] - lo1) / s1, (X2[inbox] - lo2) / s2
    pa, pb = (fit.points[:, 0] - lo1) / s1, (fit.points[:, 1] - lo2) / s2
    dist = np.sqrt(((a[:, None] - pa[None]) ** 2 + (b[:, None] - pb[None]) ** 2).min(axis=1))
    j = int(np.argmax(dist))
    return (float(X1[inbox][j]), float(X2[inbox][j])), float(dist[j])
def _patches(mask: np.ndarray) -> int:
    """Connected patches of a boolean grid (4-neighbours)."""
    seen = np.zeros_like(mask, dtype=bool)
    n = 0
    for start in zip(*np.nonzero(mask)):
        if seen[start]:
            continue
        n += 1
        stack = [start]
        seen[start] = True
        while stack:
            a, b = stack.pop()
            for da, db in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                p = (a + da, b + db)
                if 0 <= p[0] < mask.shape[0] and 0 <= p[1] < mask.shape[1] and mask[p] and not seen[p]:
                    seen[p] = True
                    stack.append(p)
    return n

