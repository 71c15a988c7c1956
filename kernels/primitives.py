"""Shared device primitives: particle flags, history keys, fault codes, the periodic separation, the
moving-particle test, the index form, the code fence, and the one-kernel step's share vectors.

Every other kernel module imports from here; this module imports no other kernel module, so
``kernels/`` has no import cycle.  Factories take the scene's ``ContactLaw`` (``contact_law.py``) as
their argument and read only its fields.
"""

import functools

import warp as wp

# particle_flags bits
FLAG_ACTIVE = 1
FLAG_FIXED = 2
FLAG_ASLEEP = 4  # a moving particle held at rest while its neighbourhood is at rest (``sleep.py``)
# a row entry that holds no partner (rows are sorted and end at the first free entry)
SLOT_FREE = -1
# overflow codes: 1 contact-slot overflow, 2 cell overflow (``neighbours.py``), 3 and 4 the integrator's
# guards (``integrate.py``), 5 an overlap deeper than MAX_OVERLAP x the smaller radius (the force kernels).
# The first code of a chunk stays (each writer writes only over 0): a capacity overflow drops contacts, and
# the overlaps that follow from it in the same chunk must not read as a blow-up (the solver widens the rows
# or cells and runs the chunk again), while a blow-up's crowding must not read as a capacity overflow
FAULT_OVERLAP = 5
MAX_OVERLAP = 0.5


@wp.func
def wall_key(w: int):
    """History key of wall ``w`` (distinct from particle indices and from a free slot)."""
    return -2 - w


@wp.func
def is_moving(flags: wp.int32):
    """Whether a particle with these flags takes steps: active and not fixed."""
    return (flags & FLAG_ACTIVE) != 0 and (flags & FLAG_FIXED) == 0


@wp.func
def is_asleep(flags: wp.int32):
    """Whether a particle sleeps (``sleep.py``): held at rest, not integrated."""
    return (flags & FLAG_ASLEEP) != 0


@wp.func
def index_hint(i: int):
    """``i``, an index that is never negative, in a form that lets the compiler see it: Warp wraps a
    negative array index (``a[i]`` with i < 0 reads ``a[i + n]``), a few instructions per access
    unless the compiler proves i >= 0; max(i, 0) is i here and proves it for every access through
    i.  With row loops written as counted ``while`` loops (whose counter the compiler sees starting at
    0) it made the one-kernel step about 10 % faster with the same bits (an A/B of the two revisions on
    the speed pack, interleaved in one process).  An index read from memory (a candidate from a cell
    slot in the list rebuild, ``neighbours.build_rows``) needs it too: nothing else tells the compiler
    its sign."""
    return wp.max(i, 0)


@functools.cache
def make_geometry(law):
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


@wp.func_native('asm volatile("");')
def code_fence():
    """Nothing: an empty volatile statement, which the C++ compiler may not remove, move or merge, so that
    two otherwise identical copies of code stay apart (``rows.make_row_pass``).  It emits no instruction."""
    ...


def share_vector(law):
    """The one-kernel step's per-particle share: (F_x, F_y, F_z, T_x, T_y, T_z, energy, contacts), one
    vector (64 bytes in float64: one cache line per partner update)."""
    return wp.types.vector(8, law.float_type)


@functools.cache
def make_deferred_struct(law):
    """The threaded one-kernel step's deferred shares (``step_threads.py``; set at each list rebuild by
    ``neighbours.mark_deferred``): ``defer`` (N, int8) 1 for a particle that the row of another thread's
    particle lists; ``slot`` (N, K) the share slot of an owned entry whose partner is deferred; per
    deferred particle the first of its slots (``head``, -1: none) and each slot's next (``link``), in
    owner order; ``share`` the slots (zero between steps; a slot with no contact this step stays zero);
    ``partner`` the per-particle mirror sums of the partners that are not deferred (``State.share``)."""
    Share = share_vector(law)

    @wp.struct
    class Deferred:
        defer: wp.array(dtype=wp.int8)
        slot: wp.array2d(dtype=wp.int32)
        head: wp.array(dtype=wp.int32)
        link: wp.array(dtype=wp.int32)
        share: wp.array(dtype=Share)
        partner: wp.array(dtype=Share)

    return Deferred
