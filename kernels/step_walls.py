"""The step of a scene without particle pairs (walls only, e.g. the ball on the plate): one kernel,
``wall_step``, with each particle's wall contacts and then its step.

The particles are independent, so each keeps a slot per wall it touches: a contact that persists keeps
its slot and springs, one that opens frees it, a new one takes the first free slot from zero springs;
no free slot sets ``overflow[0] = 1`` (never silent).
"""

import functools

import warp as wp

from .contact_law import make_contact_law
from .integrate import MAX_STEP_OVER_RADIUS, make_advance, make_motion_struct, motion
from .primitives import MAX_OVERLAP, SLOT_FREE, is_moving, wall_key
from .rows import make_row_functions
from .walls import make_wall_functions, make_wall_shape_struct


@functools.cache
def make_wall_step(law):
    """``wall_step`` specialised for ``law`` (a ``ContactLaw`` without particle pairs)."""
    ft = law.float_type
    cl = make_contact_law(law)
    vec3 = cl.vec3
    PairParams = cl.PairParams
    contact_energy = cl.contact_energy
    rf = make_row_functions(law)
    load_springs, store_springs, set_outputs = rf.load_springs, rf.store_springs, rf.set_outputs
    particle_state, overlap_fault, wall_contact = rf.particle_state, rf.overlap_fault, rf.wall_contact
    advance = make_advance(law)
    Motion = make_motion_struct(law)
    WallShape = make_wall_shape_struct(law)
    wf = make_wall_functions(law)
    wall_gap, wall_time = wf.wall_gap, wf.wall_time

    @wp.func
    def find_slot(contact_id: wp.array2d(dtype=wp.int32), i: int, key: int, k_max: int):
        """The first slot of row i holding ``key`` (-1: none); stops at the first match."""
        found = int(-1)
        for k in range(k_max):
            if contact_id[i, k] == key:
                found = k
                break
        return found

    @wp.func
    def take_slot(contact_id: wp.array2d(dtype=wp.int32), i: int, key: int, k_max: int, overflow: wp.array(dtype=wp.int32)):
        """(slot, fresh): the contact's slot, or a newly taken free one (fresh: its springs start at zero)."""
        slot = find_slot(contact_id, i, key, k_max)
        fresh = False
        if slot < 0:
            fresh = True
            slot = find_slot(contact_id, i, SLOT_FREE, k_max)
            if slot < 0:
                if overflow[0] == 0:
                    overflow[0] = 1
            else:
                contact_id[i, slot] = key
        return slot, fresh

    @wp.kernel(enable_backward=False, module="unique")
    def wall_step(
        # Model:
        particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32),
        wall_count: int,
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        wall_shape: WallShape,  # the walls beyond planes and their motion (``walls.py``; unset without)
        material_count: int,
        pair_params: wp.array(dtype=PairParams),
        max_overlap: ft,
        # State in:
        particle_flags: wp.array(dtype=wp.int32),
        # In:
        first: int,
        # State out:
        contact_id: wp.array2d(dtype=wp.int32),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        particle_f_out: wp.array(dtype=vec3),
        particle_t_out: wp.array(dtype=vec3),
        contact_count_out: wp.array(dtype=wp.int32),
        particle_e_out: wp.array(dtype=ft),
        motion: Motion,  # the integration (``integrate.Motion``: x, v, omega, q in and out, dt, the guards)
    ):
        """Without particle pairs the particles are independent: each one's wall contacts, then its
        step, in one kernel."""
        i = wp.tid() + first  # this launch covers particles first .. first + dim - 1
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        f_sum = zero
        t_sum = zero
        e_sum = ft(0.0)
        count = int(0)
        k_max = contact_id.shape[1]
        if not is_moving(particle_flags[i]):
            set_outputs(particle_f_out, particle_t_out, contact_count_out, particle_e_out, i, zero, zero, 0, ft(0.0))
            return
        xi, vi, wi, ri, mi, inertia_i = particle_state(i, motion.particle_x, motion.particle_v, motion.particle_omega,
                                                       motion.particle_radius, particle_material,
                                                       particle_rolling_inertia)

        t_wall = wall_time(motion.step, motion.dt)  # the step's start (``walls.py``)
        # a slot per wall in contact, found by its key
        for w in range(wall_count):
            d, nw, vw, ww = wall_gap(wall_point, wall_normal, wall_shape, w, xi, ri, t_wall)
            key = wall_key(w)
            if d > ft(0.0):
                if d > max_overlap * ri:
                    overlap_fault(motion.overflow, motion.fault, i, motion.step)
                slot, fresh = take_slot(contact_id, i, key, k_max, motion.overflow)
                if slot >= 0:
                    p = pair_params[material_count * material_count + wall_material[w] * material_count + mi]
                    s, r = load_springs(contact_shear, contact_roll, i, slot, fresh)
                    f, t, s1, r1 = wall_contact(p, nw, d, ri, vi, wi, vw, ww, inertia_i, s, r, motion.dt)
                    e = contact_energy(p, d, ri, s1, r1)
                    f_sum = f_sum + f
                    t_sum = t_sum + t
                    e_sum = e_sum + e
                    store_springs(contact_shear, contact_roll, i, slot, s1, r1)
                    count += 1
            else:
                slot = find_slot(contact_id, i, key, k_max)
                if slot >= 0:
                    contact_id[i, slot] = SLOT_FREE
        set_outputs(particle_f_out, particle_t_out, contact_count_out, particle_e_out, i, f_sum, t_sum, count, e_sum)
        advance(i, f_sum, t_sum, motion)

    return wall_step


def launch_wall_step(law, model, state, gravity, dt, first: int = 0, count: int | None = None,
                     record: bool = False, max_overlap: float = MAX_OVERLAP,
                     max_step: float = MAX_STEP_OVER_RADIUS) -> list:
    """``wall_step`` over particles first .. first + count - 1 (default: all); ``record``: return the
    ``wp.Launch`` to replay instead."""
    dim = model.particle_count - first if count is None else count
    adv = motion(law, model, state, gravity, dt, max_step)
    return [wp.launch(
        make_wall_step(law), dim=dim,
        inputs=[model.particle_rolling_inertia, model.particle_material, model.wall_count, model.wall_point,
                model.wall_normal, model.wall_material, model.wall_shape, model.material_count, model.pair_params,
                law.float_type(max_overlap), state.particle_flags, int(first), state.contact_id,
                state.contact_shear, state.contact_roll, state.particle_f, state.particle_t, state.contact_count,
                state.particle_e, adv],
        device=model.device, record_cmd=record)]
