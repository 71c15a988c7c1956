"""The angle of repose of a pile of spheres, by three methods side by side.

**Primary: sector fits of the free surface.**  The free surface is the pile's height map, what a laser
scan of the heap measures: on a square grid of spacing ``cell`` (default a quarter of the mean
diameter) the height of a grid point is the highest sphere surface above it,
h(x, y) = max_i (z_i + sqrt(r_i^2 - |(x, y) - (x_i, y_i)|^2)), minus the base level z0.  The grid
points are split into ``sectors`` equal sectors around the pile axis (default 8); in each, the line
h = a + b rho is fitted by least squares to every grid point whose radius rho lies in the sector's
slope window, and the sector's angle is atan(-b).  **The angle of repose is the mean of the sector
angles and its scatter their standard deviation**, so the two numbers a summary shows are consistent by
construction, and every sector is measured the same way.

Why a height map and not the highest particle per radial bin: a maximum over a bin grows with the
number of particles in it, which grows with the bin's area (so with rho) and with the sector's width,
so binned maxima tilt the fitted line and give the full circle a larger angle than its quadrants.  A
grid point sees only the spheres above it, whatever the bin, and every grid point weighs the same area.

In a sector the line is fitted to its profile: per radial bin of half a mean diameter, the 80th
percentile of the heights of its grid points (``profile``).  A percentile, unlike a maximum, does not grow
with the number of points a bin holds, and an upper one follows the tops of the surface particles rather
than the holes between them (where a deeper particle, or the base, shows).  The slope window excludes the
rounded apex and the toe: from the last bin whose profile is still above ``hi`` H to the first bin beyond
it below ``lo`` H (defaults 80 % and 20 %; H is the highest particle top above the base): chosen along rho,
the regressor, so that the fit is not biased by selecting on the fitted heights.  A profile with no such
window, or a heap lower than two diameters (spread into a layer), is fitted whole: an angle near 0.  The base radius is where
each sector's line meets the base (mean over the sectors).

**Height and base diameter** (tan alpha = 2 H / D, as in ISO 4324 poured-cone tests): H as above, D twice
the footprint radius, the mean over the sectors of the radius where the profile falls to a quarter of a
mean diameter above the base (the heap's toe, not the single particles that rolled out along the base).
The rounded apex and the spread toe of a real pile read below the slope angle; on a sharp synthetic cone
the toe criterion reads above it (``docs/angle-estimator.md``).

**The top** (``top_radius``): where each sector's line reaches the pile's height H, rho_top = (a - H) / (-b),
the mean over the sectors: the radius of a truncated cone's flat top (a plateau at H from rho = 0 to
rho_top, then the flank), and a rounded apex's few diameters on a full cone.  A pile whose top radius
exceeds ``TRUNCATED`` (a quarter) of its base radius is flagged ``truncated_cone``: its height and 2H/D
then read a plateau, not an apex (a lifted column whose core did not collapse).  On synthetic cones cut
flat at a fraction c of their height the top radius reads (1 - c) R_b, and on the whole cone a rounded
apex's fraction of R_b (``tests/test_pile.py``); docs/protocols.md gives what the protocols' piles read.

**Side-view silhouette**: the outline a camera sees looking horizontally along ``views`` directions
(default 4, 45 degrees apart): for image coordinate s across the view, the outline height is the highest
sphere surface in that vertical plane's line of sight, S(s) = max_i (z_i + sqrt(r_i^2 - (s - s_i)^2)).
Each flank of each view is fitted like a sector (window on s by the same 80 % / 20 % rule), and the
silhouette angle is the mean of the 2 x ``views`` flank angles with their standard deviation.  An
outline is the envelope of the whole pile's depth, so it reads the most protruding particles: steeper
than the mean surface on a rough pile.

Validation on synthetic piles of known angle (``rollsim/studies/synthetic_pile.py``):
``python bench/angle_estimator.py`` writes ``docs/angle-estimator.md``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

SECTORS = 8
VIEWS = 4
WINDOW = (0.2, 0.8)
QUANTILE = 0.8  # of the heights in a profile bin
BIN = 0.5  # profile bins, in mean diameters
MIN_LAYERS = 2.0  # a heap lower than this many diameters is a layer: no slope window
TRUNCATED = 0.25  # a top radius above this fraction of the base radius: a truncated cone


@dataclasses.dataclass
class Repose:
    angle_deg: float  # mean of the sector angles (nan where no slope was found)
    sector_angles_deg: list
    sector_std_deg: float
    fit_residual: float  # RMS of the height map about the sector lines in their windows [m]
    height: float  # [m] apex above the base level
    base_radius: float  # [m] where the sector lines meet the base (mean)
    height_diameter_angle_deg: float  # atan(2 H / D)
    footprint_radius: float  # [m] D / 2
    silhouette_angle_deg: float
    silhouette_std_deg: float
    silhouette_angles_deg: list  # view 0 right, view 0 left, view 1 right, ...
    top_radius: float = math.nan  # [m] where the sector lines reach the height (mean): a flat top's radius
    # for the plots
    grid_r: np.ndarray = dataclasses.field(repr=False, default=None)  # radius of each height-map point
    grid_h: np.ndarray = dataclasses.field(repr=False, default=None)  # its height above the base
    sector_lines: list = dataclasses.field(repr=False, default=None)  # (a, b, rho_lo, rho_hi) per sector
    sector_profiles: list = dataclasses.field(repr=False, default=None)  # (rho, height) bins per sector
    silhouettes: list = dataclasses.field(repr=False, default=None)  # (theta, s, S, fits) per view

    def as_dict(self) -> dict:
        return {
            "angle_of_repose_deg": self.angle_deg,
            "sector_angles_deg": self.sector_angles_deg,
            "sector_std_deg": self.sector_std_deg,
            "angle_fit_residual": self.fit_residual,
            "pile_height": self.height,
            "pile_base_radius": self.base_radius,
            "height_diameter_angle_deg": self.height_diameter_angle_deg,
            "footprint_radius": self.footprint_radius,
            "silhouette_angle_deg": self.silhouette_angle_deg,
            "silhouette_std_deg": self.silhouette_std_deg,
            "silhouette_angles_deg": self.silhouette_angles_deg,
            "top_radius": self.top_radius,
            "truncated_cone": self.truncated_cone,
        }

    @property
    def truncated_cone(self) -> bool:
        """The top radius exceeds TRUNCATED of the base radius (False where either is unknown)."""
        return bool(math.isfinite(self.top_radius) and math.isfinite(self.base_radius)
                    and self.top_radius > TRUNCATED * self.base_radius)


def height_map(x: np.ndarray, radius: np.ndarray, cell: float):
    """The highest sphere surface above each point of a square grid of spacing ``cell`` covering the
    spheres: (grid point x, grid point y, height), height -inf where no sphere covers the point."""
    lo = (x[:, :2] - radius[:, None]).min(axis=0)
    hi = (x[:, :2] + radius[:, None]).max(axis=0)
    nx, ny = (np.ceil((hi - lo) / cell).astype(int) + 1).tolist()
    h = np.full(nx * ny, -np.inf)
    reach = int(math.ceil(float(radius.max()) / cell))
    ci = np.floor((x[:, :2] - lo) / cell).astype(np.int64)
    for ox in range(-reach, reach + 1):
        for oy in range(-reach, reach + 1):
            gx, gy = ci[:, 0] + ox, ci[:, 1] + oy
            ok = (gx >= 0) & (gx < nx) & (gy >= 0) & (gy < ny)
            px = lo[0] + (gx + 0.5) * cell
            py = lo[1] + (gy + 0.5) * cell
            d2 = (px - x[:, 0]) ** 2 + (py - x[:, 1]) ** 2
            ok &= d2 < radius**2
            if ok.any():
                top = x[ok, 2] + np.sqrt(radius[ok] ** 2 - d2[ok])
                np.maximum.at(h, gx[ok] * ny + gy[ok], top)
    idx = np.arange(nx * ny)
    gx, gy = idx // ny, idx % ny
    return lo[0] + (gx + 0.5) * cell, lo[1] + (gy + 0.5) * cell, h


def profile(u: np.ndarray, h: np.ndarray, width: float, q: float = QUANTILE, min_points: int = 4):
    """The surface profile along the outward coordinate u: per bin of ``width``, the centre and the
    ``q``-quantile of the heights of the grid points in it (bins with fewer than ``min_points`` left out).
    A quantile, unlike a maximum, does not grow with the number of points a bin holds; an upper one
    follows the tops of the surface particles and not the holes between them."""
    if len(u) == 0:
        return np.empty(0), np.empty(0)
    b = (u // width).astype(np.int64)
    order = np.argsort(b, kind="stable")
    bs, hs = b[order], h[order]
    cut = np.flatnonzero(np.diff(bs)) + 1
    centres, values = [], []
    for part_b, part_h in zip(np.split(bs, cut), np.split(hs, cut)):
        if len(part_h) >= min_points:
            centres.append((part_b[0] + 0.5) * width)
            values.append(np.quantile(part_h, q))
    return np.array(centres), np.array(values)


def _window(pu, ph, height, lo, hi):
    """(u_lo, u_hi) of the slope window on a profile: from its last point still >= hi H to the first
    point beyond it <= lo H (None when there is no such window)."""
    above = np.nonzero(ph >= hi * height)[0]
    first = int(above.max()) + 1 if len(above) else 0
    below = np.nonzero((np.arange(len(ph)) >= first) & (ph <= lo * height))[0]
    last = int(below.min()) if len(below) else len(ph) - 1
    if last - first < 2:
        return None
    return pu[first], pu[last]


def _line(u, h):
    """Least squares h = a + b u: (a, b, RMS residual)."""
    A = np.column_stack([np.ones_like(u), u])
    (a, b), *_ = np.linalg.lstsq(A, h, rcond=None)
    res = h - (a + b * u)
    return float(a), float(b), float(np.sqrt(np.mean(res**2)))


def _fit_side(pu, ph, height, lo, hi, diameter, min_bins=3):
    """The fitted line of one sector's or flank's profile (``profile``) in its slope window:
    (angle_deg, a, b, u_lo, u_hi, rms, bins, sloped) or None.  A heap less than ``MIN_LAYERS`` diameters
    high, or with no window, has no slope to measure: its whole profile is fitted (an angle near 0) and
    ``sloped`` is False."""
    if len(pu) < min_bins:
        return None
    w = _window(pu, ph, height, lo, hi) if height >= MIN_LAYERS * diameter else None
    sloped = w is not None
    if not sloped:
        w = (pu[0], pu[-1])
    sel = (pu >= w[0]) & (pu <= w[1])
    if sel.sum() < min_bins:
        return None
    a, b, rms = _line(pu[sel], ph[sel])
    return math.degrees(math.atan(-b)), a, b, w[0], w[1], rms, int(sel.sum()), sloped


def _mean_std(values):
    v = [x for x in values if x is not None and math.isfinite(x)]
    if not v:
        return math.nan, math.nan
    return float(np.mean(v)), (float(np.std(v, ddof=1)) if len(v) > 1 else 0.0)


def angle_of_repose(x: np.ndarray, radius: np.ndarray, *, z0: float = 0.0, center=(0.0, 0.0),
                    sectors: int = SECTORS, views: int = VIEWS, window=WINDOW, cell: float | None = None) -> Repose:
    """The angle of repose of the pile of spheres at centres ``x`` (N, 3) with radii ``radius`` standing on
    a base whose top is at z = ``z0``, around the vertical axis through ``center`` (the module doc)."""
    x = np.asarray(x, dtype=float)
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (len(x),)).copy()
    keep = np.isfinite(x).all(axis=1) & (x[:, 2] + radius > z0)
    x, radius = x[keep], radius[keep]
    lo, hi = window
    nan = math.nan
    if len(x) == 0:
        return Repose(nan, [nan] * sectors, nan, nan, 0.0, nan, nan, nan, nan, nan, [nan] * 2 * views)
    d = 2.0 * float(radius.mean())
    cell = cell or d / 4.0
    rel = x - np.array([center[0], center[1], 0.0])
    gx, gy, gh = height_map(rel, radius, cell)
    gh = np.maximum(gh - z0, 0.0)  # a point no sphere covers shows the base
    inside = np.hypot(gx, gy) <= float(np.hypot(rel[:, 0], rel[:, 1]).max() + radius.max())
    gx, gy, gh = gx[inside], gy[inside], gh[inside]
    grho = np.hypot(gx, gy)
    height = max(float((rel[:, 2] + radius).max()) - z0, 0.0)  # the highest particle top
    # sectors
    gphi = np.mod(np.arctan2(gy, gx), 2 * math.pi)
    sec = np.minimum((gphi / (2 * math.pi / sectors)).astype(int), sectors - 1)
    angles, lines, res2, npts, bases, foots, profiles, tops = [], [], 0.0, 0, [], [], [], []
    for s in range(sectors):
        m = sec == s
        pu, ph = profile(grho[m], gh[m], BIN * d)
        profiles.append((pu, ph))
        fit = _fit_side(pu, ph, height, lo, hi, d)
        if fit is None:
            angles.append(nan)
            lines.append(None)
        else:
            ang, a, b, u0, u1, rms, n, sloped = fit
            angles.append(ang)
            lines.append((a, b, u0, u1))
            res2 += rms**2 * n
            npts += n
            if sloped and b < 0:  # a layer's flat fit meets the base nowhere near the pile
                bases.append(-a / b)
                tops.append((a - height) / -b)
        foot = _footprint(pu, ph, d)
        if foot is not None:
            foots.append(foot)
    angle, std = _mean_std(angles)
    footprint = float(np.mean(foots)) if foots else nan
    hd = math.degrees(math.atan(height / footprint)) if footprint and math.isfinite(footprint) else nan
    # silhouettes
    sil_angles, sils = [], []
    zt = rel[:, 2] - z0
    for k in range(views):
        th = math.pi * k / views
        s_i = -math.sin(th) * rel[:, 0] + math.cos(th) * rel[:, 1]
        s_grid, outline = _silhouette(s_i, zt, radius, cell)
        fits = []
        for sign in (1.0, -1.0):  # the right flank (s > 0), then the left one
            side = sign * s_grid > 0
            pu, ph = profile(sign * s_grid[side], outline[side], d)
            fit = _fit_side(pu, ph, float(outline.max()), lo, hi, d)
            sil_angles.append(fit[0] if fit else nan)
            fits.append(fit)
        sils.append((th, s_grid, outline, fits))
    sil, sil_std = _mean_std(sil_angles)
    return Repose(
        angle_deg=angle, sector_angles_deg=angles, sector_std_deg=std,
        fit_residual=math.sqrt(res2 / npts) if npts else nan, height=height,
        base_radius=float(np.mean(bases)) if bases else nan, height_diameter_angle_deg=hd,
        footprint_radius=footprint, silhouette_angle_deg=sil, silhouette_std_deg=sil_std,
        silhouette_angles_deg=sil_angles, top_radius=float(np.mean(tops)) if tops else nan, grid_r=grho, grid_h=gh,
        sector_lines=lines, sector_profiles=profiles, silhouettes=sils)


def _footprint(pu, ph, width):
    """The radius where a sector's profile (``profile``) first falls to a quarter of a ``width`` above the
    base beyond its highest point, by linear interpolation (None: no such radius)."""
    level = 0.25 * width
    if len(pu) < 2:
        return None
    peak = int(np.argmax(ph))
    low = np.nonzero((np.arange(len(ph)) > peak) & (ph <= level))[0]
    if len(low) == 0:
        return float(pu[-1])
    k = int(low.min())
    f = (ph[k - 1] - level) / (ph[k - 1] - ph[k]) if ph[k - 1] > ph[k] else 1.0
    return float(pu[k - 1] + f * (pu[k] - pu[k - 1]))


def _silhouette(s_i, z, radius, cell):
    """The outline of spheres seen along a horizontal direction: (s, S(s)) on a grid of spacing ``cell``."""
    lo = float((s_i - radius).min())
    n = int(math.ceil((float((s_i + radius).max()) - lo) / cell)) + 1
    out = np.full(n, -np.inf)
    reach = int(math.ceil(float(radius.max()) / cell))
    ci = np.floor((s_i - lo) / cell).astype(np.int64)
    for o in range(-reach, reach + 1):
        g = ci + o
        ok = (g >= 0) & (g < n)
        ds = lo + (g + 0.5) * cell - s_i
        ok &= ds * ds < radius**2
        np.maximum.at(out, g[ok], z[ok] + np.sqrt(radius[ok] ** 2 - ds[ok] ** 2))
    s = lo + (np.arange(n) + 0.5) * cell
    on = np.isfinite(out) & (out > 0)
    return s[on], out[on]
