"""Sleeping particles: the resting regions of a pile are neither integrated nor have their contacts
between resting particles evaluated (the "adaptive sparse contacts" of the Lethe DEM code, per particle
instead of per cell).  Compiled in only with ``ContactLaw.sleep``; without it no line of this module
is in any kernel.

When a particle may sleep.  A moving particle i is *calm* at the end of a step when

    |v_i| < v_s   and   |w_i| R_i < v_s                  (v_s = ``Model.sleep_speed``)

and falls asleep at the end of the step in which it has been calm for S consecutive steps
(S = ``Model.sleep_time`` / dt, at least 1): its v and w are set to zero and it is held where it is.

What a sleeper is.  A particle at rest that is not integrated.  Towards an awake neighbour it is what a
fixed particle at rest is: the row that owns the pair (``rows.owns``: the lower index, as when both
move) evaluates it every step with the sleeper's v = w = 0, the awake neighbour gets its whole force,
and the pair's springs stay in the owner's entry.  A contact between two sleepers, or between a sleeper
and a fixed particle or a wall, is not evaluated: both sides at rest and unmoved, its overlap is
unchanged and every relative velocity is zero, so an evaluation would return the same elastic force,
no damping, and leave the tangential and rolling springs as they are (their increments are v_t dt and
w_rel dt); and neither side is moved by the force.  On the steps whose outputs are read (the energy
guard, frames, the settle check) those contacts are evaluated without storing anything, so the force,
torque, elastic energy and contact count reported are complete.

The approximation.  The residual force on a sleeper is ignored while it sleeps.  The calm window bounds
it: a steady net force F would change the speed by F S dt / m over the window, so |F| < 2 m v_s /
(S dt) (a force oscillating within the window is not bounded this way).

What wakes a sleeper (``wake_on``).  A touching contact with an awake particle j that is new this step
(a grain lands on it or rolls against it), or whose awake side moves at v_s or faster (|v_j| or
|w_j| R_j); and a wall it touches whose surface moves at v_s or faster (``rows.wall_wake``, with
``ContactLaw.moving_walls`` only: a lifted tube, a turning drum).  A woken particle starts from rest with
its springs as they were and needs S calm steps to sleep again.

The same bits on every way of stepping.  A wake request is a 1 written into ``Motion.wake[i]`` by the
row that evaluates the pair (every writer writes the same value), and the sleep state of i changes only
in i's own end-of-step update (``settle_state``), after every row that reads i this step is done: with
owner rows a particle's partners of higher index have not stepped yet and no row of higher index lists
it; in the threaded step a particle that another thread's row lists is deferred to phase 2; in the
two-pass step the update is in pass 2.  So one thread, several threads and the two passes agree, and a
law with ``sleep`` in a scene where nothing is ever calm for S steps gives the bits of a law without it
(``tests/test_sleep.py``).
"""

import collections
import functools

import warp as wp

from .integrate import make_motion_struct
from .primitives import FLAG_ASLEEP, FLAG_FIXED, is_asleep, is_moving

SleepFunctions = collections.namedtuple("SleepFunctions", "fast resting wake_on settle_state")


@functools.cache
def make_sleep_functions(law) -> SleepFunctions:
    """The sleep functions specialised for ``law`` (a ``ContactLaw`` with ``sleep``)."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    Motion = make_motion_struct(law)

    @wp.func
    def fast(v: vec3, w: vec3, r: ft, m: Motion):
        """|v| >= v_s or |w| r >= v_s: not calm."""
        s2 = m.sleep_speed * m.sleep_speed
        return wp.dot(v, v) >= s2 or wp.dot(w, w) * r * r >= s2

    @wp.func
    def resting(flags: wp.int32):
        """A partner that is held at rest: asleep or fixed."""
        return (flags & (FLAG_ASLEEP | FLAG_FIXED)) != 0

    @wp.func
    def wake_on(touching: wp.bool, was: wp.int8, v: vec3, w: vec3, r: ft, sleeper: int, m: Motion):
        """A contact between a sleeper and an awake particle (velocity v, spin w, radius r) wakes the
        sleeper when it touches and is new (``was``: its touch flag before this step) or the awake side
        is not calm."""
        if touching:
            if was == wp.int8(0) or fast(v, w, r, m):
                m.wake[sleeper] = 1

    @wp.func
    def settle_state(i: int, particle_flags: wp.array(dtype=wp.int32), m: Motion):
        """Particle i's end-of-step update: a sleeper with a wake request wakes; an awake particle counts
        its calm steps and falls asleep (v = w = 0) after S of them."""
        fl = particle_flags[i]
        if is_moving(fl):
            if is_asleep(fl):
                if m.wake[i] != 0:
                    m.wake[i] = 0
                    m.particle_calm[i] = 0
                    particle_flags[i] = fl & ~FLAG_ASLEEP
            else:
                zero = vec3(ft(0.0), ft(0.0), ft(0.0))
                w = zero
                if wp.static(law.rotation):
                    w = m.particle_omega[i]
                c = int(0)
                if not fast(m.particle_v[i], w, m.particle_radius[i], m):
                    c = m.particle_calm[i] + 1
                if c >= m.sleep_steps:
                    particle_flags[i] = fl | FLAG_ASLEEP
                    m.particle_v[i] = zero
                    if wp.static(law.rotation):
                        m.particle_omega[i] = zero
                m.particle_calm[i] = c

    return SleepFunctions(fast, resting, wake_on, settle_state)
