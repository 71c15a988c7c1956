"""Contact-force assembly over the contact rows of ``neighbours.py``.

Rows: particle i owns row i of K entries, ``contact_id (N, K)`` (partner keys: particle ``j >= 0``,
wall ``w`` as ``-2 - w``; sorted ascending, ended by ``SLOT_FREE`` = -1), with per-entry history
``contact_shear``, ``contact_roll`` (vec3) and, with particle pairs, ``contact_touch`` (int8, 1 while
in contact).

With particle pairs (``law.pairs``) a row is a Verlet list (every partner within the skin), and a
step has two passes, neither with atomics:

1. ``pair_forces``: every contact is evaluated once, by the row that owns it (``owns``: the lower
   index of two moving particles; the moving one against a fixed particle or a wall), from the
   owner's point of view (n from j to i).  The owner writes its own entry (``entry_f``, ``entry_t``,
   ``entry_e``: force and torque on i, half the stored energy) and the partner's mirror entry
   (``contact_mirror[i, k]``: where i stands in row j): force -F, torque (-a_j n) x F_t - M, the
   other half of the energy.  Each entry has exactly one writer, so pass 1 over any split of the
   particles (threads, CUDA blocks) gives the same bits.  The springs live in the owner's entry.
   A contact that opens zeroes its entries and springs (a new contact starts from zero springs).
2. ``assemble``: particle i sums its row's entries in row order (an entry not in contact holds
   zeros): F_i, T_i, the contact count and the energy.  The summation order is the key order of the
   row, which does not depend on when the rows were rebuilt, so neither does the trajectory.

The one-kernel step (``pair_step``, one CPU thread; ``pair_threads``, several) reads owner rows
(``neighbours.py``): each pair only in the row that evaluates it; the partner's share goes to a
per-particle accumulator instead of a mirror entry (on threads, to a per-contact slot for a partner
another thread's row lists, summed after a barrier).  CUDA runs the two passes.

Newton's third law holds exactly (the mirror is the negated force, bit for bit), and the contact
law runs once per contact instead of twice (half the work of a gather over full lists).

Without particle pairs (walls only, e.g. the ball scene) one kernel, ``contact_forces``, keeps a
slot per wall in contact: a contact that persists keeps its slot and springs, one that opens
frees it, a new one takes the first free slot from zero springs; no free slot sets ``overflow[0]``.

Overlap guard: a contact deeper than ``max_overlap`` (default ``MAX_OVERLAP``) of the smaller radius (of the
particle, for a wall) means the particle has gone through much of its partner (an impact
too fast for the stiffness, or a blow-up): it sets ``overflow[0] = FAULT_OVERLAP`` and
records the particle and step in ``fault``, and the host stops the run.

Along a periodic axis of length L the separation is the minimum image,
delta <- delta - L round(delta / L).
"""


import functools

import warp as wp

from .contact_law import ROLL_EPSD, ROLL_PAPER, ContactLaw, make_contact_law
from .sync import cycles, spin_barrier

FLAG_ACTIVE = 1
FLAG_FIXED = 2
SLOT_FREE = -1
FAULT_OVERLAP = 5  # overflow code: an overlap deeper than MAX_OVERLAP x the smaller radius
MAX_OVERLAP = 0.5


@wp.func
def wall_key(w: int):
    """History key of wall ``w`` (distinct from particle indices and from a free slot)."""
    return -2 - w


@functools.cache
def make_geometry(law: ContactLaw):
    """``separation(xi, xj, box_len)``: x_i - x_j, minimum image along the periodic axes of ``law``.

    The image shift d - L round(d / L) is taken only where |d| > L/2 (where round(d / L) is 0 it leaves
    d as it is, bit for bit), so the common case costs a comparison, not a division."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    px, py, pz = law.periodic

    @wp.func
    def image(d: ft, length: ft):
        e = d
        if wp.abs(d) > ft(0.5) * length:
            e = d - length * wp.round(d / length)
        return e

    @wp.func
    def separation(xi: vec3, xj: vec3, box_len: vec3):
        d = xi - xj
        if wp.static(not (px or py or pz)):
            return d
        dx = d[0]
        dy = d[1]
        dz = d[2]
        if wp.static(px):
            dx = image(dx, box_len[0])
        if wp.static(py):
            dy = image(dy, box_len[1])
        if wp.static(pz):
            dz = image(dz, box_len[2])
        return vec3(dx, dy, dz)

    return separation


@wp.func
def is_moving(flags: wp.int32):
    """Whether a particle with these flags takes steps: active and not fixed."""
    return (flags & FLAG_ACTIVE) != 0 and (flags & FLAG_FIXED) == 0


@wp.func
def index_hint(i: int):
    """``i``, an index that is never negative, in a form that lets the compiler see it: Warp wraps a
    negative array index (``a[i]`` with i < 0 reads ``a[i + n]``), a few instructions per access
    unless the compiler proves i >= 0; max(i, 0) is i here and proves it for every access through
    i.  With this and row loops written as counted ``while`` loops (whose counter the compiler sees
    starting at 0), the one-kernel step runs x1.09-1.11 faster, the same bits (``python
    bench/ab_revisions.py bc88f33 d399563``; ``bench/instruction_count.py``: 0.91 of the instructions)."""
    return wp.max(i, 0)


@functools.cache
def make_deferred_struct(law: ContactLaw):
    """The threaded one-kernel step's deferred shares (``pair_threads``; set at each list rebuild by
    ``neighbours.mark_deferred``): ``defer`` (N, int8) 1 for a particle that the row of another thread's
    particle lists; ``slot`` (N, K) the share slot of an owned entry whose partner is deferred; per
    deferred particle the first of its slots (``head``, -1: none) and each slot's next (``link``), in
    owner order; ``share`` the slots (zero between steps; a slot with no contact this step stays zero)."""
    Share = share_vector(law)

    @wp.struct
    class Deferred:
        defer: wp.array(dtype=wp.int8)
        slot: wp.array2d(dtype=wp.int32)
        head: wp.array(dtype=wp.int32)
        link: wp.array(dtype=wp.int32)
        share: wp.array(dtype=Share)

    return Deferred


def share_vector(law: ContactLaw):
    """The one-kernel step's per-particle share: (F_x, F_y, F_z, T_x, T_y, T_z, energy, contacts), one
    vector (64 bytes in float64: one cache line per partner update)."""
    return wp.types.vector(8, law.float_type)


@functools.cache
def make_force_kernel(law: ContactLaw):
    """Kernel factory: the force kernels specialised for ``law`` (cached per law): ``(pair_forces, assemble)``
    with particle pairs, else ``(contact_forces,)``."""
    ft = law.float_type
    cl = make_contact_law(law)
    vec3 = cl["vec3"]
    PairParams = cl["PairParams"]
    contact_pair = cl["contact_pair"]
    torques = cl["torques"]
    separation = make_geometry(law)
    from .integrate import make_advance, make_motion_struct  # integrate.py, neighbours.py import this module
    from .neighbours import finish_step, make_domain_keeper

    advance = make_advance(law)
    Share = share_vector(law)
    Motion = make_motion_struct(law)
    keep_in_domain = make_domain_keeper(law)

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
                overflow[0] = 1
            else:
                contact_id[i, slot] = key
        return slot, fresh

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
    def set_entry(entry_f: wp.array2d(dtype=vec3), entry_t: wp.array2d(dtype=vec3), entry_e: wp.array2d(dtype=ft),
                  i: int, k: int, f: vec3, t: vec3, e: ft):
        """Entry k of row i: force, torque (with rotation) and energy share on particle i."""
        entry_f[i, k] = f
        if wp.static(law.rotation):
            entry_t[i, k] = t
        entry_e[i, k] = e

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
        if overflow[0] < 3:
            overflow[0] = FAULT_OVERLAP
            fault[0] = wp.int64(i)
            fault[1] = step[0]

    @wp.func
    def stored_energy(p: PairParams, d: ft, rstar: ft, s1: vec3, r1: vec3):
        """Elastic energy held by one contact: k_n d^2/2 + k_t |s|^2/2 + k_r |r|^2/2 (for the energy guard)."""
        e = ft(0.5) * p.kn * d * d
        if wp.static(law.tangential):
            e = e + ft(0.5) * p.kt * wp.dot(s1, s1)
        if wp.static(law.rolling_spring):
            k_r = ft(0.0)
            if p.rolling_model == ROLL_EPSD:
                k_r = p.kr_coef * p.kn * rstar * rstar
            elif p.rolling_model == ROLL_PAPER:
                k_r = p.gamma * p.kn * d * rstar
            e = e + ft(0.5) * k_r * wp.dot(r1, r1)
        return e

    @wp.func
    def wall_contact(p: PairParams, nw: vec3, d: ft, ri: ft, vi: vec3, wi: vec3, inertia_i: ft, s: vec3, r: vec3,
                     dt: ft):
        """One sphere-wall contact: (force on i, torque on i, new springs s and r)."""
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        f, f_t, m, s1, r1, ai, aj = contact_pair(p, nw, d, ri, ft(0.0), True, vi, wi, zero, zero, inertia_i, s, r, dt)
        t = zero
        if wp.static(law.rotation):
            t, tw = torques(nw, f_t, m, ai, aj)
        return f, t, s1, r1

    @wp.kernel(enable_backward=False, module="unique")
    def wall_step(
        # Model:
        particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32),
        wall_count: int,
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        material_count: int,
        pair_params: wp.array(dtype=PairParams),
        particle_flags: wp.array(dtype=wp.int32),
        # Contact slots and history (in and out, row i owned by thread i):
        contact_id: wp.array2d(dtype=wp.int32),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        # Out:
        particle_f_out: wp.array(dtype=vec3),
        particle_t_out: wp.array(dtype=vec3),
        contact_count_out: wp.array(dtype=wp.int32),
        particle_e_out: wp.array(dtype=ft),
        max_overlap: ft,
        # The integration (``integrate.Motion``: x, v, omega, q in and out, dt, the guards, the trigger):
        motion: Motion,
        first: int,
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

        # --- walls only (no particle pairs): a slot per wall in contact, found by its key ------
        if wp.static(not law.pairs):
            for w in range(wall_count):
                nw = wall_normal[w]
                d = ri - wp.dot(xi - wall_point[w], nw)
                key = wall_key(w)
                if d > ft(0.0):
                    if d > max_overlap * ri:
                        overlap_fault(motion.overflow, motion.fault, i, motion.step)
                    slot, fresh = take_slot(contact_id, i, key, k_max, motion.overflow)
                    if slot >= 0:
                        p = pair_params[material_count * material_count + wall_material[w] * material_count + mi]
                        s, r = load_springs(contact_shear, contact_roll, i, slot, fresh)
                        f, t, s1, r1 = wall_contact(p, nw, d, ri, vi, wi, inertia_i, s, r, motion.dt)
                        e = stored_energy(p, d, ri, s1, r1)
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

    @wp.func
    def owns(i: int, j: int, particle_flags: wp.array(dtype=wp.int32)):
        """Whether row i evaluates its entry j: the lower index of two moving particles, the moving one
        against a fixed one (a fixed particle has an empty row)."""
        return j > i or (particle_flags[j] & FLAG_FIXED) != 0

    @wp.func
    def wall_entry(
        wall_point: wp.array(dtype=vec3), wall_normal: wp.array(dtype=vec3), wall_material: wp.array(dtype=wp.int32),
        material_count: int, pair_params: wp.array(dtype=PairParams),
        contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3),
        i: int, k: int, w: int, xi: vec3, vi: vec3, wi: vec3, ri: ft, mi: int, inertia_i: ft, dt: ft,
        max_overlap: ft, overflow_out: wp.array(dtype=wp.int32), step_in: wp.array(dtype=wp.int64),
        fault_out: wp.array(dtype=wp.int64), outputs: int,
    ):
        """Entry k of row i against wall w: (touching, force on i, torque on i, energy: with ``outputs``,
        else 0); the entry's springs are updated when touching (those of an entry not in contact are zero)."""
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        f = zero
        t = zero
        e = ft(0.0)
        touching = bool(False)
        nw = wall_normal[w]
        d = ri - wp.dot(xi - wall_point[w], nw)
        if d > ft(0.0):
            touching = True
            if d > max_overlap * ri:
                overlap_fault(overflow_out, fault_out, i, step_in)
            p = pair_params[material_count * material_count + wall_material[w] * material_count + mi]
            s, r = load_springs(contact_shear, contact_roll, i, k, False)  # zero for a new contact
            f, t, s1, r1 = wall_contact(p, nw, d, ri, vi, wi, inertia_i, s, r, dt)
            if outputs != 0:
                e = stored_energy(p, d, ri, s1, r1)
            store_springs(contact_shear, contact_roll, i, k, s1, r1)
        return touching, f, t, e

    @wp.func
    def pair_entry(
        particle_radius: wp.array(dtype=ft), particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32), material_count: int, pair_params: wp.array(dtype=PairParams),
        particle_flags: wp.array(dtype=wp.int32), particle_x_in: wp.array(dtype=vec3),
        particle_v_in: wp.array(dtype=vec3), particle_omega_in: wp.array(dtype=vec3),
        contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3),
        i: int, k: int, j: int, xi: vec3, vi: vec3, wi: vec3, ri: ft, mi: int, inertia_i: ft, dt: ft,
        box_len: vec3, max_overlap: ft, overflow_out: wp.array(dtype=wp.int32), step_in: wp.array(dtype=wp.int64),
        fault_out: wp.array(dtype=wp.int64), outputs: int,
    ):
        """Entry k of row i, owned, partner particle j: (touching, force on i, torque on i, torque on j,
        energy of each side = half the contact's); the springs are updated when touching."""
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
                p = pair_params[mi * material_count + particle_material[j]]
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
                    e = ft(0.5) * stored_energy(p, d, ri * rj / (ri + rj), s1, r1)  # half to each
                if wp.static(law.rotation):
                    ti, tj = torques(n, f_t, m, ai, aj)
                store_springs(contact_shear, contact_roll, i, k, s1, r1)
        return touching, f, ti, tj, e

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
    def mirror_touch(contact_touch: wp.array2d(dtype=wp.int8), jm: int, m: int, touching: wp.bool):
        """The two-pass step's mirror entry m of row jm (a moving partner): its touch flag, written every
        pass 1 (the one-kernel step has owner rows only: no mirror entries)."""
        t = wp.int8(0)
        if touching:
            t = wp.int8(1)
        contact_touch[jm, m] = t

    @wp.func
    def moving_partner(j: int, particle_flags: wp.array(dtype=wp.int32)):
        """j when it is a moving particle (it takes a mirror share), else -1."""
        jm = j
        if (particle_flags[j] & FLAG_FIXED) != 0:
            jm = -1
        return jm

    @wp.kernel(enable_backward=False, module="unique")
    def pair_forces(
        # Model:
        particle_radius: wp.array(dtype=ft),
        particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32),
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        material_count: int,
        pair_params: wp.array(dtype=PairParams),
        dt: ft,
        box_len: vec3,
        # State in:
        particle_flags: wp.array(dtype=wp.int32),
        particle_x_in: wp.array(dtype=vec3),
        particle_v_in: wp.array(dtype=vec3),
        particle_omega_in: wp.array(dtype=vec3),
        # Rows and history (neighbours.py):
        contact_id: wp.array2d(dtype=wp.int32),
        contact_mirror: wp.array2d(dtype=wp.int32),
        contact_touch: wp.array2d(dtype=wp.int8),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        # Out, per entry in contact (of this row and of the partner's mirror entry): force and torque on
        # the row's particle and its share of the elastic energy (read only where contact_touch is set)
        entry_f: wp.array2d(dtype=vec3),
        entry_t: wp.array2d(dtype=vec3),
        entry_e: wp.array2d(dtype=ft),
        max_overlap: ft,
        overflow_out: wp.array(dtype=wp.int32),
        step_in: wp.array(dtype=wp.int64),
        fault_out: wp.array(dtype=wp.int64),
        first: int,
        outputs: int,
    ):
        """Pass 1 of the two-pass step: each contact once, by the row that owns it (``owns``).  The owner
        writes its own entry and the partner's mirror entry (``contact_mirror``: where i stands in j's
        row), which no other thread writes: F on j = -F on i exactly (Newton's third law), torque
        (-a_j n) x F_t - M, half the energy each.  The springs live in the owner's entry."""
        i = wp.tid() + first
        if not is_moving(particle_flags[i]):
            return
        xi, vi, wi, ri, mi, inertia_i = particle_state(i, particle_x_in, particle_v_in, particle_omega_in,
                                                       particle_radius, particle_material, particle_rolling_inertia)
        for k in range(contact_id.shape[1]):
            key = contact_id[i, k]
            if key == SLOT_FREE:
                break
            if key < 0:
                touching, f, t, e = wall_entry(wall_point, wall_normal, wall_material, material_count, pair_params,
                                               contact_shear, contact_roll, i, k, -2 - key, xi, vi, wi, ri, mi,
                                               inertia_i, dt, max_overlap, overflow_out, step_in, fault_out, outputs)
                if touching:
                    set_entry(entry_f, entry_t, entry_e, i, k, f, t, e)
                update_touch(contact_touch, contact_shear, contact_roll, i, k, touching)
            elif owns(i, key, particle_flags):
                jm = moving_partner(key, particle_flags)
                touching, f, ti, tj, e = pair_entry(
                    particle_radius, particle_rolling_inertia, particle_material, material_count, pair_params,
                    particle_flags, particle_x_in, particle_v_in, particle_omega_in, contact_shear, contact_roll,
                    i, k, key, xi, vi, wi, ri, mi, inertia_i, dt, box_len, max_overlap, overflow_out, step_in,
                    fault_out, outputs)
                if touching:
                    set_entry(entry_f, entry_t, entry_e, i, k, f, ti, e)
                    if jm >= 0:
                        set_entry(entry_f, entry_t, entry_e, jm, contact_mirror[i, k], -f, tj, e)
                update_touch(contact_touch, contact_shear, contact_roll, i, k, touching)
                if jm >= 0:
                    mirror_touch(contact_touch, jm, contact_mirror[i, k], touching)
            elif (particle_flags[key] & FLAG_ACTIVE) == 0 and contact_touch[i, k] != wp.int8(0):
                contact_touch[i, k] = wp.int8(0)  # the partner left the domain after the last step

    @wp.kernel(enable_backward=False, module="unique")
    def assemble_advance(
        particle_flags: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32),
        contact_touch: wp.array2d(dtype=wp.int8),
        entry_f: wp.array2d(dtype=vec3),
        entry_t: wp.array2d(dtype=vec3),
        entry_e: wp.array2d(dtype=ft),
        particle_f_out: wp.array(dtype=vec3),
        particle_t_out: wp.array(dtype=vec3),
        contact_count_out: wp.array(dtype=wp.int32),
        particle_e_out: wp.array(dtype=ft),
        # The integration (``integrate.Motion``: x, v, omega, q in and out, dt, the guards, the trigger):
        motion: Motion,
        # then the domain (``neighbours.keep_in_domain``):
        domain_lo: vec3,
        domain_hi: vec3,
        removed_out: wp.array(dtype=wp.int32),
        first: int,
        outputs: int,
    ):
        """Pass 2 of the two-pass step: particle i sums the entries of its row in contact, in the order of
        ``pair_step`` (the mirror shares in row order, the owned entries in row order, then the two sums),
        then takes its step and is wrapped into the periodic box or removed outside the domain."""
        i = wp.tid() + first
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        own_f = zero
        own_t = zero
        own_e = ft(0.0)
        mir_f = zero
        mir_t = zero
        mir_e = ft(0.0)
        count = int(0)
        flags = particle_flags[i]
        moving = is_moving(flags)
        if moving:
            for k in range(contact_id.shape[1]):
                key = contact_id[i, k]
                if key == SLOT_FREE:
                    break
                if contact_touch[i, k] != wp.int8(0):
                    count += 1
                    if key < 0 or owns(i, key, particle_flags):
                        own_f = own_f + entry_f[i, k]
                        if wp.static(law.rotation):
                            own_t = own_t + entry_t[i, k]
                        own_e = own_e + entry_e[i, k]
                    else:
                        mir_f = mir_f + entry_f[i, k]
                        if wp.static(law.rotation):
                            mir_t = mir_t + entry_t[i, k]
                        mir_e = mir_e + entry_e[i, k]
        f_sum = mir_f + own_f
        t_sum = mir_t + own_t
        if outputs != 0:
            set_outputs(particle_f_out, particle_t_out, contact_count_out, particle_e_out, i, f_sum, t_sum, count,
                        mir_e + own_e)
        if moving:
            advance(i, f_sum, t_sum, motion)
            keep_in_domain(i, domain_lo, domain_hi, motion.box_len, motion.particle_x, particle_flags, contact_id,
                           removed_out)

    Deferred = make_deferred_struct(law)

    def make_row_pass(threaded: bool):
        """``row_pass``: particle i's owned entries, in row order (walls, partners of higher index,
        fixed partners), each contact's partner share (-F, (-a_j n) x F_t - M, half the energy, one
        contact: a ``Share``) added to the moving partner's ``share`` in owner order; returns the sums
        of its own side (F, T, energy, contacts).  ``threaded``: a partner whose step is deferred
        (``Deferred.defer``) gets its share in its own slot instead (``Deferred.slot[i, k]``: the
        partner sums its slots after the barrier, in owner order)."""

        @wp.func
        def row_pass(
            particle_radius: wp.array(dtype=ft), particle_rolling_inertia: wp.array(dtype=ft),
            particle_material: wp.array(dtype=wp.int32), wall_point: wp.array(dtype=vec3),
            wall_normal: wp.array(dtype=vec3), wall_material: wp.array(dtype=wp.int32), material_count: int,
            pair_params: wp.array(dtype=PairParams), particle_flags: wp.array(dtype=wp.int32),
            contact_id: wp.array2d(dtype=wp.int32), contact_touch: wp.array2d(dtype=wp.int8),
            contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3), share: wp.array(dtype=Share),
            deferred: Deferred, max_overlap: ft, motion: Motion, outputs: int, i: int,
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
            k = int(0)  # a counted while loop, not range(): the compiler sees k >= 0 (``index_hint``)
            k_end = contact_id.shape[1]
            while k < k_end:
                key = contact_id[i, k]
                if key == SLOT_FREE:
                    break
                if key < 0:
                    touching, f, t, e = wall_entry(wall_point, wall_normal, wall_material, material_count,
                                                   pair_params, contact_shear, contact_roll, i, k, -2 - key, xi, vi,
                                                   wi, ri, mi, inertia_i, dt, max_overlap, motion.overflow,
                                                   motion.step, motion.fault, outputs)
                    if touching:
                        own_f = own_f + f
                        own_t = own_t + t
                        own_e = own_e + e
                        count += 1
                    update_touch(contact_touch, contact_shear, contact_roll, i, k, touching)
                elif owns(i, key, particle_flags):
                    jm = moving_partner(key, particle_flags)
                    touching, f, ti, tj, e = pair_entry(
                        particle_radius, particle_rolling_inertia, particle_material, material_count, pair_params,
                        particle_flags, motion.particle_x, motion.particle_v, motion.particle_omega, contact_shear,
                        contact_roll, i, k, key, xi, vi, wi, ri, mi, inertia_i, dt, box_len, max_overlap,
                        motion.overflow, motion.step, motion.fault, outputs)
                    if touching:
                        own_f = own_f + f
                        own_t = own_t + ti
                        own_e = own_e + e
                        count += 1
                        if jm >= 0:  # -F, the torque on j, half the energy, one contact: one cache line
                            nf = -f
                            part = Share(nf[0], nf[1], nf[2], tj[0], tj[1], tj[2], e, ft(1.0))
                            if wp.static(threaded):
                                if deferred.defer[jm] != wp.int8(0):
                                    deferred.share[deferred.slot[i, k]] = part
                                else:
                                    share[jm] = share[jm] + part
                            else:
                                share[jm] = share[jm] + part
                    update_touch(contact_touch, contact_shear, contact_roll, i, k, touching)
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
        the outputs, the integration, the periodic wrap or the removal."""
        f_sum = vec3(got[0], got[1], got[2]) + own_f
        t_sum = vec3(ft(0.0), ft(0.0), ft(0.0))
        if wp.static(law.rotation):
            t_sum = vec3(got[3], got[4], got[5]) + own_t
        if outputs != 0:
            set_outputs(particle_f_out, particle_t_out, contact_count_out, particle_e_out, i, f_sum, t_sum,
                        int(got[7]) + count, got[6] + own_e)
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

    @wp.kernel(enable_backward=False, module="unique")
    def pair_step(
        # Model:
        particle_radius: wp.array(dtype=ft),
        particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32),
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        material_count: int,
        pair_params: wp.array(dtype=PairParams),
        particle_flags: wp.array(dtype=wp.int32),
        # Rows and history (neighbours.py):
        contact_id: wp.array2d(dtype=wp.int32),
        contact_touch: wp.array2d(dtype=wp.int8),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        # The mirror shares owners scatter to their partners (zero between steps), in and out:
        share: wp.array(dtype=Share),
        # Out:
        particle_f_out: wp.array(dtype=vec3),
        particle_t_out: wp.array(dtype=vec3),
        contact_count_out: wp.array(dtype=wp.int32),
        particle_e_out: wp.array(dtype=ft),
        max_overlap: ft,
        # The integration (``integrate.Motion``) and the domain (``neighbours.keep_in_domain``):
        motion: Motion,
        domain_lo: vec3,
        domain_hi: vec3,
        removed_out: wp.array(dtype=wp.int32),
        # 0: no step outputs (force, torque, contacts, elastic energy keep the values of the last step that
        # wrote them) and no elastic energy; the step loop asks for them on the steps after which they are read
        outputs: int,
        deferred: Deferred,  # not read: none is deferred on one thread (``row_pass``'s argument)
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
                material_count, pair_params, particle_flags, contact_id, contact_touch, contact_shear, contact_roll,
                share, deferred, max_overlap, motion, outputs, i)
            got = share[i]
            share[i] = Share()
            take_step(i, got, own_f, own_t, own_e, count, outputs, particle_f_out, particle_t_out, contact_count_out,
                      particle_e_out, motion, domain_lo, domain_hi, particle_flags, contact_id, removed_out)
        if i == particle_flags.shape[0] - 1:  # the last particle of the step (they run in order): its end
            finish_step(motion.rebuild, motion.step)

    @wp.kernel(enable_backward=False, module="unique")
    def pair_threads(
        particle_radius: wp.array(dtype=ft),
        particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32),
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        material_count: int,
        pair_params: wp.array(dtype=PairParams),
        particle_flags: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32),
        contact_touch: wp.array2d(dtype=wp.int8),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        share: wp.array(dtype=Share),
        particle_f_out: wp.array(dtype=vec3),
        particle_t_out: wp.array(dtype=vec3),
        contact_count_out: wp.array(dtype=wp.int32),
        particle_e_out: wp.array(dtype=ft),
        max_overlap: ft,
        motion: Motion,
        domain_lo: vec3,
        domain_hi: vec3,
        removed_out: wp.array(dtype=wp.int32),  # this thread's count
        outputs: int,  # on the last of the ``steps``
        # The threads (``pair_step``'s arguments above):
        deferred: Deferred,
        sync: wp.array(dtype=wp.int64),
        thread: int,
        threads: int,
        members: wp.array(dtype=wp.int32),  # every thread's particles, each thread's in index order
        first: int,  # this thread's: members[first .. end - 1]
        end: int,
        steps: int,
        done_out: wp.array(dtype=wp.int32),
        busy_out: wp.array(dtype=wp.int64),  # this thread's ticks in phases 1 and 2 (barrier waits not counted)
        yield_fn: wp.int64,  # ``sync.spin_barrier``: the address of sched_yield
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
                        wall_material, material_count, pair_params, particle_flags, contact_id, contact_touch,
                        contact_shear, contact_roll, share, deferred, max_overlap, motion, out, i)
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

    if law.pairs:
        return pair_forces, assemble_advance, pair_step, pair_threads
    return (wall_step,)


def pair_step_inputs(law: ContactLaw, model, state, motion) -> list:
    """The arguments ``pair_step`` and ``pair_threads`` share, up to ``domain_hi`` (``motion``: the step's
    ``integrate.Motion``)."""
    g = model.grid
    return [model.particle_radius, model.particle_rolling_inertia, model.particle_material, model.wall_point,
            model.wall_normal, model.wall_material, model.material_count, model.pair_params, state.particle_flags,
            state.contact_id, state.contact_touch, state.contact_shear, state.contact_roll, state.share,
            state.particle_f, state.particle_t, state.contact_count, state.particle_e,
            law.float_type(model.max_overlap), motion, g.lo, g.hi]


def launch_step(law: ContactLaw, model, state, gravity, dt, first: int = 0, count: int | None = None,
                record: bool = False, fused: bool = False, outputs: bool = True):
    """Launch the force kernels of ``law``, with the integration fused into the last one, over particles
    first .. first + count - 1 (default: all).  With particle pairs and ``fused`` (one CPU thread, all
    particles): ``pair_step``, the whole step in one kernel (``state.share``); else pass 1
    (``pair_forces``), then pass 2 (``assemble_advance``), which reads entries that other rows' pass 1
    wrote, so split launches need a barrier between the two (``state.entry_*``).  Both give the same
    bits; in the state only the rows differ: owner rows for the fused step, full rows (with mirror
    entries, their touch flags rewritten every pass 1) for the two-pass one; the owned entries, which
    ``analysis.touching_pairs`` reads, are the same.
    Without pairs: ``wall_step``.
    ``record``: return the list of ``wp.Launch`` to replay instead (``model``/``state``: rollsim
    containers).  dt = 0 computes the forces and moves nothing (profiling).  ``outputs`` False (particle
    pairs): the step writes no outputs (``particle_f``, ``particle_t``, ``contact_count``, ``particle_e``
    keep the last written values) and computes no elastic energy; the motion is the same.  The step
    loop asks for them only on the steps after which they are read."""
    from .integrate import motion

    g = model.grid
    dim = model.particle_count - first if count is None else count
    ft = law.float_type
    dev = model.device
    adv = motion(law, model, state, gravity, dt)
    if not law.pairs:
        return [wp.launch(
            make_force_kernel(law)[0], dim=dim,
            inputs=[model.particle_rolling_inertia, model.particle_material, model.wall_count, model.wall_point,
                    model.wall_normal, model.wall_material, model.material_count, model.pair_params,
                    state.particle_flags, state.contact_id, state.contact_shear, state.contact_roll, state.particle_f,
                    state.particle_t, state.contact_count, state.particle_e, ft(model.max_overlap), adv, int(first)],
            device=dev, record_cmd=record)]
    pair_forces, assemble_advance, pair_step, _ = make_force_kernel(law)
    if fused:
        if first != 0 or dim != model.particle_count or not wp.get_device(dev).is_cpu:
            raise ValueError("the fused pair step runs all particles in order on a CPU device")
        return [wp.launch(pair_step, dim=dim,
                          inputs=[*pair_step_inputs(law, model, state, adv), state.removed, int(outputs),
                                  make_deferred_struct(law)()],
                          device=dev, record_cmd=record)]
    return [
        wp.launch(pair_forces, dim=dim,
                  inputs=[model.particle_radius, model.particle_rolling_inertia, model.particle_material,
                          model.wall_point, model.wall_normal, model.wall_material, model.material_count,
                          model.pair_params, ft(dt), g.length, state.particle_flags, state.particle_x,
                          state.particle_v, state.particle_omega, state.contact_id, state.contact_mirror,
                          state.contact_touch, state.contact_shear, state.contact_roll, state.entry_f, state.entry_t,
                          state.entry_e, ft(model.max_overlap), state.overflow, state.step, state.fault, int(first),
                          int(outputs)],
                  device=dev, record_cmd=record),
        wp.launch(assemble_advance, dim=dim,
                  inputs=[state.particle_flags, state.contact_id, state.contact_touch, state.entry_f, state.entry_t,
                          state.entry_e, state.particle_f, state.particle_t, state.contact_count, state.particle_e,
                          adv, g.lo, g.hi, state.removed, int(first), int(outputs)],
                  device=dev, record_cmd=record),
    ]
