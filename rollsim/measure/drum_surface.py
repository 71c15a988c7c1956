"""The free surface of a rotating drum's bed, measured in its x-z cross-section (the drum's axis along y):
the surface profile (each bin's highest grain top), and the dynamic angle by two estimators (``profile``:
a mean profile over |x| < R / 2 then a line; ``frames``: a line per snapshot over the middle of the
chord).  ``scenes/drum.py`` says which grains each view takes and how the revolutions are averaged."""

from __future__ import annotations

import math

import numpy as np

from .stats import t_quantile


def surface_profile(x: np.ndarray, r: np.ndarray, big_r: float, bin_width: float, half: float = 0.5):
    """(bin centres, surface heights): over |x| < ``half`` R (bins of ``bin_width`` from -half R), each bin's
    highest grain top, centre z + r (NaN: an empty bin)."""
    edges = np.arange(-half * big_r, half * big_r + 1e-12, bin_width)
    centres = 0.5 * (edges[:-1] + edges[1:])
    k = np.digitize(x[:, 0], edges) - 1
    inside = (k >= 0) & (k < len(centres))
    top = np.full(len(centres), -np.inf)
    np.maximum.at(top, k[inside], x[inside, 2] + r[inside])
    return centres, np.where(np.isfinite(top), top, np.nan)


def chord_ends(a: float, b: float, big_r: float):
    """The x of the two points where the line z = a + b x meets the circle x^2 + z^2 = R^2 (None: it misses)."""
    qa, qb, qc = 1.0 + b * b, 2.0 * a * b, a * a - big_r * big_r
    disc = qb * qb - 4.0 * qa * qc
    if disc <= 0.0:
        return None
    s = math.sqrt(disc)
    return (-qb - s) / (2.0 * qa), (-qb + s) / (2.0 * qa)


def chord_angle(x: np.ndarray, r: np.ndarray, big_r: float, bin_width: float, fraction: float,
                iterations: int = 3) -> tuple[float, float, float, tuple]:
    """One snapshot's surface angle over the middle ``fraction`` of its chord: (angle [deg], slope b,
    intercept a, the fitted window (x_lo, x_hi)).

    The profile: bins of ``bin_width`` over -R < x < R, each bin's highest grain top (centre z + r).  A
    first line z = a + b x is fitted (least squares) to the bins with |x| < R / 2; then, ``iterations``
    times, the line's chord ends x_1 < x_2 on the mantle (``chord_ends``) give the window
    |x - (x_1 + x_2) / 2| <= fraction (x_2 - x_1) / 2, and the line is refitted to the bins in it.  The
    window follows the surface as it tilts, so that the same part of the surface is fitted at every angle
    (a window fixed in x, as |x| < R / 2, takes the surface's upper or lower part as the angle changes)."""
    centres, top = surface_profile(x, r, big_r, bin_width, half=1.0)
    ok = np.isfinite(top)
    sel = ok & (np.abs(centres) < 0.5 * big_r)
    miss = (math.nan, math.nan, math.nan, (math.nan, math.nan))
    if sel.sum() < 3:
        return miss
    b, a = np.polyfit(centres[sel], top[sel], 1)
    window = (-0.5 * big_r, 0.5 * big_r)
    for _ in range(iterations):
        ends = chord_ends(a, b, big_r)
        if ends is None:
            return miss
        mid, half = 0.5 * (ends[0] + ends[1]), 0.5 * fraction * (ends[1] - ends[0])
        sel = ok & (np.abs(centres - mid) <= half)
        if sel.sum() < 3:
            return miss
        b, a = np.polyfit(centres[sel], top[sel], 1)
        window = (mid - half, mid + half)
    return math.degrees(math.atan(abs(b))), float(b), float(a), window


def surface_angle(profiles: list) -> tuple[float, float]:
    """(angle [deg], slope b) of the line fitted to the mean of the profiles (bins empty in any dropped)."""
    xs = profiles[0][0]
    z = np.nanmean(np.array([p[1] for p in profiles]), axis=0)
    ok = np.isfinite(z)
    if ok.sum() < 3:
        return math.nan, math.nan
    b, _ = np.polyfit(xs[ok], z[ok], 1)
    return math.degrees(math.atan(abs(b))), float(b)


def revolution_stats(angles) -> tuple[float, float, float]:
    """(mean, standard deviation, 95 % half-width of the mean, Student t) of the revolutions' angles (NaN
    where fewer than two are finite)."""
    a = np.array(angles, float)
    a = a[np.isfinite(a)]
    n = len(a)
    mean = float(a.mean()) if n else math.nan
    sd = float(a.std(ddof=1)) if n > 1 else math.nan
    return mean, sd, float(t_quantile(0.975, n - 1) * sd / math.sqrt(n)) if n > 1 else math.nan
