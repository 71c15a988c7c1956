"""The per-entry functions every way of stepping shares: a particle's contact inputs, one wall or
pair entry of a row, the touch flags, a row pass over the owned entries, and a particle's step from its
sums (``make_row_functions``, cached per law, returns them as a ``RowFunctions``).

Rows (``neighbours.py``): particle i owns row i of K entries, ``contact_id (N, K)`` (partner keys:
particle ``j >= 0``, wall ``w`` as ``-2 - w``; sorted ascending, ended by ``SLOT_FREE`` = -1), with
per-entry history ``contact_shear``, ``contact_roll`` (vec3) and ``contact_touch`` (int8, 1 while in
contact).  Each contact is evaluated once, by the row that owns it (``owns``: the lower index of two
moving particles; the moving one against a fixed particle or a wall), from the owner's point of view
(n from j to i); the springs live in the owner's entry, and a contact that opens zeroes them (a new
contact starts from zero springs).  The partner receives -F (Newton's third law, bit for bit), the
torque (-a_j n) x F_t - M and half the stored energy: as a ``Share`` vector in the one-kernel steps
(``step_one_kernel.py``, ``step_threads.py``), in its mirror entry in the two-pass step
(``step_two_pass.py``).

Overlap guard: a contact deeper than ``max_overlap`` (default ``MAX_OVERLAP``) of the smaller radius
(of the particle, for a wall) means the particle has gone through much of its partner (an impact too
fast for the stiffness, or a blow-up): it sets ``overflow[0] = FAULT_OVERLAP`` and records the particle
and step in ``fault``, and the host stops the run.
"""

import collections
import functools

import warp as wp

from .contact_law import make_contact_law
from .integrate import make_advance, make_motion_struct
from .neighbours import make_domain_keeper
from .primitives import FAULT_OVERLAP, FLAG_ACTIVE, FLAG_FIXED, SLOT_FREE, is_asleep, is_moving, make_deferred_struct, \
    code_fence, index_hint, make_geometry, share_vector
from .sleep import make_sleep_functions
from .walls import make_wall_functions, make_wall_shape_struct

ROW_FUNCTIONS = ("load_springs", "store_springs", "set_outputs", "particle_state", "overlap_fault", "wall_contact",
                 "owns", "wall_entry", "pair_entry", "update_touch", "moving_partner", "row_pass",
                 "row_pass_threaded", "take_step", "still", "pair_mode", "full_step", "wake_check", "wall_wake")
RowFunctions = collections.namedtuple("RowFunctions", ROW_FUNCTIONS)
RowFunctions.__doc__ = "The shared ``@wp.func`` row functions of one ``ContactLaw`` (``make_row_functions``)."


# the row pass evaluates an owned pair entry in one of two copies chosen by its touch flag (``make_row_pass``);
# False builds the single copy instead, with the same bits: for the benchmark of the split
# (``bench/entry_split.py``) and its test, which clear the factories' caches around it
SPLIT_BY_TOUCH = True


@functools.cache
def make_row_functions(law) -> RowFunctions:
    """The row functions specialised for ``law`` (a ``ContactLaw``)."""
    ft = law.float_type
    cl = make_contact_law(law)
    vec3 = cl.vec3
    PairParams = cl.PairParams
    contact_pair = cl.contact_pair
    contact_energy = cl.contact_energy
    torques = cl.torques
    separation = make_geometry(law)
    advance = make_advance(law)
    Share = share_vector(law)
    Motion = make_motion_struct(law)
    Deferred = make_deferred_struct(law)
    keep_in_domain = make_domain_keeper(law)
    sl = make_sleep_functions(law)
    resting, wake_on, settle_state, check_step = sl.resting, sl.wake_on, sl.settle_state, sl.check_step
    WallShape = make_wall_shape_struct(law)
    wf = make_wall_functions(law)
    wall_gap, wall_time = wf.wall_gap, wf.wall_time

    @wp.func
    def load_springs(contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3), i: int, slot: int,
                     fresh: wp.bool):
        """The shear and rolling springs of a slot (zero for a fresh contact or a law without them)."""
        s = vec3(ft(0.0), ft(0.0), ft(0.0))
        r = vec3(ft(0.0), ft(0.0), ft(0.0))
        if not fresh:
            if wp.static(law.tangential):
                s = contact_shear[i, slot]
            if wp.static(law.rolling_spring):
                r = contact_roll[i, slot]
        return s, r

    @wp.func
    def store_springs(contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3), i: int, slot: int,
                      s: vec3, r: vec3):
        """Write a slot's springs (those the law has)."""
        if wp.static(law.tangential):
            contact_shear[i, slot] = s
        if wp.static(law.rolling_spring):
            contact_roll[i, slot] = r

    @wp.func
    def set_outputs(particle_f_out: wp.array(dtype=vec3), particle_t_out: wp.array(dtype=vec3),
                    contact_count_out: wp.array(dtype=wp.int32), particle_e_out: wp.array(dtype=ft), i: int,
                    f: vec3, t: vec3, count: int, e: ft):
        """A particle's step outputs: force, torque (with rotation), contacts, elastic energy."""
        particle_f_out[i] = f
        if wp.static(law.rotation):
            particle_t_out[i] = t
        contact_count_out[i] = count
        particle_e_out[i] = e

    @wp.func
    def particle_state(i: int, particle_x: wp.array(dtype=vec3), particle_v: wp.array(dtype=vec3),
                       particle_omega: wp.array(dtype=vec3), particle_radius: wp.array(dtype=ft),
                       particle_material: wp.array(dtype=wp.int32), particle_rolling_inertia: wp.array(dtype=ft)):
        """What a particle's contacts read of it: x, v, omega (zero without rotation), R, material and
        the rolling inertia (epsd only, else zero)."""
        wi = vec3(ft(0.0), ft(0.0), ft(0.0))
        if wp.static(law.rotation):
            wi = particle_omega[i]
        inertia_i = ft(0.0)
        if wp.static("epsd" in law.rolling):
            inertia_i = particle_rolling_inertia[i]
        return particle_x[i], particle_v[i], wi, particle_radius[i], particle_material[i], inertia_i

    @wp.func
    def overlap_fault(overflow: wp.array(dtype=wp.int32), fault: wp.array(dtype=wp.int64), i: int,
                      step: wp.array(dtype=wp.int64)):
        if overflow[0] == 0:  # the first cause wins: after a capacity overflow (1, 2) the rows miss contacts
            overflow[0] = FAULT_OVERLAP
            fault[0] = wp.int64(i)
            fault[1] = step[0]

    @wp.func
    def wall_contact(p: PairParams, nw: vec3, d: ft, ri: ft, vi: vec3, wi: vec3, vw: vec3, ww: vec3, inertia_i: ft,
                     s: vec3, r: vec3, dt: ft):
        """One sphere-wall contact, the wall's surface moving with vw and turning with ww (``walls.py``):
        (force on i, torque on i, new springs s and r)."""
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        f, f_t, m, s1, r1, ai, aj = contact_pair(p, nw, d, ri, ft(0.0), True, vi, wi, vw, ww, inertia_i, s, r, dt)
        t = zero
        if wp.static(law.rotation):
            t, tw = torques(nw, f_t, m, ai, aj)
        return f, t, s1, r1

    @wp.func
    def owns(i: int, j: int, particle_flags: wp.array(dtype=wp.int32)):
        """Whether row i evaluates its entry j: the lower index of two moving particles, the moving one
        against a fixed one (a fixed particle has an empty row)."""
        return j > i or (particle_flags[j] & FLAG_FIXED) != 0

    @wp.func
    def wall_entry(
        wall_point: wp.array(dtype=vec3), wall_normal: wp.array(dtype=vec3), wall_material: wp.array(dtype=wp.int32),
        wall_shape: WallShape, material_count: int, pair_params: wp.array(dtype=PairParams),
        contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3),
        i: int, k: int, w: int, xi: vec3, vi: vec3, wi: vec3, ri: ft, mi: int, inertia_i: ft, dt: ft,
        max_overlap: ft, overflow_out: wp.array(dtype=wp.int32), step_in: wp.array(dtype=wp.int64),
        fault_out: wp.array(dtype=wp.int64), outputs: int, store: wp.bool,
    ):
        """Entry k of row i against wall w: (touching, force on i, torque on i, energy: with ``outputs``,
        else 0); the entry's springs are updated when touching (those of an entry not in contact are zero),
        unless ``store`` is False (a sleeper's resting contact, ``sleep.py``: with ``ContactLaw.sleep`` only)."""
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        f = zero
        t = zero
        e = ft(0.0)
        touching = bool(False)
        d, nw, vw, ww = wall_gap(wall_point, wall_normal, wall_shape, w, xi, ri, wall_time(step_in, dt))
        if d > ft(0.0):
            touching = True
            if d > max_overlap * ri:
                overlap_fault(overflow_out, fault_out, i, step_in)
            p = pair_params[index_hint(material_count * material_count + wall_material[w] * material_count + mi)]
            s, r = load_springs(contact_shear, contact_roll, i, k, False)  # zero for a new contact
            f, t, s1, r1 = wall_contact(p, nw, d, ri, vi, wi, vw, ww, inertia_i, s, r, dt)
            if outputs != 0:
                e = contact_energy(p, d, ri, s1, r1)
            if wp.static(law.sleep):
                if store:
                    store_springs(contact_shear, contact_roll, i, k, s1, r1)
            else:
                store_springs(contact_shear, contact_roll, i, k, s1, r1)
        return touching, f, t, e

    @wp.func
    def update_touch(contact_touch: wp.array2d(dtype=wp.int8), contact_shear: wp.array2d(dtype=vec3),
                     contact_roll: wp.array2d(dtype=vec3), i: int, k: int, touching: wp.bool):
        """The touch flag of owned entry k of row i (a contact that opened gets zero springs, so that the
        next one starts from zero)."""
        if touching:
            if contact_touch[i, k] == wp.int8(0):
                contact_touch[i, k] = wp.int8(1)
        elif contact_touch[i, k] != wp.int8(0):
            zero = vec3(ft(0.0), ft(0.0), ft(0.0))
            contact_touch[i, k] = wp.int8(0)
            store_springs(contact_shear, contact_roll, i, k, zero, zero)

    @wp.func
    def wall_wake(wall_point: wp.array(dtype=vec3), wall_normal: wp.array(dtype=vec3), wall_shape: WallShape,
                  w: int, i: int, k: int, xi: vec3, ri: ft, contact_touch: wp.array2d(dtype=wp.int8),
                  contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3), motion: Motion):
        """Sleeper i and wall w, its row's entry k, every step (``sleep.py``, rule 3; ``ContactLaw.sleep``
        with ``moving_walls`` only): it wakes when it touches the wall while the wall's surface moves at
        v_s or faster (a lifted tube, a turning drum), and when the contact opens or closes (a floor
        lowered, a gate drawn away), whose touch flag is then set as an awake row sets it, so that every
        way of stepping sums the same entries."""
        d, nw, vw, ww = wall_gap(wall_point, wall_normal, wall_shape, w, xi, ri, wall_time(motion.step, motion.dt))
        touching = d > ft(0.0)
        if touching != (contact_touch[i, k] != wp.int8(0)):
            motion.wake[i] = 1
            update_touch(contact_touch, contact_shear, contact_roll, i, k, touching)
        elif touching:
            wake_on(True, wp.int8(1), vw, ww, ri, i, motion)

    @wp.func
    def pair_entry(
        particle_radius: wp.array(dtype=ft), particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32), material_count: int, pair_params: wp.array(dtype=PairParams),
        particle_flags: wp.array(dtype=wp.int32), particle_x_in: wp.array(dtype=vec3),
        particle_v_in: wp.array(dtype=vec3), particle_omega_in: wp.array(dtype=vec3),
        contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3),
        i: int, k: int, j: int, xi: vec3, vi: vec3, wi: vec3, ri: ft, mi: int, inertia_i: ft, dt: ft,
        box_len: vec3, max_overlap: ft, overflow_out: wp.array(dtype=wp.int32), step_in: wp.array(dtype=wp.int64),
        fault_out: wp.array(dtype=wp.int64), outputs: int, store: wp.bool,
    ):
        """Entry k of row i, owned, partner particle j: (touching, force on i, torque on i, torque on j,
        energy of each side = half the contact's); the springs are updated when touching, unless
        ``store`` is False (as ``wall_entry``)."""
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        f = zero
        ti = zero
        tj = zero
        e = ft(0.0)
        touching = bool(False)
        rj = particle_radius[j]
        delta = separation(xi, particle_x_in[j], box_len)
        reach = ri + rj
        dist2 = wp.dot(delta, delta)
        if dist2 < reach * reach and (particle_flags[j] & FLAG_ACTIVE) != 0:
            dist = wp.sqrt(dist2)
            d = reach - dist
            if d > ft(0.0) and dist > ft(0.0):
                touching = True
                if d > max_overlap * wp.min(ri, rj):
                    overlap_fault(overflow_out, fault_out, i, step_in)
                n = delta * (ft(1.0) / dist)  # from j to i
                p = pair_params[index_hint(mi * material_count + particle_material[j])]
                wj = zero
                if wp.static(law.rotation):
                    wj = particle_omega_in[j]
                inertia_r = ft(0.0)
                if wp.static("epsd" in law.rolling):
                    # I_r = [1/(I_i + m_i R_i^2) + 1/(I_j + m_j R_j^2)]^-1; a fixed particle (0) adds nothing
                    ij = particle_rolling_inertia[j]
                    inertia_r = inertia_i
                    if ij > ft(0.0):
                        inertia_r = inertia_i * ij / (inertia_i + ij)
                s, r = load_springs(contact_shear, contact_roll, i, k, False)  # zero for a new contact
                f, f_t, m, s1, r1, ai, aj = contact_pair(p, n, d, ri, rj, False, vi, wi, particle_v_in[j], wj,
                                                         inertia_r, s, r, dt)
                if outputs != 0:
                    e = ft(0.5) * contact_energy(p, d, ri * rj / (ri + rj), s1, r1)  # half to each
                if wp.static(law.rotation):
                    ti, tj = torques(n, f_t, m, ai, aj)
                if wp.static(law.sleep):
                    if store:
                        store_springs(contact_shear, contact_roll, i, k, s1, r1)
                else:
                    store_springs(contact_shear, contact_roll, i, k, s1, r1)
        return touching, f, ti, tj, e

    @wp.func
    def moving_partner(j: int, particle_flags: wp.array(dtype=wp.int32)):
        """j when it is a moving particle (it takes a mirror share), else -1."""
        jm = j
        if (particle_flags[j] & FLAG_FIXED) != 0:
            jm = -1
        return jm

    @wp.func
    def pair_mode(asleep: wp.bool, particle_flags: wp.array(dtype=wp.int32), contact_touch: wp.array2d(dtype=wp.int8),
                  i: int, k: int, j: int, full: wp.bool):
        """How row i treats its owned entry k with particle j (``sleep.py``): (evaluate, store the springs,
        j asleep, the entry's touch flag before this step).  A resting pair (row i asleep, j an active
        sleeper or fixed) is evaluated only on a ``full`` step (a check step or an output step), without
        storing; without ``ContactLaw.sleep`` always (True, True, False, 0)."""
        evaluate = bool(True)
        store = bool(True)
        partner_asleep = bool(False)
        was = wp.int8(0)
        if wp.static(law.sleep):
            fj = particle_flags[j]
            partner_asleep = is_asleep(fj)
            if asleep and (fj & FLAG_ACTIVE) != 0 and resting(fj):  # a resting pair
                store = False
                evaluate = full
            was = contact_touch[i, k]
        return evaluate, store, partner_asleep, was

    @wp.func
    def full_step(outputs: int, motion: Motion):
        """Whether a sleeper's resting contacts are evaluated this step (``sleep.py``): on the steps whose
        outputs are read and on the check steps of its force balance (always False without sleep)."""
        full = bool(False)
        if wp.static(law.sleep):
            full = outputs != 0 or check_step(motion)
        return full

    @wp.func
    def wake_check(asleep: wp.bool, partner_asleep: wp.bool, touching: wp.bool, was: wp.int8, i: int, j: int,
                   vi: vec3, wi: vec3, ri: ft, motion: Motion):
        """A pair of one sleeper and one awake particle, evaluated by row i: the sleeper's wake request
        (``sleep.wake_on``: a new contact, or an awake side that is not calm)."""
        if asleep and not partner_asleep:
            wj = vec3(ft(0.0), ft(0.0), ft(0.0))
            if wp.static(law.rotation):
                wj = motion.particle_omega[j]
            wake_on(touching, was, motion.particle_v[j], wj, motion.particle_radius[j], i, motion)
        elif partner_asleep and not asleep:
            wake_on(touching, was, vi, wi, ri, j, motion)

    def make_row_pass(threaded: bool):
        """``row_pass``: particle i's owned entries, in row order (walls, partners of higher index,
        fixed partners), each contact's partner share (-F, (-a_j n) x F_t - M, half the energy, one
        contact: a ``Share``) added to the moving partner's ``share`` in owner order; returns the sums
        of its own side (F, T, energy, contacts).  The shares go to ``sink``: the per-particle ``Share``
        array on one thread; with ``threaded`` a ``Deferred``, whose ``partner`` array takes the shares
        of partners on the same thread, while a partner whose step is deferred (``Deferred.defer``)
        gets its share in its own slot (``Deferred.slot[i, k]``: the partner sums its slots after the
        barrier, in owner order).

        An owned pair entry is evaluated by one of two identical copies of ``pair_entry``, chosen by the
        entry's touch flag (whether it touched at the last step).  The flag is read from the row, in order,
        so that branch is decided early; the distance test inside each copy, which waits for the partner's
        position, is then a branch of its own that almost always goes one way (a contact that touched
        touches again, a gap stays a gap), which the branch predictor learns.  With one copy, that test's
        outcome follows the row's mix of contacts and gaps, and each miss discards the work begun on the
        wrong side.  The copies differ only by an empty ``code_fence``, at the head of one and the tail of
        the other, which keeps the compiler from merging them; the arithmetic, and so every bit, is the
        same (``bench/entry_split.py`` times the two forms and counts how often a flag changes in a step).
        CPU only, as ``row_pass`` is: on CUDA the two copies would diverge within a warp."""
        Sink = Deferred if threaded else wp.array(dtype=Share)
        split = SPLIT_BY_TOUCH

        @wp.func
        def row_pass(
            particle_radius: wp.array(dtype=ft), particle_rolling_inertia: wp.array(dtype=ft),
            particle_material: wp.array(dtype=wp.int32), wall_point: wp.array(dtype=vec3),
            wall_normal: wp.array(dtype=vec3), wall_material: wp.array(dtype=wp.int32), wall_shape: WallShape,
            material_count: int,
            pair_params: wp.array(dtype=PairParams), particle_flags: wp.array(dtype=wp.int32),
            contact_id: wp.array2d(dtype=wp.int32), contact_touch: wp.array2d(dtype=wp.int8),
            contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3), sink: Sink,
            max_overlap: ft, motion: Motion, outputs: int, i: int,
        ):
            xi, vi, wi, ri, mi, inertia_i = particle_state(i, motion.particle_x, motion.particle_v,
                                                           motion.particle_omega, particle_radius, particle_material,
                                                           particle_rolling_inertia)
            dt = motion.dt
            box_len = motion.box_len
            zero = vec3(ft(0.0), ft(0.0), ft(0.0))
            own_f = zero
            own_t = zero
            own_e = ft(0.0)
            count = int(0)
            asleep = bool(False)  # a sleeper evaluates only its contacts with awake particles (``sleep.py``)
            if wp.static(law.sleep):
                asleep = is_asleep(particle_flags[i])
            full = full_step(outputs, motion)
            k = int(0)  # a counted while loop, not range(): the compiler sees k >= 0 (``index_hint``)
            k_end = contact_id.shape[1]
            while k < k_end:
                key = contact_id[i, k]
                if key == SLOT_FREE:
                    break
                if key < 0:
                    if wp.static(law.sleep and law.moving_walls):
                        if asleep:
                            wall_wake(wall_point, wall_normal, wall_shape, -2 - key, i, k, xi, ri, contact_touch,
                                      contact_shear, contact_roll, motion)
                    if not asleep or full:
                        touching, f, t, e = wall_entry(wall_point, wall_normal, wall_material, wall_shape, material_count,
                                                       pair_params, contact_shear, contact_roll, i, k, -2 - key, xi,
                                                       vi, wi, ri, mi, inertia_i, dt, max_overlap, motion.overflow,
                                                       motion.step, motion.fault, outputs, not asleep)
                        if touching:
                            own_f = own_f + f
                            own_t = own_t + t
                            own_e = own_e + e
                            count += 1
                        if not asleep:
                            update_touch(contact_touch, contact_shear, contact_roll, i, k, touching)
                elif owns(i, key, particle_flags):
                    jm = moving_partner(key, particle_flags)
                    evaluate, store, partner_asleep, was = pair_mode(asleep, particle_flags, contact_touch, i, k,
                                                                     key, full)
                    touching = bool(False)
                    f = vec3(ft(0.0), ft(0.0), ft(0.0))
                    ti = f
                    tj = f
                    e = ft(0.0)
                    if evaluate:
                        # two copies, chosen by the touch flag (make_row_pass); one copy without the split
                        if wp.static(split) and contact_touch[i, k] != wp.int8(0):
                            code_fence()
                            touching, f, ti, tj, e = pair_entry(
                                particle_radius, particle_rolling_inertia, particle_material, material_count,
                                pair_params, particle_flags, motion.particle_x, motion.particle_v,
                                motion.particle_omega, contact_shear, contact_roll, i, k, key, xi, vi, wi, ri, mi,
                                inertia_i, dt, box_len, max_overlap, motion.overflow, motion.step, motion.fault,
                                outputs, store)
                        else:
                            touching, f, ti, tj, e = pair_entry(
                                particle_radius, particle_rolling_inertia, particle_material, material_count,
                                pair_params, particle_flags, motion.particle_x, motion.particle_v,
                                motion.particle_omega, contact_shear, contact_roll, i, k, key, xi, vi, wi, ri, mi,
                                inertia_i, dt, box_len, max_overlap, motion.overflow, motion.step, motion.fault,
                                outputs, store)
                            if wp.static(split):
                                code_fence()
                    if touching:
                        own_f = own_f + f
                        own_t = own_t + ti
                        own_e = own_e + e
                        count += 1
                        if jm >= 0:  # -F, the torque on j, half the energy, one contact: one cache line
                            nf = -f
                            part = Share(nf[0], nf[1], nf[2], tj[0], tj[1], tj[2], e, ft(1.0))
                            if wp.static(threaded):
                                if sink.defer[jm] != wp.int8(0):
                                    sink.share[sink.slot[i, k]] = part
                                else:
                                    sink.partner[jm] = sink.partner[jm] + part
                            else:
                                sink[jm] = sink[jm] + part
                    if store:
                        update_touch(contact_touch, contact_shear, contact_roll, i, k, touching)
                        if wp.static(law.sleep):
                            wake_check(asleep, partner_asleep, touching, was, i, key, vi, wi, ri, motion)
                k += 1
            return own_f, own_t, own_e, count

        return row_pass

    row_pass = make_row_pass(False)
    row_pass_threaded = make_row_pass(True)

    @wp.func
    def take_step(i: int, got: Share, own_f: vec3, own_t: vec3, own_e: ft, count: int, outputs: int,
                  particle_f_out: wp.array(dtype=vec3), particle_t_out: wp.array(dtype=vec3),
                  contact_count_out: wp.array(dtype=wp.int32), particle_e_out: wp.array(dtype=ft), motion: Motion,
                  domain_lo: vec3, domain_hi: vec3, particle_flags: wp.array(dtype=wp.int32),
                  contact_id: wp.array2d(dtype=wp.int32), removed_out: wp.array(dtype=wp.int32)):
        """Particle i's step from its mirror shares ``got`` and its own sums: F_i = (mirror shares in
        owner order) + (owned entries in row order), likewise T_i (the sum order of ``assemble_advance``);
        the outputs, the integration, the periodic wrap or the removal (a sleeper: none of the three,
        ``sleep.py``), then the sleep state."""
        f_sum = vec3(got[0], got[1], got[2]) + own_f
        t_sum = vec3(ft(0.0), ft(0.0), ft(0.0))
        if wp.static(law.rotation):
            t_sum = vec3(got[3], got[4], got[5]) + own_t
        if outputs != 0:
            set_outputs(particle_f_out, particle_t_out, contact_count_out, particle_e_out, i, f_sum, t_sum,
                        int(got[7]) + count, got[6] + own_e)
        if wp.static(law.sleep):
            if not is_asleep(particle_flags[i]):  # a sleeper is held at rest
                advance(i, f_sum, t_sum, motion)
                keep_in_domain(i, domain_lo, domain_hi, motion.box_len, motion.particle_x, particle_flags,
                               contact_id, removed_out)
            settle_state(i, particle_flags, f_sum, t_sum, motion)
        else:
            advance(i, f_sum, t_sum, motion)
            keep_in_domain(i, domain_lo, domain_hi, motion.box_len, motion.particle_x, particle_flags, contact_id,
                           removed_out)

    @wp.func
    def still(particle_flags: wp.array(dtype=wp.int32), i: int, outputs: int,
              particle_f_out: wp.array(dtype=vec3), particle_t_out: wp.array(dtype=vec3),
              contact_count_out: wp.array(dtype=wp.int32), particle_e_out: wp.array(dtype=ft)):
        """True for a particle that takes no step (inactive or fixed); its outputs are zero."""
        out = not is_moving(particle_flags[i])
        if out and outputs != 0:
            zero = vec3(ft(0.0), ft(0.0), ft(0.0))
            set_outputs(particle_f_out, particle_t_out, contact_count_out, particle_e_out, i, zero, zero, 0, ft(0.0))
        return out


    return RowFunctions(
        load_springs=load_springs,
        store_springs=store_springs,
        set_outputs=set_outputs,
        particle_state=particle_state,
        overlap_fault=overlap_fault,
        wall_contact=wall_contact,
        owns=owns,
        wall_entry=wall_entry,
        pair_entry=pair_entry,
        update_touch=update_touch,
        moving_partner=moving_partner,
        row_pass=row_pass,
        row_pass_threaded=row_pass_threaded,
        take_step=take_step,
        still=still,
        pair_mode=pair_mode,
        full_step=full_step,
        wake_check=wake_check,
        wall_wake=wall_wake,
    )
