"""Contact-force assembly: one thread per particle gathers all of its contacts.

Each particle owns a fixed number K of contact slots (``contact_id (N, K)``,
``contact_shear (N, K) vec3``, ``contact_roll (N, K) vec3``).  A slot holds the
key of the contact partner (particle index ``j >= 0``; wall ``w`` as ``-2 - w``;
``-1`` = free) and the springs of that contact.  A contact that persists keeps
its slot and springs, one that opens frees its slot (and a removed particle frees
all of its slots), a new one takes the first free slot starting from zero springs.  A contact that finds no free slot sets
``overflow[0]`` (the host reports it; nothing is dropped silently).

Particle-particle contacts are evaluated twice, once by each particle, always
from the lower index's point of view (n from the higher to the lower index), so
both copies of the springs stay bitwise identical, Newton's third law holds
exactly and the result does not depend on thread order (no atomics).

Candidates: every wall, and (when ``law.pairs``) the particles in the 27 cells of the
cell list around the particle's cell (``neighbours.py``), in ascending cell and index
order.

Overlap guard: a contact deeper than ``max_overlap`` (default ``MAX_OVERLAP``) of the smaller radius (of the
particle, for a wall) means the particle has gone through much of its partner (an impact
too fast for the stiffness, or a blow-up): it sets ``overflow[0] = FAULT_OVERLAP`` and
records the particle and step in ``fault``, and the host stops the run.

Along a periodic axis of length L the cell range wraps and the separation
is the minimum image, delta <- delta - L round(delta / L) (round is odd, so both
particles of a pair see exactly opposite separations).
"""


import functools

import warp as wp

from .contact_law import ROLL_EPSD, ROLL_PAPER, ContactLaw, make_contact_law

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
    """``separation(xi, xj, box_len)``: x_i - x_j, minimum image along the periodic axes of ``law``."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    px, py, pz = law.periodic

    @wp.func
    def separation(xi: vec3, xj: vec3, box_len: vec3):
        d = xi - xj
        if wp.static(px):
            d[0] = d[0] - box_len[0] * wp.round(d[0] / box_len[0])
        if wp.static(py):
            d[1] = d[1] - box_len[1] * wp.round(d[1] / box_len[1])
        if wp.static(pz):
            d[2] = d[2] - box_len[2] * wp.round(d[2] / box_len[2])
        return d

    return separation


@functools.cache
def make_force_kernel(law: ContactLaw):
    """Kernel factory: the force kernel specialised for ``law`` (cached per law)."""
    ft = law.float_type
    cl = make_contact_law(law)
    vec3 = cl["vec3"]
    PairParams = cl["PairParams"]
    contact_pair = cl["contact_pair"]
    separation = make_geometry(law)
    px, py, pz = law.periodic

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
    def rolling_inertia(inv_m: ft, inv_i: ft, rad: ft):
        # I + m R^2 of one sphere, from its inverse mass and inverse inertia
        val = ft(0.0)
        if inv_m > ft(0.0):
            val = ft(1.0) / inv_i + rad * rad / inv_m
        return val

    @wp.kernel(enable_backward=False, module="unique")
    def contact_forces(
        # Model:
        particle_count: int,
        particle_radius: wp.array(dtype=ft),
        particle_inv_mass: wp.array(dtype=ft),
        particle_inv_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32),
        wall_count: int,
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        material_count: int,
        pair_params: wp.array(dtype=PairParams),
        dt: ft,
        # Cell list (law.pairs):
        domain_lo: vec3,
        box_len: vec3,
        inv_h: vec3,
        dims: wp.vec3i,
        cell_count: wp.array(dtype=wp.int32),
        cell_particles: wp.array2d(dtype=wp.int32),
        # State in:
        particle_flags: wp.array(dtype=wp.int32),
        particle_x_in: wp.array(dtype=vec3),
        particle_v_in: wp.array(dtype=vec3),
        particle_omega_in: wp.array(dtype=vec3),
        # Contact history (in and out, row i owned by thread i):
        contact_id: wp.array2d(dtype=wp.int32),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        # State out:
        particle_f_out: wp.array(dtype=vec3),
        particle_t_out: wp.array(dtype=vec3),
        contact_count_out: wp.array(dtype=wp.int32),
        particle_e_out: wp.array(dtype=ft),
        max_overlap: ft,
        overflow_out: wp.array(dtype=wp.int32),
        step_in: wp.array(dtype=wp.int64),
        fault_out: wp.array(dtype=wp.int64),
        first: int,
    ):
        i = wp.tid() + first  # this launch covers particles first .. first + dim - 1
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        f_sum = zero
        t_sum = zero
        e_sum = ft(0.0)
        count = int(0)
        k_max = contact_id.shape[1]
        if (particle_flags[i] & FLAG_ACTIVE) == 0 or (particle_flags[i] & FLAG_FIXED) != 0:
            particle_f_out[i] = zero
            if wp.static(law.rotation):
                particle_t_out[i] = zero
            contact_count_out[i] = 0
            particle_e_out[i] = ft(0.0)
            return
        xi = particle_x_in[i]
        vi = particle_v_in[i]
        wi = zero
        if wp.static(law.rotation):
            wi = particle_omega_in[i]
        ri = particle_radius[i]
        mi = particle_material[i]
        inv_mi = particle_inv_mass[i]
        inertia_i = ft(0.0)
        if wp.static("epsd" in law.rolling):
            inertia_i = rolling_inertia(inv_mi, particle_inv_inertia[i], ri)

        # --- plane walls -------------------------------------------------------
        for w in range(wall_count):
            nw = wall_normal[w]
            d = ri - wp.dot(xi - wall_point[w], nw)
            key = wall_key(w)
            if d > ft(0.0):
                if d > max_overlap * ri:
                    overlap_fault(overflow_out, fault_out, i, step_in)
                slot, fresh = take_slot(contact_id, i, key, k_max, overflow_out)
                if slot >= 0:
                    p = pair_params[material_count * material_count + wall_material[w] * material_count + mi]
                    s, r = load_springs(contact_shear, contact_roll, i, slot, fresh)
                    f, f_t, m, s1, r1, ai, aj = contact_pair(
                        p, nw, d, ri, ft(0.0), True, vi, wi, zero, zero, inertia_i, s, r, dt
                    )
                    f_sum = f_sum + f
                    if wp.static(law.rotation):
                        t_sum = t_sum + wp.cross(-ai * nw, f_t) + m
                    if wp.static(law.tangential):
                        contact_shear[i, slot] = s1
                    if wp.static(law.rolling_spring):
                        contact_roll[i, slot] = r1
                    e_sum = e_sum + stored_energy(p, d, ri, s1, r1)
                    count += 1
            else:
                slot = find_slot(contact_id, i, key, k_max)
                if slot >= 0:
                    contact_id[i, slot] = SLOT_FREE

        # --- particle-particle (exact all-pairs search) -------------------------
        if wp.static(law.pairs):
            # free the slots of contacts that opened
            for k in range(k_max):
                j = contact_id[i, k]
                if j >= 0:
                    dj = ri + particle_radius[j] - wp.length(separation(xi, particle_x_in[j], box_len))
                    if dj <= ft(0.0) or (particle_flags[j] & FLAG_ACTIVE) == 0:
                        contact_id[i, k] = SLOT_FREE
            cx = wp.clamp(int(wp.floor((xi[0] - domain_lo[0]) * inv_h[0])), 0, dims[0] - 1)
            cy = wp.clamp(int(wp.floor((xi[1] - domain_lo[1]) * inv_h[1])), 0, dims[1] - 1)
            cz = wp.clamp(int(wp.floor((xi[2] - domain_lo[2]) * inv_h[2])), 0, dims[2] - 1)
            cap = cell_particles.shape[1]
            # the 27 cells around i, z-major then y then x: clipped to the grid along a bounded axis
            # (nested clipped ranges: 1.45x faster than one loop over 27 offsets with a bounds test,
            # measured on the rough pile), wrapped along a periodic one (dims >= 3 there)
            z0 = wp.max(cz - 1, 0)
            z1 = wp.min(cz + 2, dims[2])
            y0 = wp.max(cy - 1, 0)
            y1 = wp.min(cy + 2, dims[1])
            x0 = wp.max(cx - 1, 0)
            x1 = wp.min(cx + 2, dims[0])
            if wp.static(pz):
                z0 = cz - 1
                z1 = cz + 2
            if wp.static(py):
                y0 = cy - 1
                y1 = cy + 2
            if wp.static(px):
                x0 = cx - 1
                x1 = cx + 2
            for mz in range(z0, z1):
                nz = mz
                if wp.static(pz):
                    nz = (mz + dims[2]) % dims[2]
                for my in range(y0, y1):
                    ny = my
                    if wp.static(py):
                        ny = (my + dims[1]) % dims[1]
                    row = (nz * dims[1] + ny) * dims[0]
                    for mx in range(x0, x1):
                        nx = mx
                        if wp.static(px):
                            nx = (mx + dims[0]) % dims[0]
                        cell = row + nx
                        for q in range(wp.min(cell_count[cell], cap)):
                            j = cell_particles[cell, q]
                            rj = particle_radius[j]
                            delta = separation(xi, particle_x_in[j], box_len)
                            reach = ri + rj
                            dist2 = wp.dot(delta, delta)
                            if j == i or dist2 >= reach * reach:
                                continue
                            dist = wp.sqrt(dist2)
                            d = reach - dist
                            if d > ft(0.0) and dist > ft(0.0):
                                if d > max_overlap * wp.min(ri, rj):
                                    overlap_fault(overflow_out, fault_out, i, step_in)
                                slot, fresh = take_slot(contact_id, i, j, k_max, overflow_out)
                                if slot >= 0:
                                    # canonical orientation: evaluate as (lo, hi), n from hi to lo
                                    lo = wp.min(i, j)
                                    hi = wp.max(i, j)
                                    n = delta / dist  # x_lo - x_hi = +-delta exactly
                                    if i != lo:
                                        n = -n
                                    mlo = particle_material[lo]
                                    mhi = particle_material[hi]
                                    p = pair_params[mlo * material_count + mhi]
                                    wlo = zero
                                    whi = zero
                                    if wp.static(law.rotation):
                                        wlo = particle_omega_in[lo]
                                        whi = particle_omega_in[hi]
                                    inertia_r = ft(0.0)
                                    if wp.static("epsd" in law.rolling):
                                        ilo = rolling_inertia(particle_inv_mass[lo], particle_inv_inertia[lo], particle_radius[lo])
                                        ihi = rolling_inertia(particle_inv_mass[hi], particle_inv_inertia[hi], particle_radius[hi])
                                        inertia_r = ilo * ihi / (ilo + ihi)
                                        if particle_inv_mass[lo] == ft(0.0):
                                            inertia_r = ihi
                                        if particle_inv_mass[hi] == ft(0.0):
                                            inertia_r = ilo
                                    s, r = load_springs(contact_shear, contact_roll, i, slot, fresh)
                                    f, f_t, m, s1, r1, alo, ahi = contact_pair(
                                        p, n, d, particle_radius[lo], particle_radius[hi], False,
                                        particle_v_in[lo], wlo, particle_v_in[hi], whi, inertia_r, s, r, dt,
                                    )
                                    if i == lo:
                                        f_sum = f_sum + f
                                        if wp.static(law.rotation):
                                            t_sum = t_sum + wp.cross(-alo * n, f_t) + m
                                    else:
                                        f_sum = f_sum - f
                                        if wp.static(law.rotation):
                                            t_sum = t_sum + wp.cross(-ahi * n, f_t) - m
                                    if wp.static(law.tangential):
                                        contact_shear[i, slot] = s1
                                    if wp.static(law.rolling_spring):
                                        contact_roll[i, slot] = r1
                                    # each particle holds half of the pair's energy
                                    e_sum = e_sum + ft(0.5) * stored_energy(p, d, rj * ri / (ri + rj), s1, r1)
                                    count += 1

        particle_f_out[i] = f_sum
        if wp.static(law.rotation):
            particle_t_out[i] = t_sum
        contact_count_out[i] = count
        particle_e_out[i] = e_sum

    return contact_forces


def launch_contact_forces(law: ContactLaw, model, state, dt, first: int = 0, count: int | None = None,
                          record: bool = False):
    """Launch the force kernel of ``law`` over particles first .. first + count - 1 (default: all);
    ``record``: return a ``wp.Launch`` to replay instead of launching (``model``/``state``: rollsim containers)."""
    g = model.grid
    return wp.launch(
        make_force_kernel(law),
        dim=model.particle_count - first if count is None else count,
        inputs=[
            model.particle_count,
            model.particle_radius,
            model.particle_inv_mass,
            model.particle_inv_inertia,
            model.particle_material,
            model.wall_count,
            model.wall_point,
            model.wall_normal,
            model.wall_material,
            model.material_count,
            model.pair_params,
            law.float_type(dt),
            g.lo,
            g.length,
            g.inv_h,
            g.dims,
            state.cell_count,
            state.cell_particles,
            state.particle_flags,
            state.particle_x,
            state.particle_v,
            state.particle_omega,
            state.contact_id,
            state.contact_shear,
            state.contact_roll,
            state.particle_f,
            state.particle_t,
            state.contact_count,
            state.particle_e,
            law.float_type(model.max_overlap),
            state.overflow,
            state.step,
            state.fault,
            int(first),
        ],
        device=model.device,
        record_cmd=record,
    )
