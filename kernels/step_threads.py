"""The threaded one-kernel step: ``pair_threads``, ``step_one_kernel.pair_step`` on several CPU threads,
each on its own slab of particles, bitwise the one-thread result for any number of threads and any
partition (``tests/test_threads.py``).  The host side (partition, balancing, the threads) is
``rollsim/engine/threads.py``.
"""

import functools

import warp as wp

from .contact_law import make_contact_law
from .integrate import make_motion_struct
from .neighbours import finish_step
from .primitives import index_hint, is_moving, make_deferred_struct, share_vector
from .rows import make_row_functions
from .walls import make_wall_shape_struct
from .step_one_kernel import model_inputs, state_inputs
from .sync import cycles, spin_barrier


@functools.cache
def make_threaded_step(law):
    """``pair_threads`` specialised for ``law`` (a ``ContactLaw`` with particle pairs)."""
    ft = law.float_type
    cl = make_contact_law(law)
    vec3 = cl.vec3
    PairParams = cl.PairParams
    rf = make_row_functions(law)
    row_pass_threaded, take_step, still = rf.row_pass_threaded, rf.take_step, rf.still
    Share = share_vector(law)
    Motion = make_motion_struct(law)
    WallShape = make_wall_shape_struct(law)
    Deferred = make_deferred_struct(law)

    @wp.kernel(enable_backward=False, module="unique")
    def pair_threads(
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
        outputs: int,  # on the last of the ``steps``
        thread: int,
        threads: int,
        members: wp.array(dtype=wp.int32),  # every thread's particles, each thread's in index order
        first: int,  # this thread's: members[first .. end - 1]
        end: int,
        steps: int,
        yield_fn: wp.int64,  # ``sync.spin_barrier``: the address of sched_yield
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
        removed_out: wp.array(dtype=wp.int32),  # this thread's count
        deferred: Deferred,
        sync: wp.array(dtype=wp.int64),
        done_out: wp.array(dtype=wp.int32),
        busy_out: wp.array(dtype=wp.int64),  # this thread's ticks in phases 1 and 2 (barrier waits not counted)
    ):
        """``pair_step`` on thread ``thread`` of ``threads``, each on its own particles (``members[first ..
        end - 1]``, in index order: a slab of the domain; launched once per thread, dim 1: the steps loop
        here, ``sync.spin_barrier`` between their phases), for up to ``steps`` steps: it stops before a
        step that needs a list rebuild (the host rebuilds) and writes the steps done to ``done_out``
        (thread 0).  Per step:

        1. each thread runs ``pair_step``'s particle loop over its particles, except that a *deferred*
           particle (``Deferred.defer``: a row of another thread's particle lists it,
           ``neighbours.mark_deferred``) receives its mirror shares in per-contact slots and does not
           step yet: it keeps its own sums in ``share``.  Every other particle steps as in
           ``pair_step``: its shares all came from its own thread, in owner order, and no other thread
           reads its state (only the owner of a pair reads the partner, and another thread's owner
           makes the partner deferred).
        2. after the barrier, each thread steps its deferred particles: mirror shares summed from the
           slots in owner order (``Deferred.head`` / ``link``), then its own sums, as ``pair_step``
           adds them.
        3. after a second barrier thread 0 ends the step (``neighbours.finish_step``); a third lets every
           thread read the rebuild flag.

        Every contact is evaluated by the same owner from the same (not yet stepped) partner state and
        every sum is taken in the same order as in ``pair_step``, so the result is bitwise the one-thread
        result for any number of threads and any partition (``tests/test_threads.py``): the host may
        move work between the threads by their measured times (``busy_out``) without changing a bit."""
        rnd = int(0)
        done = int(0)
        busy = wp.int64(0)
        for s in range(steps):
            if s > 0 and motion.rebuild[0] != 0:
                break  # this step begins with a list rebuild: the host's
            out = int(0)
            if outputs != 0 and s == steps - 1:
                out = 1
            tick = cycles()
            for q in range(first, end):
                i = index_hint(members[q])
                if not still(particle_flags, i, out, particle_f_out, particle_t_out, contact_count_out,
                             particle_e_out):
                    own_f, own_t, own_e, count = row_pass_threaded(
                        particle_radius, particle_rolling_inertia, particle_material, wall_point, wall_normal,
                        wall_material, wall_shape, material_count, pair_params, particle_flags, contact_id, contact_touch,
                        contact_shear, contact_roll, deferred, max_overlap, motion, out, i)
                    if deferred.defer[i] != wp.int8(0):  # its own sums wait in share until the barrier
                        share[i] = Share(own_f[0], own_f[1], own_f[2], own_t[0], own_t[1], own_t[2], own_e,
                                         ft(count))
                    else:
                        got = share[i]
                        share[i] = Share()
                        take_step(i, got, own_f, own_t, own_e, count, out, particle_f_out, particle_t_out,
                                  contact_count_out, particle_e_out, motion, domain_lo, domain_hi, particle_flags,
                                  contact_id, removed_out)
            busy += cycles() - tick
            if spin_barrier(sync, threads, rnd, yield_fn) != 0:
                return
            rnd += 1
            tick = cycles()
            for q in range(first, end):
                i = index_hint(members[q])
                if deferred.defer[i] != wp.int8(0):
                    if is_moving(particle_flags[i]):
                        got = Share()
                        c = deferred.head[i]
                        while c >= 0:
                            part = deferred.share[c]
                            if part[7] != ft(0.0):  # a contact this step
                                got = got + part
                                deferred.share[c] = Share()
                            c = deferred.link[c]
                        own = share[i]
                        share[i] = Share()
                        take_step(i, got, vec3(own[0], own[1], own[2]), vec3(own[3], own[4], own[5]), own[6],
                                  int(own[7]), out, particle_f_out, particle_t_out, contact_count_out,
                                  particle_e_out, motion, domain_lo, domain_hi, particle_flags, contact_id,
                                  removed_out)
            busy += cycles() - tick
            if spin_barrier(sync, threads, rnd, yield_fn) != 0:
                return
            rnd += 1
            if thread == 0:
                finish_step(motion.rebuild, motion.step)
            if spin_barrier(sync, threads, rnd, yield_fn) != 0:
                return
            rnd += 1
            done += 1
        busy_out[0] = busy
        if thread == 0:
            done_out[0] = done

    return pair_threads


def deferred_struct(law, state):
    """The ``Deferred`` of this state (arrays by reference; ``partner`` is the state's ``share``)."""
    d = make_deferred_struct(law)()
    d.defer, d.slot, d.head, d.link, d.share = (state.defer, state.defer_slot, state.defer_head, state.defer_link,
                                                state.defer_share)
    d.partner = state.share
    return d


def launch_pair_threads(law, model, state, adv, deferred, *, thread: int, threads: int, members, first: int,
                        end: int, steps: int, outputs: bool, yield_fn: int, removed, sync, done, busy,
                        max_overlap: float):
    """One thread's launch of ``pair_threads`` (dim 1: the steps loop in the kernel)."""
    wp.launch(make_threaded_step(law), dim=1, device=model.device,
              inputs=[*model_inputs(law, model, max_overlap), int(outputs), thread, threads, members, first, end, steps, yield_fn,
                      *state_inputs(state, adv), removed, deferred, sync, done, busy])
