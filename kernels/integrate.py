"""Semi-implicit (symplectic) Euler time integration of spheres.

    v <- v + dt (F / m + g)          x <- x + dt v
    w <- w + dt T / I                q <- exp(w dt / 2) q     (then normalised)

(Hairer, Lubich & Wanner 2006, sec. I.1.2: the symplectic Euler method; for a sphere
I is isotropic, so the world-frame angular velocity needs no gyroscopic term.)
The orientation update is the exact rotation by |w| dt about w for the new w,
applied on the left (world frame), which keeps q a unit quaternion up to
rounding; it is renormalised every step.  Fixed or inactive particles are not
moved.  Angular arrays are present only when the law has rotation.

Verlet trigger (with particle pairs): a particle more than skin/2 from its position at the last
list rebuild (minimum image) requests a rebuild for the next step (``neighbours.py``).

The update runs inside the last force kernel of the step (``forces.py``, ``advance``), right
after the particle's force and torque are summed.

Blow-up guard (every step, a few flops per particle): a particle whose new position or
velocity is not finite sets ``overflow[0] = FAULT_NONFINITE``; one that moves more than
half its radius in a step (|v| dt > R/2: beyond that contacts are detected too late to
be resolved, the mark of an unstable step or an impact too fast for dt) sets
``FAULT_SPEED``.  Either records the particle and the step in ``fault`` (the first one
on the CPU device) and the host stops the run (``Solver.check``).
"""


import functools

import warp as wp

from .contact_law import ContactLaw
from .forces import FLAG_ACTIVE, FLAG_FIXED, make_geometry

FAULT_NONFINITE = 3
FAULT_SPEED = 4
MAX_STEP_OVER_RADIUS = 0.5  # |v| dt / R that stops a run


@functools.cache
def make_advance(law: ContactLaw):
    """``advance(i, f, t, ...)``: one step of particle i under force f and torque t (the equations
    above).  Called at the end of the last force kernel of a step (``forces.py``): the forces go
    from registers to the update, with no extra launch and no second pass over the particles."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(dtype=ft)
    separation = make_geometry(law)

    @wp.func
    def advance(
        i: int,
        f: vec3,
        t: vec3,
        particle_radius: wp.array(dtype=ft),
        particle_inv_mass: wp.array(dtype=ft),
        particle_inv_inertia: wp.array(dtype=ft),
        gravity: vec3,
        dt: ft,
        max_step: ft,
        particle_x: wp.array(dtype=vec3),
        particle_v: wp.array(dtype=vec3),
        particle_omega: wp.array(dtype=vec3),
        particle_q: wp.array(dtype=quat),
        step: wp.array(dtype=wp.int64),
        overflow: wp.array(dtype=wp.int32),
        fault: wp.array(dtype=wp.int64),
        x_ref: wp.array(dtype=vec3),
        half_skin_sq: ft,
        box_len: vec3,
        rebuild: wp.array(dtype=wp.int32),
    ):
        v = particle_v[i] + dt * (f * particle_inv_mass[i] + gravity)
        particle_v[i] = v
        x = particle_x[i] + dt * v
        particle_x[i] = x
        if wp.static(law.pairs):
            u = separation(x, x_ref[i], box_len)
            if wp.dot(u, u) > half_skin_sq:
                rebuild[1] = 1  # moved more than skin/2 since the lists were built: rebuild next step
        reach = max_step * particle_radius[i]
        if not (wp.dot(v, v) * dt * dt <= reach * reach):
            if overflow[0] < FAULT_NONFINITE:
                code = FAULT_SPEED
                if not (wp.isfinite(x[0]) and wp.isfinite(x[1]) and wp.isfinite(x[2]) and wp.isfinite(v[0])
                        and wp.isfinite(v[1]) and wp.isfinite(v[2])):
                    code = FAULT_NONFINITE
                overflow[0] = code
                fault[0] = wp.int64(i)
                fault[1] = step[0]
        if wp.static(law.rotation):
            w = particle_omega[i] + dt * particle_inv_inertia[i] * t
            particle_omega[i] = w
            angle = wp.length(w) * dt
            q = particle_q[i]
            if angle > ft(0.0):
                dq = wp.quat_from_axis_angle(w / wp.length(w), angle)
                q = wp.normalize(dq * q)
            particle_q[i] = q

    return advance


def advance_inputs(law: ContactLaw, model, state, gravity, dt) -> list:
    """The arguments of ``advance`` after f and t, in order (appended to the fused kernels' inputs)."""
    return [model.particle_radius, model.particle_inv_mass, model.particle_inv_inertia, gravity, law.float_type(dt),
            law.float_type(model.max_step), state.particle_x, state.particle_v, state.particle_omega,
            state.particle_q, state.step, state.overflow, state.fault, state.x_ref,
            law.float_type((0.5 * model.skin) ** 2), model.grid.length, state.rebuild]
