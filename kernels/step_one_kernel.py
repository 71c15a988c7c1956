"""The one-kernel step of a sequential device (one CPU thread): ``pair_step``, the whole step of every
particle in one launch, over owner rows (``neighbours.py``: each pair only in the row that evaluates
it).  Each particle evaluates its owned contacts, adds the partner's share to the partner's ``share``
(a partner of higher index, not yet stepped) and takes its own step at once.  No per-entry arrays, no
second pass; bitwise the two-pass step (``step_two_pass.py``).
"""

import functools

import warp as wp

from .contact_law import make_contact_law
from .integrate import make_motion_struct
from .neighbours import finish_step
from .primitives import MAX_OVERLAP, index_hint, share_vector
from .rows import make_row_functions
from .walls import make_wall_shape_struct


@functools.cache
def make_one_kernel_step(law):
    """``pair_step`` specialised for ``law`` (a ``ContactLaw`` with particle pairs)."""
    ft = law.float_type
    cl = make_contact_law(law)
    vec3 = cl.vec3
    PairParams = cl.PairParams
    rf = make_row_functions(law)
    row_pass, take_step, still = rf.row_pass, rf.take_step, rf.still
    Share = share_vector(law)
    Motion = make_motion_struct(law)
    WallShape = make_wall_shape_struct(law)

    @wp.kernel(enable_backward=False, module="unique")
    def pair_step(
        # Model:
        particle_radius: wp.array(dtype=ft),
        particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32),
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        wall_shape: WallShape,  # the walls beyond planes and their motion (``walls.py``; unset without)
        material_count: int,
        pair_params: wp.array(dtype=PairParams),
        max_overlap: ft,
        domain_lo: vec3,
        domain_hi: vec3,
        # In:
        # 0: no step outputs (force, torque, contacts, elastic energy keep the values of the last step that
        # wrote them) and no elastic energy; the step loop asks for them on the steps after which they are read
        outputs: int,
        # State out:
        particle_flags: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32),
        contact_touch: wp.array2d(dtype=wp.int8),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        share: wp.array(dtype=Share),  # the mirror shares owners scatter to their partners (zero between steps)
        particle_f_out: wp.array(dtype=vec3),
        particle_t_out: wp.array(dtype=vec3),
        contact_count_out: wp.array(dtype=wp.int32),
        particle_e_out: wp.array(dtype=ft),
        motion: Motion,  # the integration (``integrate.Motion``: x, v, omega, q in and out, dt, the guards)
        removed_out: wp.array(dtype=wp.int32),
    ):
        """The one-kernel step of a sequential device (one CPU thread): particles in index order, each
        evaluates the contacts it owns, adds the partner's share (-F, (-a_j n) x F_t - M, half the
        energy, one contact: a ``Share`` vector) to the partner's ``share`` (a partner j > i, not yet stepped: its share
        sums come in owner order, which is the order of its row), then takes its own step at once: its
        force is complete, since every pair it does not own has a lower-index owner, already done, and
        no later particle reads its state (the pairs it is in with them are its own, already evaluated).
        Sum order, bitwise that of the two-pass ``assemble_advance``: F_i = (mirror shares in row order) +
        (owned entries in row order).  Correct only when particles run in index order, one at a time:
        never launched on a parallel device or split over threads (``pair_threads`` is the threaded
        form).  Touch flags: only the owned entries' (the mirror entries' are the two-pass step's,
        rewritten by its every pass 1).  The last particle also ends the step
        (``neighbours.finish_step``: the rebuild flags, the step counter)."""
        i = index_hint(wp.tid())
        if not still(particle_flags, i, outputs, particle_f_out, particle_t_out, contact_count_out, particle_e_out):
            own_f, own_t, own_e, count = row_pass(
                particle_radius, particle_rolling_inertia, particle_material, wall_point, wall_normal, wall_material,
                wall_shape, material_count, pair_params, particle_flags, contact_id, contact_touch, contact_shear, contact_roll,
                share, max_overlap, motion, outputs, i)
            got = share[i]
            share[i] = Share()
            take_step(i, got, own_f, own_t, own_e, count, outputs, particle_f_out, particle_t_out, contact_count_out,
                      particle_e_out, motion, domain_lo, domain_hi, particle_flags, contact_id, removed_out)
        if i == particle_flags.shape[0] - 1:  # the last particle of the step (they run in order): its end
            finish_step(motion.rebuild, motion.step)

    return pair_step


def model_inputs(law, model, max_overlap: float) -> list:
    """The ``# Model`` arguments of ``pair_step`` and ``step_threads.pair_threads``."""
    g = model.grid
    return [model.particle_radius, model.particle_rolling_inertia, model.particle_material, model.wall_point,
            model.wall_normal, model.wall_material, model.wall_shape, model.material_count, model.pair_params,
            law.float_type(max_overlap), g.lo, g.hi]


def state_inputs(state, motion) -> list:
    """The ``# State out`` arguments of ``pair_step`` and ``step_threads.pair_threads``, up to ``motion``
    (the step's ``integrate.Motion``)."""
    return [state.particle_flags, state.contact_id, state.contact_touch, state.contact_shear, state.contact_roll,
            state.share, state.particle_f, state.particle_t, state.contact_count, state.particle_e, motion]


def launch_one_kernel_step(law, model, state, adv, record: bool = False, outputs: bool = True,
                           max_overlap: float = MAX_OVERLAP) -> list:
    """``pair_step`` over all particles, in index order, on a CPU device (``adv``: the step's
    ``integrate.Motion``); ``record``: return the ``wp.Launch`` to replay instead."""
    if not wp.get_device(model.device).is_cpu:
        raise ValueError("the one-kernel pair step runs all particles in order on a CPU device")
    return [wp.launch(make_one_kernel_step(law), dim=model.particle_count,
                      inputs=[*model_inputs(law, model, max_overlap), int(outputs), *state_inputs(state, adv), state.removed],
                      device=model.device, record_cmd=record)]
