"""Synthetic piles of spheres with a known angle, to validate the angle-of-repose measurement
(``rollsim/measure/repose.py``; ``python bench/angle_estimator.py``).

``cone_pile`` fills a cone of angle alpha, h(rho) = z0 + H - rho tan(alpha), standing on a base, with
non-overlapping spheres by random sequential addition (RSA: uniform random candidates, each kept when it
overlaps no sphere kept before; Widom 1966, Feder 1980): first a surface layer of spheres tangent to the
cone from inside, to its jamming limit, then the interior: a random loose packing whose free surface is
the cone to within the spheres' roughness.  The base is the scenes' rough base (a hexagonal layer of fixed
spheres, ``scenes.pile.setup.hex_layer``, top at 2 r) or a flat floor (z = 0).  The cone's size follows from
the sphere count (see ``cone_pile``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..scenes.pile.setup import hex_layer


@dataclasses.dataclass
class SyntheticPile:
    x: np.ndarray  # (N, 3) centres [m]: the pile's spheres, then the base's
    radius: np.ndarray  # (N,) [m]
    fixed: np.ndarray  # (N,) bool: base spheres
    angle_deg: float  # the cone's angle
    height: float  # [m] apex above the base top
    base_radius: float  # [m] the cone's base radius
    z0: float  # [m] the base top
    pile_count: int  # spheres in the cone
    surface_count: int  # of which in the surface layer (tangent to the cone)


class _Packer:
    """Random sequential addition of equal spheres of radius r: candidates in batches, each kept when it
    overlaps no sphere kept before (a cell grid of side 2 r finds the neighbours) nor an earlier candidate
    of its batch."""

    def __init__(self, n, r, lo, hi):
        self.r, self.cell = r, 2.0 * r
        self.lo = np.asarray(lo, dtype=float) - 2 * self.cell
        dims = (np.ceil((np.asarray(hi) - self.lo) / self.cell)).astype(np.int64) + 3
        self.grid = -np.ones((*dims, 8), dtype=np.int64)  # at most 8 centres 2r apart in a cube of side 2r
        self.count = np.zeros(tuple(dims), dtype=np.int64)
        self.pts = np.empty((n, 3))
        self.k = 0
        self.offs = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)])

    def add(self, cand) -> int:
        """Keep the candidates that fit (up to the capacity); returns how many were kept."""
        r2 = 4.0 * self.r * self.r
        c = np.floor((cand - self.lo) / self.cell).astype(np.int64)
        free = np.ones(len(cand), dtype=bool)
        for off in self.offs:
            nc = c + off
            idx = self.grid[nc[:, 0], nc[:, 1], nc[:, 2]]
            has = idx >= 0
            if has.any():
                d = cand[:, None, :] - self.pts[np.where(has, idx, 0)]
                free &= ~(has & (np.einsum("ijk,ijk->ij", d, d) < r2)).any(axis=1)
        cand, c = cand[free], c[free]
        d = cand[:, None, :] - cand[None, :, :]
        keep = ~np.triu(np.einsum("ijk,ijk->ij", d, d) < r2, 1).any(axis=0)  # no earlier candidate overlaps
        room = len(self.pts) - self.k
        cand, c = cand[keep][:room], c[keep][:room]
        for p, cc in zip(cand, c):
            self.grid[cc[0], cc[1], cc[2], self.count[cc[0], cc[1], cc[2]]] = self.k
            self.count[cc[0], cc[1], cc[2]] += 1
            self.pts[self.k] = p
            self.k += 1
        return len(cand)

    def fill(self, sample, batch=512, patience=5, rate=0.01) -> None:
        """Add candidates from ``sample(m)`` until full, or until ``patience`` batches in a row kept fewer
        than ``rate`` of their candidates (the packing is close to its jamming limit)."""
        idle = 0
        while self.k < len(self.pts) and idle < patience:
            m = sample(batch)
            idle = 0 if self.add(m) >= rate * max(len(m), 1) else idle + 1


def cone_pile(angle_deg: float, n: int, r: float = 0.002, *, base: str = "rough", fill: float = 0.25,
              seed: int = 0, base_margin: float = 1.25) -> SyntheticPile:
    """``n`` spheres of radius r in a cone of angle ``angle_deg`` on a ``base`` ('rough' or 'flat'): see
    ``_cone_pile``; where the cone cannot hold them at the solid fraction ``fill`` (small piles, whose
    surface layer and margins take a large share of the volume), the fraction is lowered by 7 % steps."""
    for k in range(30):
        try:
            return _cone_pile(angle_deg, n, r, base=base, fill=fill * 0.93**k, seed=seed, base_margin=base_margin)
        except _Full:
            continue
    raise RuntimeError(f"no cone holds {n} spheres")


class _Full(Exception):
    pass


def _cone_pile(angle_deg: float, n: int, r: float, *, base: str, fill: float, seed: int,
               base_margin: float) -> SyntheticPile:
    """``n`` spheres of radius r in a cone of angle ``angle_deg`` on a ``base`` ('rough' or 'flat').

    First the surface layer: random sequential addition of spheres tangent to the cone from inside
    (centres on the cone offset by r along its normal), up to its jamming limit (a random monolayer
    covering about 55 % of the slope, Feder 1980): every particle of the free surface rests against the
    slope, as on a real pile.  Then the interior, by random sequential addition in the volume under that
    layer, up to ``n`` spheres in all.  The cone's height is set so that it holds the ``n`` spheres at the
    solid fraction ``fill``."""
    if base not in ("rough", "flat"):
        raise ValueError(f"base = {base!r}: 'rough' or 'flat'")
    rng = np.random.default_rng(seed)
    t = math.tan(math.radians(angle_deg))
    lift = r / math.cos(math.radians(angle_deg))
    v = (4.0 / 3.0) * math.pi * r**3
    h = (3.0 * n * v * t * t / (math.pi * fill)) ** (1.0 / 3.0)  # the cone's volume pi H^3 / (3 t^2)
    rb = h / t
    z0 = 2.0 * r if base == "rough" else 0.0
    apex = z0 + h - lift  # the apex of the cone of centres tangent to the surface
    rho_max = (apex - z0 - r) / t  # where that cone meets the lowest centres (r above the base)
    if rho_max <= 0:
        raise ValueError(f"n = {n}: too few spheres for a cone of radius-{r} spheres")
    pk = _Packer(n, r, (-rb, -rb, z0), (rb, rb, z0 + h))

    def on_surface(m):
        rho = rho_max * np.sqrt(rng.random(m))
        phi = rng.random(m) * 2 * math.pi
        return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), apex - rho * t])

    def inside(m):
        rho = rho_max * np.sqrt(rng.random(m))
        phi = rng.random(m) * 2 * math.pi
        z = z0 + r + rng.random(m) * (apex - z0 - r)
        ok = z <= apex - rho * t
        return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])[ok]

    pk.fill(on_surface)
    surface = pk.k
    pk.fill(inside, patience=20)
    if pk.k < n:
        raise _Full()
    pts = pk.pts
    radius = np.full(n, r)
    fixed = np.zeros(n, dtype=bool)
    if base == "rough":
        layer = hex_layer(base_margin * rb, r)
        pts = np.vstack([pts, layer])
        radius = np.concatenate([radius, np.full(len(layer), r)])
        fixed = np.concatenate([fixed, np.ones(len(layer), dtype=bool)])
    return SyntheticPile(x=pts, radius=radius, fixed=fixed, angle_deg=angle_deg, height=h, base_radius=rb, z0=z0,
                         pile_count=n, surface_count=surface)
