"""Angle of repose of a pile from its final particle positions.

Method (a documented choice; compare LIGGGHTS runs only under the same one):

1. Free surface: the pile axis is the pour axis (x, y) = (0, 0).  Particles are put in
   radial bins of width ``bin_width`` (default one mean diameter); the surface height of a
   bin is the highest particle top, max(z + r), minus the base level z0.
2. Pile height H = the highest bin.  The slope is fitted over the bins whose height lies
   between ``lo`` H and ``hi`` H (default 20 % and 80 %): this excludes the rounded top
   and the toe (the last layers rolling out along the base).
3. Least squares h = a + b r over those bins; angle = atan(-b) in degrees, with the RMS
   residual of the fit.  The base radius is where the fitted line meets the base
   (r = -a / b).
   When fewer than two bins lie in that window (a monolayer that spread over the base, or a
   plateau) every occupied bin is fitted instead, which gives an angle near 0.
4. The same fit in each of the four quadrants (by azimuth) gives the quadrant angles; their
   standard deviation is the scatter quoted with the angle.
5. A second, fit-free number: atan(H / R_95), R_95 the radius holding 95 % of the particles.

The profile is taken as the upper envelope because the free surface is what a laser
scan or a photograph of a real pile measures; the binning biases the profile outward
by half a bin at most, which shifts the line but not its slope.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass
class Repose:
    angle_deg: float
    fit_residual: float  # RMS of the profile about the line [m]
    height: float  # [m] above the base level
    base_radius: float  # [m]
    quadrant_angles_deg: list
    quadrant_std_deg: float
    height_ratio_angle_deg: float
    profile_r: np.ndarray
    profile_h: np.ndarray
    fit_mask: np.ndarray
    intercept: float
    slope: float

    def as_dict(self) -> dict:
        return {
            "angle_of_repose_deg": self.angle_deg,
            "angle_fit_residual": self.fit_residual,
            "pile_height": self.height,
            "pile_base_radius": self.base_radius,
            "quadrant_angles_deg": self.quadrant_angles_deg,
            "quadrant_std_deg": self.quadrant_std_deg,
            "height_ratio_angle_deg": self.height_ratio_angle_deg,
        }


def _profile(rad, top, width, nbins):
    idx = np.minimum((rad / width).astype(int), nbins - 1)
    h = np.full(nbins, np.nan)
    np.fmax.at(h, idx, top)
    r = (np.arange(nbins) + 0.5) * width
    return r, h


def _fit(r, h, lo, hi):
    ok = np.isfinite(h)
    if not np.any(ok):
        return math.nan, math.nan, math.nan, np.zeros_like(ok), math.nan
    height = float(np.nanmax(h))
    mask = ok & (h >= lo * height) & (h <= hi * height)
    if mask.sum() < 2:
        # no slope to speak of (a monolayer or a plateau): fit every occupied bin, which gives ~0 deg
        mask = ok
    if mask.sum() < 2:
        return math.nan, math.nan, height, mask, math.nan
    b, a = np.polyfit(r[mask], h[mask], 1)
    resid = float(np.sqrt(np.mean((h[mask] - (a + b * r[mask])) ** 2)))
    return float(b), float(a), height, mask, resid


def angle_of_repose(x: np.ndarray, radius: np.ndarray, *, z0: float = 0.0, bin_width: float | None = None,
                    lo: float = 0.2, hi: float = 0.8, r_max: float | None = None) -> Repose:
    """Measure the angle of repose of the particles at ``x`` (N, 3) with radii ``radius`` (N,)."""
    x = np.asarray(x, float)
    radius = np.asarray(radius, float)
    if len(x) == 0:
        raise ValueError("no particles to measure")
    width = float(bin_width) if bin_width else 2.0 * float(np.mean(radius))
    rad = np.hypot(x[:, 0], x[:, 1])
    top = x[:, 2] + radius - z0
    if r_max is None:
        r_max = float(rad.max()) + width
    nbins = max(int(math.ceil(r_max / width)), 2)
    r, h = _profile(rad, top, width, nbins)
    b, a, height, mask, resid = _fit(r, h, lo, hi)
    angle = math.degrees(math.atan(-b)) if math.isfinite(b) else math.nan
    # where the fitted cone meets the base; a flat fit (a monolayer: slope ~ -1e-18) meets it nowhere near
    # the particles, and then there is no base radius to report
    base_radius = -a / b if (math.isfinite(b) and b < 0) else math.nan
    if not base_radius <= 2.0 * r_max:
        base_radius = math.nan
    az = np.arctan2(x[:, 1], x[:, 0])
    quads = []
    for q in range(4):
        sel = (az >= -math.pi + q * math.pi / 2) & (az < -math.pi + (q + 1) * math.pi / 2)
        if sel.sum() < 10:
            quads.append(math.nan)
            continue
        rq, hq = _profile(rad[sel], top[sel], width, nbins)
        bq, *_ = _fit(rq, hq, lo, hi)
        quads.append(math.degrees(math.atan(-bq)) if math.isfinite(bq) else math.nan)
    finite = [v for v in quads if math.isfinite(v)]
    r95 = float(np.percentile(rad, 95))
    return Repose(angle_deg=angle, fit_residual=resid, height=height, base_radius=base_radius,
                  quadrant_angles_deg=quads, quadrant_std_deg=float(np.std(finite)) if len(finite) > 1 else math.nan,
                  height_ratio_angle_deg=math.degrees(math.atan2(height, r95)),
                  profile_r=r, profile_h=h, fit_mask=mask, intercept=a, slope=b)


def synthetic_cone(angle_deg: float, height: float, radius: float, rng, n: int = 20000):
    """Sphere centres filling a cone of the given angle (for testing the measurement): the tops of the
    spheres reach the surface h(r) = height - r tan(angle) from below."""
    t = math.tan(math.radians(angle_deg))
    r_base = height / t
    pts = []
    while sum(len(p) for p in pts) < n:
        m = 4 * n
        rr = r_base * np.sqrt(rng.random(m))
        phi = rng.random(m) * 2 * math.pi
        z = rng.random(m) * height
        surf = height - rr * t
        keep = z + radius <= surf
        pts.append(np.column_stack([rr * np.cos(phi), rr * np.sin(phi), z])[keep])
    return np.concatenate(pts)[:n]


def initial_overlaps(model, state, limit: float = 0.1) -> dict:
    """Overlaps of the active particles with each other and with the walls (host NumPy, exact).

    Overlap of a pair d = R_i + R_j - |x_i - x_j| (minimum image along periodic axes), of a
    wall d = R_i - (x_i - p).n; reported relative to the smaller radius (the wall's: R_i).
    A cell hash of side 2 R_max finds the candidate pairs (the 27 neighbouring cells, each
    pair once), so the cost is O(N).  Returns count (d > 0), count_over (d > limit R_min),
    worst (largest d / R_min) and worst_pair (a description).
    """
    flags = state.particle_flags.numpy()
    act = np.nonzero(flags & 1)[0]
    fixed = (flags & 2).astype(bool)
    x = state.particle_x.numpy()[act].astype(float)
    r = model.radius_np[act]
    out = {"count": 0, "count_over": 0, "worst": 0.0, "worst_pair": "none"}

    def note(rel, desc):
        if rel.size:
            out["count"] += int((rel > 0).sum())
            out["count_over"] += int((rel > limit).sum())
            k = int(np.argmax(rel))
            if rel[k] > out["worst"]:
                out["worst"] = float(rel[k])
                out["worst_pair"] = desc(k)

    wp_np = model.wall_point.numpy().astype(float)
    wn_np = model.wall_normal.numpy().astype(float)
    for w in range(model.wall_count):
        d = r - (x - wp_np[w]) @ wn_np[w]
        moving = ~fixed[act]
        rel = np.where(moving, d / r, 0.0)
        note(rel, lambda k, w=w: f"particle {act[k]} and wall {w}")
    if not model.law.pairs or len(act) < 2:
        return out
    g = model.grid
    for i_rep, j_rep, dist in near_pairs(x, g.lo_np, g.hi_np, g.h, g.dims, model.law.periodic):
        d = r[i_rep] + r[j_rep] - dist
        both_fixed = fixed[act[i_rep]] & fixed[act[j_rep]]
        rel = np.where(both_fixed, 0.0, d / np.minimum(r[i_rep], r[j_rep]))
        note(rel, lambda k: f"particles {act[i_rep[k]]} and {act[j_rep[k]]}")
    return out


def near_pairs(x, lo, hi, h, dims, periodic):
    """The candidate pairs of a cell hash of side h over [lo, hi] (27 neighbouring cells, each pair once,
    i < j), by blocks of one neighbour offset: yields (i, j, |x_i - x_j|) arrays, minimum image along
    the periodic axes.  Host NumPy, O(N)."""
    x = np.asarray(x, dtype=float)
    lo = np.asarray(lo, dtype=float)
    length = np.asarray(hi, dtype=float) - lo
    dims = np.array([dims[0], dims[1], dims[2]], dtype=np.int64)
    per = np.array(periodic)
    cell = np.clip(np.floor((x - lo) / np.asarray(h, dtype=float)).astype(np.int64), 0, dims - 1)

    def key(c):
        return (c[:, 2] * dims[1] + c[:, 1]) * dims[0] + c[:, 0]

    order = np.argsort(key(cell), kind="stable")
    skeys = key(cell)[order]
    offsets = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)]
    for off in offsets:  # a periodic axis has >= 3 cells, so the 27 cells are distinct
        nc = cell + np.array(off)
        nc = np.where(per, nc % dims, nc)
        ok = np.all((nc >= 0) & (nc < dims), axis=1)
        ii = np.nonzero(ok)[0]
        kk = key(nc[ok])
        start = np.searchsorted(skeys, kk, "left")
        end = np.searchsorted(skeys, kk, "right")
        cnt = end - start
        if cnt.sum() == 0:
            continue
        i_rep = np.repeat(ii, cnt)
        pos = np.repeat(start - np.cumsum(cnt) + cnt, cnt) + np.arange(cnt.sum())
        j_rep = order[pos]
        sel = i_rep < j_rep
        i_rep, j_rep = i_rep[sel], j_rep[sel]
        delta = x[i_rep] - x[j_rep]
        delta = np.where(per, delta - length * np.round(delta / length), delta)
        yield i_rep, j_rep, np.linalg.norm(delta, axis=1)


def verlet_row_fill(x, r, flags, walls, skin, grid, periodic, owner_rows: bool = False) -> int:
    """The longest Verlet row these positions give (``kernels/neighbours.py``): per moving particle, the
    walls with R_i - (x_i - p).n > -skin plus the active partners within R_i + R_j + skin (a fixed
    particle's row is empty).  ``owner_rows``: only the partners the row evaluates (of higher index, or
    fixed), the rows of the one-kernel step.  ``walls``: (points, normals); host NumPy over ``near_pairs``."""
    act = np.nonzero(flags & 1)[0]
    if len(act) == 0:
        return 0
    moving = (flags[act] & 2) == 0
    xa, ra = np.asarray(x, dtype=float)[act], np.asarray(r, dtype=float)[act]
    fill = np.zeros(len(act), dtype=np.int64)
    for p, nrm in zip(*walls):
        fill += (ra - (xa - p) @ nrm > -skin).astype(np.int64)
    for i_rep, j_rep, dist in near_pairs(xa, grid.lo_np, grid.hi_np, grid.h, grid.dims, periodic):
        near = dist < ra[i_rep] + ra[j_rep] + skin
        if owner_rows:
            a, b = i_rep[near], j_rep[near]
            lower = np.where(act[a] < act[b], a, b)
            higher = np.where(act[a] < act[b], b, a)
            owner = np.where(moving[lower], lower, higher)  # the lower index, unless it is fixed
            np.add.at(fill, owner[moving[owner]], 1)  # two fixed particles: no row holds the pair
        else:
            np.add.at(fill, i_rep[near], 1)
            np.add.at(fill, j_rep[near], 1)
    return int(fill[moving].max()) if moving.any() else 0


def touching_pairs(state, walls: bool = False) -> set[tuple[int, int]]:
    """The contacts in force at the last step, read from the contact rows: ordered pairs (i, j), both
    (i, j) and (j, i) for two particles in contact; with ``walls``, also (i, -2 - w) for particle i on
    wall w.

    With particle pairs the rows are Verlet lists (every partner within the skin): a contact is read
    from the entry of the row that owns it (a wall; a partner of higher index; a fixed partner: a fixed
    particle has an empty row), in contact while its ``contact_touch`` flag is set (the mirror entries'
    flags belong to the two-pass step: ``forces.launch_step``).  Without, a row holds only the contacts
    in force.  A row ends at its first -1; what follows is left over from earlier rows."""
    ids = state.contact_id.numpy()
    if state.contact_touch is None:
        on = np.cumprod(ids != -1, axis=1).astype(bool)  # a row ends at its first -1 (the rest is stale)
    else:
        on = state.owned_entries() & (state.contact_touch.numpy() != 0)
    out = set()
    for i, k in zip(*np.nonzero(on)):
        j = int(ids[i, k])
        if j >= 0:
            out.add((int(i), j))
            out.add((j, int(i)))
        elif walls:
            out.add((int(i), j))
    return out
