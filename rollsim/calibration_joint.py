"""Two parameters from two measurements: the joint 95 % region of (x1, x2) (e.g. contact.mu and
rolling.mu_r) in which two simulated quantities (e.g. the angle of repose and the pile's 2H/D angle)
reproduce two measured targets T1 +- U1, T2 +- U2; and whether the pair is identifiable from them.

The model.  Each quantity is a quadratic surface in the centred u = (x1 - c1, x2 - c2),
y_q = phi(u)^T b_q + e_q, phi = (1, u1, u2, u1^2, u1 u2, u2^2), fitted by least squares to the same runs
(a design of at least six distinct points: ``tests/test_calibration_joint.py`` uses 3 x 3), with the two
errors of one run correlated: Sigma (2 x 2) is estimated from the residuals with nu = n - 6 degrees of
freedom.  The targets' errors are independent normals of standard deviations U_q / 1.96.

The region (the two-dimensional form of ``calibration.py``'s Fieller argument).  At the true x, D(x) =
T - f^(x) has mean 0 and covariance V(x) = diag(U / 1.96)^2 + phi^T M phi Sigma (M = (X^T X)^-1); the
statistic Q(x) = D^T V^-1 D is then Hotelling-like: with Sigma estimated, Q <= (2 nu / (nu - 1))
F_(0.95)(2, nu - 1) (exact without the targets' errors; conservative as they dominate, where Q tends to
chi^2_2, whose quantile is smaller).  The region is {x : Q(x) <= q} on a grid over the design's box
widened by a tenth of its span on each side (``WIDEN``: the surfaces are fitted inside the box, and far
outside it a quadratic's curvature invents patches); its projections on the two axes are simultaneous
95 % intervals of each parameter.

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
# it the quadratic surfaces extrapolate, and their curvature there makes patches that are not the data's


def f_quantile_2(p: float, m: float) -> float:
    """The p-quantile of F(2, m): its CDF is 1 - (1 + 2 x / m)^(-m / 2) (closed form for 2 numerator
    degrees of freedom)."""
    return 0.5 * m * ((1.0 - p) ** (-2.0 / m) - 1.0)


def _phi(u1, u2):
    u1 = np.asarray(u1, dtype=float)
    u2 = np.asarray(u2, dtype=float)
    return np.stack([np.ones_like(u1), u1, u2, u1 * u1, u1 * u2, u2 * u2], axis=-1)


@dataclasses.dataclass(frozen=True)
class SurfaceFit:
    """Both quadratic surfaces: coefficients B (6 x 2), centre c, M = (X^T X)^-1, residual covariance
    Sigma (2 x 2) with nu degrees of freedom, the design's box."""
    B: np.ndarray
    c: tuple
    M: np.ndarray
    sigma: np.ndarray
    nu: int
    box: tuple

    def value(self, x1, x2) -> np.ndarray:
        return _phi(np.asarray(x1) - self.c[0], np.asarray(x2) - self.c[1]) @ self.B


def fit_surfaces(x1, x2, y) -> SurfaceFit:
    """Least squares of both quantities (y: n x 2) on the quadratic surface; needs six distinct points and
    more than seven runs."""
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    y = np.asarray(y, dtype=float)
    if len({(a, b) for a, b in zip(x1, x2)}) < 6 or len(x1) < 8:
        raise ValueError("a quadratic surface needs six distinct design points and at least eight runs")
    c = (float(x1.mean()), float(x2.mean()))
    X = _phi(x1 - c[0], x2 - c[1])
    M = np.linalg.inv(X.T @ X)
    B = M @ X.T @ y
    res = y - X @ B
    nu = len(x1) - 6
    return SurfaceFit(B, c, M, res.T @ res / nu, nu, (float(x1.min()), float(x1.max()), float(x2.min()), float(x2.max())))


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


def region(fit: SurfaceFit, targets, u95, level: float = 0.95) -> Region:
    """The joint ``level`` region of the module docstring for targets (T1, T2) with 95 % half-widths u95."""
    lo1, hi1, lo2, hi2 = fit.box
    s1, s2 = hi1 - lo1, hi2 - lo2
    g1 = np.linspace(lo1 - WIDEN * s1, hi1 + WIDEN * s1, GRID)
    g2 = np.linspace(lo2 - WIDEN * s2, hi2 + WIDEN * s2, GRID)
    X1, X2 = np.meshgrid(g1, g2)
    P = _phi(X1 - fit.c[0], X2 - fit.c[1])  # (G2, G1, 6)
    D = np.asarray(targets, dtype=float) - P @ fit.B  # (G2, G1, 2)
    lev = np.einsum("...i,ij,...j->...", P, fit.M, P)
    lab = np.diag((np.asarray(u95, dtype=float) / Z95) ** 2)
    V = lab + lev[..., None, None] * fit.sigma  # (G2, G1, 2, 2)
    q = np.einsum("...i,...ij,...j->...", D, np.linalg.inv(V), D)
    nu = fit.nu
    thr = 2.0 * nu / (nu - 1) * f_quantile_2(level, nu - 1) if nu > 1 else math.inf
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
