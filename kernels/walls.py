"""Wall geometry, in one place: for each primitive, a sphere's overlap on it, the contact normal, and
the wall's surface velocity and angular velocity at the contact (``make_wall_functions``).

Primitives (``Model.wall_*``; a wall's ``kind`` in ``WallShape``):

* **plane** (kind 0) through p with unit normal n, one-sided (particles live on the side n points to):

      d = R - (x - p).n,      normal n,      contact point c = x - ((x - p).n) n

* **frustum** (kind 1): the surface of revolution about the axis through p along the unit vector a
  (``wall_normal`` holds a) whose generator, in the half-plane (s, rho) of axial and radial
  coordinates, is the segment from (0, r0) along (cos alpha, sin alpha) for lambda in
  [lambda_lo, lambda_hi]: a cylinder (alpha = 0, radius r0, axial extent [lambda_lo, lambda_hi];
  infinite with lambda = -+1e30), or a cone frustum (a funnel's inside; radius r0 + lambda sin alpha
  at s = lambda cos alpha).  It is a shell of zero thickness, touched from whichever side the sphere
  is on (inside a tube or a drum, outside a rod).  With s = (x - p).a, the radial vector
  rho e = x - p - s a,

      lambda* = clamp((s cos alpha + (rho - r0) sin alpha), lambda_lo, lambda_hi)
      c = p + (lambda* cos alpha) a + (r0 + lambda* sin alpha) e       (the closest point of the shell)
      d = R - |x - c|,        normal (x - c) / |x - c|                  (from the wall to the sphere)

  so that beyond a rim the contact is with the rim's edge (the normal turns round it), as a lifted
  tube's lower edge touches the grains it passes.  On the axis (rho = 0) e is any unit vector normal
  to a (every point of the circle is equally close).

The contact law treats every wall contact as a flat one at c: R* = R (LIGGGHTS' mesh walls do the
same).  For a sphere of radius R inside a cylinder of radius R_c, Hertz's effective radius would be
R R_c / (R_c - R): 1.05 R at R_c = 20 R.

**Motion** (``ContactLaw.moving_walls`` only; each wall's translation velocity V and spin Omega, on
during [t_on, t_off)): at time t the wall's point is

      p(t) = p0 + V clamp(t - t_on, 0, t_off - t_on)

(closed in t = step dt, so that a resumed run puts the wall where the uninterrupted one has it), and
while on, the surface at c moves with

      v_w = V + Omega a x (c - p(t)),         w_w = Omega a     (a plane: a = n, a turntable)

which enter the contact as the partner's velocity and angular velocity (``contact_law.contact_pair``:
v_rel = v_i + w_i x (-a_i n) - v_w, the rolling w_i - w_w), so that a grain carried by the wall
without slip or rolling feels neither friction nor rolling resistance.

**Lists.**  A translating wall is listed in every row (its distance changes without any particle
moving, which the displacement trigger does not see); any other wall when the sphere is within the
skin (``wall_listed``).  Without ``ContactLaw.shaped_walls`` and ``moving_walls`` (planes that do
not move: every scene before these walls) none of this is compiled and a wall entry is the plane's
two lines.
"""

import collections
import functools

import warp as wp

KIND_PLANE = 0
KIND_FRUSTUM = 1
# the extent of an infinite cylinder and the end of an open window: finite in float32, and clamping a
# finite lambda or t to it changes no bit
OPEN = 1.0e30


@functools.cache
def make_wall_shape_struct(law):
    """``WallShape``: what a wall has beyond a plane's point and normal (one array entry per wall):
    ``kind`` (``KIND_*``), ``generator`` (r0, cos alpha, sin alpha), ``extent`` (lambda_lo, lambda_hi),
    ``velocity`` V [m/s], ``spin`` Omega [rad/s], ``window`` (t_on, t_off) [s], ``translating`` (1: V
    is not zero; listed in every row).  Unset (empty arrays) for a law with neither wall option."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    vec2 = wp.types.vector(2, ft)

    @wp.struct
    class WallShape:
        kind: wp.array(dtype=wp.int32)
        generator: wp.array(dtype=vec3)
        extent: wp.array(dtype=vec2)
        velocity: wp.array(dtype=vec3)
        spin: wp.array(dtype=ft)
        window: wp.array(dtype=vec2)
        translating: wp.array(dtype=wp.int32)

    return WallShape


WallFunctions = collections.namedtuple("WallFunctions", "wall_gap wall_listed wall_time")


@functools.cache
def make_wall_functions(law) -> WallFunctions:
    """The wall functions specialised for ``law``.

    ``wall_gap(wall_point, wall_normal, shape, w, x, R, t)`` -> (d, n, v_w, w_w): the overlap (> 0 in
    contact), the unit normal from the wall to the sphere, and the wall's surface velocity and angular
    velocity (zero without ``moving_walls``).  ``wall_listed(..., skin)``: whether a row lists wall w.
    ``wall_time(step, dt)``: the time a step takes the walls' motion at, its start (0 without motion)."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    WallShape = make_wall_shape_struct(law)
    shaped = law.shaped_walls
    moving = law.moving_walls

    @wp.func
    def travel(shape: WallShape, w: int, t: ft):
        """(displacement of the wall's point since t_on, whether its motion is on at t)."""
        win = shape.window[w]
        on = t >= win[0] and t < win[1]
        return shape.velocity[w] * wp.clamp(t - win[0], ft(0.0), win[1] - win[0]), on

    @wp.func
    def radial_unit(rel: vec3, a: vec3, s: ft):
        """(rho, e): the distance from the axis and the radial unit vector (any normal to a on the axis)."""
        rad = rel - s * a
        rho = wp.length(rad)
        e = vec3(ft(0.0), ft(0.0), ft(0.0))
        if rho > ft(0.0):
            e = rad / rho
        else:
            # the coordinate axis along a's smallest component (the first of equals) is not parallel to a
            h = vec3(ft(1.0), ft(0.0), ft(0.0))
            if wp.abs(a[0]) > wp.abs(a[1]) or wp.abs(a[0]) > wp.abs(a[2]):
                h = vec3(ft(0.0), ft(0.0), ft(1.0))
                if wp.abs(a[1]) <= wp.abs(a[2]):
                    h = vec3(ft(0.0), ft(1.0), ft(0.0))
            e = wp.normalize(wp.cross(a, h))
        return rho, e

    @wp.func
    def wall_time(step: wp.array(dtype=wp.int64), dt: ft):
        t = ft(0.0)
        if wp.static(moving):
            t = ft(step[0]) * dt
        return t

    @wp.func
    def plane_gap(x: vec3, rel: vec3, a: vec3, r: ft):
        """(d, c) of a plane: the overlap R - (x - p).n and the contact point x - ((x - p).n) n."""
        h = wp.dot(rel, a)
        return r - h, x - h * a

    @wp.func
    def wall_gap(wall_point: wp.array(dtype=vec3), wall_normal: wp.array(dtype=vec3), shape: WallShape, w: int,
                 x: vec3, r: ft, t: ft):
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        a = wall_normal[w]
        p = wall_point[w]
        vs = zero
        ws = zero
        on = bool(False)
        if wp.static(moving):
            dp, on = travel(shape, w, t)
            p = p + dp
        rel = x - p
        d = ft(0.0)
        n = a
        c = x
        if wp.static(shaped):
            if shape.kind[w] == KIND_FRUSTUM:
                s = wp.dot(rel, a)
                rho, e = radial_unit(rel, a, s)
                g = shape.generator[w]
                ext = shape.extent[w]
                lam = wp.clamp(s * g[1] + (rho - g[0]) * g[2], ext[0], ext[1])
                c = p + (lam * g[1]) * a + (g[0] + lam * g[2]) * e
                delta = x - c
                dist = wp.length(delta)
                d = r - dist
                if dist > ft(0.0):
                    n = delta / dist
            else:
                d, c = plane_gap(x, rel, a, r)
        else:
            d, c = plane_gap(x, rel, a, r)
        if wp.static(moving):
            if on:
                om = shape.spin[w]
                vs = shape.velocity[w] + om * wp.cross(a, c - p)
                ws = om * a
        return d, n, vs, ws

    @wp.func
    def wall_listed(wall_point: wp.array(dtype=vec3), wall_normal: wp.array(dtype=vec3), shape: WallShape, w: int,
                    x: vec3, r: ft, t: ft, skin: ft):
        listed = bool(False)
        if wp.static(moving):
            listed = shape.translating[w] != 0
        if not listed:
            d, n, vs, ws = wall_gap(wall_point, wall_normal, shape, w, x, r, t)
            listed = d > -skin
        return listed

    return WallFunctions(wall_gap, wall_listed, wall_time)


@functools.cache
def make_gap_kernel(law):
    """``wall_gaps``: ``wall_gap`` of every (particle, wall) at time t into (N, W) arrays, the device's
    geometry as the contact kernels see it (``tests/test_walls.py`` holds it to the NumPy reference
    ``rollsim.engine.walls.gaps``)."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    WallShape = make_wall_shape_struct(law)
    wall_gap = make_wall_functions(law).wall_gap

    @wp.kernel(enable_backward=False, module="unique")
    def wall_gaps(x: wp.array(dtype=vec3), r: wp.array(dtype=ft), wall_point: wp.array(dtype=vec3),
                  wall_normal: wp.array(dtype=vec3), shape: WallShape, t: ft, d_out: wp.array2d(dtype=ft),
                  n_out: wp.array2d(dtype=vec3), v_out: wp.array2d(dtype=vec3), w_out: wp.array2d(dtype=vec3)):
        i, w = wp.tid()
        d, n, vs, ws = wall_gap(wall_point, wall_normal, shape, w, x[i], r[i], t)
        d_out[i, w] = d
        n_out[i, w] = n
        v_out[i, w] = vs
        w_out[i, w] = ws

    return wall_gaps
