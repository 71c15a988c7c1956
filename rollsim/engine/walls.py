"""Walls on the host: what a scene declares (``Wall``), the NumPy reference of the device geometry
(``gaps``, the equations of ``kernels/walls.py``, written again independently, which the tests hold the
kernels to), and the walls' surfaces as triangles for the VTK frames (``surface``).

A wall is a plane (one-sided), or a frustum: a cylinder or a cone frustum about an axis, a shell of
zero thickness touched from either side.  Each may translate with a velocity and spin about its axis
(a plane: about its normal) during a time window [t_on, t_off); its point at time t is
p0 + V clamp(t - t_on, 0, t_off - t_on).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ConfigError
from ..kernels.walls import KIND_FRUSTUM, KIND_PLANE, OPEN  # OPEN: an infinite extent, a window never closed


@dataclasses.dataclass
class Wall:
    """One wall.  ``point`` p0 [m] and ``axis`` (a unit vector: the plane's normal, the frustum's axis);
    a frustum's generator (``r0`` [m] the radius at p0, ``cos_a``, ``sin_a`` of the half-angle) and its
    ``extent`` (lambda_lo, lambda_hi) [m] along the generator; the motion ``velocity`` [m/s], ``spin``
    [rad/s] and ``window`` (t_on, t_off) [s]; ``moving``: motion compiled in (a scene may set it later)."""

    kind: int
    point: np.ndarray
    axis: np.ndarray
    material: int
    r0: float = 0.0
    cos_a: float = 1.0
    sin_a: float = 0.0
    extent: tuple = (-OPEN, OPEN)
    velocity: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    spin: float = 0.0
    window: tuple = (0.0, OPEN)
    moving: bool = False

    @property
    def translating(self) -> bool:
        return bool(np.any(np.asarray(self.velocity) != 0.0))

    def point_at(self, t: float) -> np.ndarray:
        t_on, t_off = self.window
        return np.asarray(self.point, float) + np.asarray(self.velocity, float) * np.clip(t - t_on, 0.0, t_off - t_on)

    def on(self, t: float) -> bool:
        return self.window[0] <= t < self.window[1]


def unit(v, key: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    ln = float(np.linalg.norm(v)) if v.shape == (3,) else float("nan")
    if not np.isfinite(ln) or ln == 0:
        raise ConfigError(key, tuple(np.atleast_1d(v)), "a non-zero finite 3-vector")
    return v / ln


def check_motion(velocity, spin, window) -> tuple:
    vel = np.asarray(velocity, dtype=float)
    if vel.shape != (3,) or not np.all(np.isfinite(vel)):
        raise ConfigError("wall.velocity", tuple(np.atleast_1d(vel)), "a finite 3-vector [m/s]")
    if not np.isfinite(spin):
        raise ConfigError("wall.spin", spin, "a finite angular velocity [rad/s]")
    t_on, t_off = (float(window[0]), float(window[1]))
    if not (np.isfinite(t_on) and t_on >= 0 and t_off > t_on):
        raise ConfigError("wall.window", (t_on, t_off), "0 <= t_on < t_off [s] (t_off may be inf)")
    return vel, float(spin), (t_on, min(t_off, OPEN))


def frustum(point, axis, radius_lo: float, radius_hi: float, length: float | None, material: int) -> Wall:
    """A cylinder (radius_lo = radius_hi) or cone frustum from ``point`` (radius radius_lo) along
    ``axis`` for ``length`` (None: an infinite cylinder)."""
    a = unit(axis, "wall.axis")
    for key, r in (("wall.radius", radius_lo), ("wall.radius", radius_hi)):
        if not (np.isfinite(r) and r >= 0):
            raise ConfigError(key, r, ">= 0 m")
    if length is None:
        if radius_lo != radius_hi:
            raise ConfigError("wall.length", None, "a finite length > 0 m for a cone")
        return Wall(KIND_FRUSTUM, np.asarray(point, float), a, material, r0=float(radius_lo))
    if not (np.isfinite(length) and length > 0):
        raise ConfigError("wall.length", length, "> 0 m")
    if radius_lo == 0 and radius_hi == 0:
        raise ConfigError("wall.radius", 0.0, "> 0 m at one end at least")
    gen = float(np.hypot(length, radius_hi - radius_lo))
    return Wall(KIND_FRUSTUM, np.asarray(point, float), a, material, r0=float(radius_lo), cos_a=length / gen,
                sin_a=(radius_hi - radius_lo) / gen, extent=(0.0, gen))


def disc(point, normal, radius: float, inner_radius: float, material: int) -> Wall:
    """A flat disc of ``radius`` about ``point`` normal to ``normal`` (an annulus with ``inner_radius`` > 0):
    the frustum of half-angle 90 degrees, its generator the radial segment from inner_radius to radius in
    the plane through ``point``; touched from either side."""
    a = unit(normal, "wall.normal")
    if not (np.isfinite(radius) and radius > 0):
        raise ConfigError("wall.radius", radius, "> 0 m")
    if not (np.isfinite(inner_radius) and 0 <= inner_radius < radius):
        raise ConfigError("wall.inner_radius", inner_radius, f">= 0 m and < the radius {radius!r} m")
    return Wall(KIND_FRUSTUM, np.asarray(point, float), a, material, r0=float(inner_radius), cos_a=0.0, sin_a=1.0,
                extent=(0.0, float(radius - inner_radius)))


def _radial(rel: np.ndarray, a: np.ndarray):
    s = rel @ a
    rad = rel - s[:, None] * a
    rho = np.linalg.norm(rad, axis=1)
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    e_axis = np.cross(a, helper)
    e_axis /= np.linalg.norm(e_axis)
    e = np.where(rho[:, None] > 0, rad / np.where(rho > 0, rho, 1.0)[:, None], e_axis)
    return s, rho, e


def gaps(walls: list[Wall], x, r, t: float = 0.0):
    """Each sphere's overlap on each wall at time t, with the contact normal and the surface velocity
    and angular velocity: d (N, W), n (N, W, 3), v_w (N, W, 3), w_w (N, W, 3) (host NumPy, float64)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    r = np.broadcast_to(np.asarray(r, dtype=float), (len(x),))
    nn, nw = len(x), len(walls)
    d = np.zeros((nn, nw))
    n = np.zeros((nn, nw, 3))
    vs = np.zeros((nn, nw, 3))
    ws = np.zeros((nn, nw, 3))
    for k, w in enumerate(walls):
        a = np.asarray(w.axis, float)
        p = w.point_at(t)
        rel = x - p
        if w.kind == KIND_PLANE:
            h = rel @ a
            d[:, k] = r - h
            n[:, k] = a
            c = x - h[:, None] * a
        else:
            s, rho, e = _radial(rel, a)
            lam = np.clip(s * w.cos_a + (rho - w.r0) * w.sin_a, *w.extent)
            c = p + (lam * w.cos_a)[:, None] * a + (w.r0 + lam * w.sin_a)[:, None] * e
            delta = x - c
            dist = np.linalg.norm(delta, axis=1)
            d[:, k] = r - dist
            n[:, k] = np.where(dist[:, None] > 0, delta / np.where(dist > 0, dist, 1.0)[:, None], a)
        if w.on(t):
            vs[:, k] = np.asarray(w.velocity, float) + w.spin * np.cross(a, c - p)
            ws[:, k] = w.spin * a
    return d, n, vs, ws


def surface(w: Wall, t: float, size: float, segments: int = 48):
    """The wall's surface at time t as triangles (points (P, 3), triangles (T, 3)): a frustum's shell
    (an infinite one cut to ``size`` either side of its point), a plane as a square of side 2 ``size``
    about the point."""
    a = np.asarray(w.axis, float)
    p = w.point_at(t)
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    if w.kind == KIND_PLANE:
        pts = np.array([p + size * (sx * e1 + sy * e2) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        return pts, np.array([[0, 1, 2], [0, 2, 3]])
    lo, hi = (max(w.extent[0], -size), min(w.extent[1], size))
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    rings = []
    for lam in (lo, hi):
        rad = w.r0 + lam * w.sin_a
        centre = p + lam * w.cos_a * a
        rings.append(centre + rad * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))
    pts = np.concatenate(rings)
    m = segments
    tri = []
    for j in range(m):
        k = (j + 1) % m
        tri += [[j, k, m + k], [j, m + k, m + j]]
    return pts, np.array(tri)


def shape_arrays(walls: list[Wall], np_ft=np.float64) -> dict:
    """The ``WallShape`` fields of ``walls`` as NumPy arrays, the real ones in ``np_ft`` with the open ends
    clipped to +-OPEN (finite in float32)."""
    def real(rows, width):
        a = np.clip(np.array(rows, dtype=float).reshape(-1, width), -OPEN, OPEN).astype(np_ft)
        return a[:, 0] if width == 1 else a

    return {
        "kind": np.array([w.kind for w in walls], dtype=np.int32),
        "generator": real([[w.r0, w.cos_a, w.sin_a] for w in walls], 3),
        "extent": real([w.extent for w in walls], 2),
        "velocity": real([w.velocity for w in walls], 3),
        "spin": real([w.spin for w in walls], 1),
        "window": real([w.window for w in walls], 2),
        "translating": np.array([int(w.translating) for w in walls], dtype=np.int32),
    }


def _np_float(law):
    import warp as wp

    return np.float64 if law.float_type == wp.float64 else np.float32


def wall_shape_struct(law, walls: list[Wall], device):
    """The device ``WallShape`` of ``walls`` (``kernels/walls.py``); its arrays are left unset for a law
    with neither wall option (no kernel reads them)."""
    import warp as wp

    from ..kernels.walls import make_wall_shape_struct

    st = make_wall_shape_struct(law)()
    if not (law.shaped_walls or law.moving_walls) or not walls:
        return st
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    vec2 = wp.types.vector(2, ft)
    types = {"kind": wp.int32, "generator": vec3, "extent": vec2, "velocity": vec3, "spin": ft, "window": vec2,
             "translating": wp.int32}
    for name, a in shape_arrays(walls, _np_float(law)).items():
        setattr(st, name, wp.array(np.ascontiguousarray(a), dtype=types[name], device=device))
    return st


def upload_motion(model, index: int, velocity, spin: float, window) -> None:
    """Set wall ``index``'s motion in place (the host copy and the device arrays, whose addresses a
    recorded step keeps)."""
    if not model.law.moving_walls:
        raise ConfigError("wall.moving", False, "a wall built with moving=True (or a motion) to be set moving")
    if not 0 <= index < len(model.walls):
        raise ConfigError("wall", index, f"0 .. {len(model.walls) - 1}")
    w = model.walls[index]
    w.velocity, w.spin, w.window = check_motion(velocity, spin, window)
    fresh = shape_arrays(model.walls, _np_float(model.law))
    for name in ("velocity", "spin", "window", "translating"):
        getattr(model.wall_shape, name).assign(fresh[name])


def device_gaps(model, x, r, t: float = 0.0):
    """``gaps`` evaluated by the device's ``wall_gap`` (``kernels/walls.py``) for positions x relative to
    the model's origin: (d, n, v_w, w_w) as NumPy arrays."""
    import warp as wp

    from ..kernels.walls import make_gap_kernel

    law, dev = model.law, model.device
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    np_ft = _np_float(law)
    x = np.atleast_2d(np.asarray(x, dtype=np_ft))
    r = np.broadcast_to(np.asarray(r, dtype=np_ft), (len(x),)).copy()
    shape = (len(x), model.wall_count)
    outs = [wp.zeros(shape, dtype=ft, device=dev)] + [wp.zeros(shape, dtype=vec3, device=dev) for _ in range(3)]
    wp.launch(make_gap_kernel(law), dim=shape,
              inputs=[wp.array(x, dtype=vec3, device=dev), wp.array(r, dtype=ft, device=dev), model.wall_point,
                      model.wall_normal, model.wall_shape, ft(t), *outs], device=dev)
    return tuple(o.numpy().astype(float) for o in outs)


def mesh(walls: list[Wall], t: float, size: float, origin=None):
    """Every wall's ``surface`` at time t in one triangle mesh: (points (P, 3) in world coordinates, with
    ``origin`` added, triangles (T, 3))."""
    pts, tris = [], []
    base = 0
    for w in walls:
        p, tri = surface(w, t, size)
        pts.append(p)
        tris.append(tri + base)
        base += len(p)
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    p = np.concatenate(pts)
    if origin is not None:
        p = p + np.asarray(origin, float)
    return p, np.concatenate(tris)
