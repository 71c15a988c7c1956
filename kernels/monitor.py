"""Per-step bookkeeping on the device: the step counter and the tracked-particle monitor.

The monitor follows one particle (the ball of the ball-on-plate scene) with no
host round trip: it accumulates the summary statistics every step, exactly, and
writes a time-series row every ``record_every`` steps into a preallocated buffer.

Along a rolling direction e on a wall with normal n through the point p (rolling axis a = n x e):
    s = (x - x0).e,  v = v.e,  w = omega.a,
    slip = v - w l      the velocity of the ball's material point at the contact, with the lever arm
                        l = R - d/2 at which the contact forces act (d = R - (x - p).n the overlap;
                        l = R off the wall): pure rolling is slip = 0, i.e. v = w l
    slip_r = v - w R    the same at the undeformed radius (a rolling ball keeps slip_r = w d/2)
Statistics (float64 ``stats`` array, indices below):
    T_ROLL     the first t at which the contact point comes to rest: |slip| < slip_tol, or slip changes
               sign within a step (then the zero crossing, interpolated linearly in the step:
               t - dt slip / (slip - slip_prev)); -1 if never.  The tangential spring does not hold the
               point at rest at once (it overshoots and rings about slip = 0), so waiting for |slip| < tol
               would report a later zero of that ringing, not the end of sliding.
    LAST_SLIP  slip at the previous step (internal)
    MAX_DISP   max |x - x0|
    LAST_MOVE  last t with |v| >= stop_tol or |w R| >= stop_tol (-1 if never)
    REVERSALS  number of sign changes of v, counting only steps with |v| >= stop_tol
    LAST_SIGN  sign of v at the last such step (internal)
Row layout of ``series`` (float64): t, s, v, w, slip, x, y, z, vx, vy, vz, wx, wy, wz, qx, qy, qz, qw, slip_r.
"""


import functools

import warp as wp

from .contact_law import ContactLaw

T_ROLL, MAX_DISP, LAST_MOVE, REVERSALS, LAST_SIGN, LAST_SLIP = range(6)
STATS_SIZE = 6
SERIES_COLUMNS = ("t", "s", "v", "omega", "slip", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "qx", "qy", "qz", "qw",
                  "slip_r")


@wp.kernel(enable_backward=False)
def advance_step(
    # State out:
    step: wp.array(dtype=wp.int64),
):
    """step[0] += 1 (the device-side step counter; time t = step dt)."""
    step[0] = step[0] + wp.int64(1)


@functools.cache
def make_monitor_kernel(law: ContactLaw, advance: bool = False):
    """The monitor kernel; ``advance``: it also does ``advance_step`` first (one launch fewer per step,
    for a scene whose step is otherwise a single kernel: the ball on the plate)."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(dtype=ft)

    @wp.kernel(enable_backward=False, module="unique")
    def monitor(
        # Model:
        index: int,
        radius: wp.float64,
        x0: wp.vec3d,
        e: wp.vec3d,
        axis: wp.vec3d,
        normal: wp.vec3d,
        plane_offset: wp.float64,
        dt: wp.float64,
        slip_tol: wp.float64,
        stop_tol: wp.float64,
        record_every: wp.int64,
        # State in:
        particle_x: wp.array(dtype=vec3),
        particle_v: wp.array(dtype=vec3),
        particle_omega: wp.array(dtype=vec3),
        particle_q: wp.array(dtype=quat),
        # State out:
        step: wp.array(dtype=wp.int64),  # read; advanced first with ``advance``
        # Out:
        stats: wp.array(dtype=wp.float64),
        series: wp.array2d(dtype=wp.float64),
    ):
        if wp.static(advance):
            step[0] = step[0] + wp.int64(1)
        n = step[0]
        t = wp.float64(n) * dt
        xf = particle_x[index]
        vf = particle_v[index]
        x = wp.vec3d(wp.float64(xf[0]), wp.float64(xf[1]), wp.float64(xf[2]))
        v3 = wp.vec3d(wp.float64(vf[0]), wp.float64(vf[1]), wp.float64(vf[2]))
        w3 = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
        q = wp.vec4d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), wp.float64(1.0))
        if wp.static(law.rotation):
            wf = particle_omega[index]
            w3 = wp.vec3d(wp.float64(wf[0]), wp.float64(wf[1]), wp.float64(wf[2]))
        if wp.static(law.quaternion):
            qf = particle_q[index]
            q = wp.vec4d(wp.float64(qf[0]), wp.float64(qf[1]), wp.float64(qf[2]), wp.float64(qf[3]))
        s = wp.dot(x - x0, e)
        v = wp.dot(v3, e)
        w = wp.dot(w3, axis)
        d = radius - (wp.dot(x, normal) - plane_offset)  # overlap with the wall (p.n = plane_offset)
        lever = radius
        if d > wp.float64(0.0):
            lever = radius - wp.float64(0.5) * d
        slip = v - w * lever
        if stats[T_ROLL] < wp.float64(0.0):
            prev = stats[LAST_SLIP]
            if wp.abs(slip) < slip_tol:
                stats[T_ROLL] = t
            elif n > wp.int64(0) and ((prev > wp.float64(0.0) and slip < wp.float64(0.0)) or
                                      (prev < wp.float64(0.0) and slip > wp.float64(0.0))):
                stats[T_ROLL] = t - dt * slip / (slip - prev)
        stats[LAST_SLIP] = slip
        stats[MAX_DISP] = wp.max(stats[MAX_DISP], wp.length(x - x0))
        if wp.abs(v) >= stop_tol or wp.abs(w * radius) >= stop_tol:
            stats[LAST_MOVE] = t
        if wp.abs(v) >= stop_tol:
            sgn = wp.float64(1.0)
            if v < wp.float64(0.0):
                sgn = wp.float64(-1.0)
            if stats[LAST_SIGN] != wp.float64(0.0) and sgn != stats[LAST_SIGN]:
                stats[REVERSALS] = stats[REVERSALS] + wp.float64(1.0)
            stats[LAST_SIGN] = sgn
        if n % record_every == wp.int64(0):
            row = int(n / record_every)
            if row < series.shape[0]:
                series[row, 0] = t
                series[row, 1] = s
                series[row, 2] = v
                series[row, 3] = w
                series[row, 4] = slip
                for k in range(3):
                    series[row, 5 + k] = x[k]
                    series[row, 8 + k] = v3[k]
                    series[row, 11 + k] = w3[k]
                for k in range(4):
                    series[row, 14 + k] = q[k]
                series[row, 18] = v - w * radius

    return monitor
