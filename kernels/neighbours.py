"""Neighbour search: Verlet lists with a skin, rebuilt on a displacement trigger, by kernels only.

Each particle i owns one row of K entries (``contact_id (N, K)``): the keys of every partner
that can touch it before the next rebuild, sorted ascending and ended by ``SLOT_FREE`` (-1)
when the row is not full.  A key is a particle index ``j >= 0`` or a wall ``w`` as ``-2 - w``.
The contact history lives in the entries (``contact_shear``, ``contact_roll``,
``contact_touch``: 1 while the pair is in contact), so the force kernel reads a contact's
springs where it reads the partner, without searching.

Cut-off and trigger (Verlet 1967; Allen & Tildesley 1987, sec. 5.3; LIGGGHTS ``neighbor
skin bin`` with ``neigh_modify delay 0``).  Each particle has a reference position ``x_ref``, its
position when its row was last set; a row lists partner j when

    |x_ref_i - x_ref_j| < R_i + R_j + s      (s: the skin; wall w: overlap > -s, ``walls.wall_listed``)

(minimum image along periodic axes).  The integrator flags a rebuild as soon as any particle is more
than s/2 from its reference, so an unlisted pair is apart by more than R_i + R_j + s - s/2 - s/2:
every contact is in the lists.

The rebuild (flagged steps only; every kernel reads ``rebuild[0]`` and returns at once otherwise, so a
captured step contains the same launches on every step).  ``rebuild[0]`` is ``REBUILD_FULL`` (every
row: the host asked, after it changed particles) or ``REBUILD_MOVED`` (the integrator's trigger):

0. with partial rebuilds only (``Solver(partial_rebuild=f)``, owner rows), a ``REBUILD_MOVED`` rebuild:
   ``select_moved`` marks the moving particles more than f s from their references (``moved = 1``)
   and moves their references to their positions; ``choose_rebuild`` makes it a full rebuild when more
   than ``PARTIAL_FULL_ABOVE`` of the moving particles moved.  The others keep their references (each
   within f s <= s/2 of its position), so the trigger's bound holds for every pair;
1. ``clear_cells``      count[c] = 0 for every slot of the cell table (cells: side h >= 2 R_max + s);
2. ``bin_particles``    each active particle takes a place in the cell of its reference (a full
                        rebuild first sets every reference to the position) with an atomic counter (an
                        overfull slot sets ``overflow[0] = 2``: never silent);
3. ``mark_rows``        (a partial rebuild, one pass in index order) builds each moved particle's row (as
                        in 4, from its cells) and marks each row of a particle that did not move but must
                        change (``MARK_EDIT``): one that lists a moved particle (its entry may go) or comes
                        within reach of a moved one's new reference (an entry to add: the moved row's own
                        scan finds it and appends the moved particle to the row's edit list).  A pair of two
                        particles that did not move keeps its entry;
4. ``build_rows``       every row of a full rebuild, the marked ones of a partial one: row i is copied
                        aside (``scratch_*``: a row per launch on the CPU, which runs its rows one after
                        the other; a row per particle on CUDA), and its keys are found again: from the
                        walls and the 27 cells around i's reference by insertion in key order
                        (``scan_row``), or, for a marked row, its old keys less the moved (and removed)
                        particles merged with its edit list (``edit_row``: the same keys without the cells;
                        a row whose list found the edit pool full, ``MARK_REBUILD``, is scanned instead).
                        Each entry takes the history of the same key in the old row (a merge of two sorted
                        rows), or none (a new entry: not in contact).  A row with more than K partners sets
                        ``overflow[0] = 1``.  A fixed particle gets an empty row (its moving partners own
                        their contacts with it);
5. ``link_rows``        after every row is built: for each entry j > i of row i (a pair that
                        row i evaluates, ``rows.py``), ``contact_mirror[i, k]`` = the position of
                        i in row j, where the force pass writes the partner's share.  Rows are
                        symmetric (the same cut-off test on the same positions), so i is there.

After a partial rebuild every row is again exactly the set its cut-off test gives on the references, as
after a full one, so the contacts, their history and the sums are those of rebuilding every row, bit for
bit (``tests/test_partial_rebuild.py``); only the rows' far entries differ.

Owner rows (``owned_only``, the one-kernel step of the CPU, ``step_one_kernel.pair_step`` / ``step_threads.pair_threads``): a row
lists only the partners it evaluates (``rows.owns``: walls, partners of higher index, fixed
partners), about half a Verlet row: no mirror entries, no ``link_rows``, half the row memory
streamed per step.  The two-pass step (CUDA) needs full rows (the mirror entries).  The
sums do not change: a particle's force is its mirror shares in owner order, then its owned entries
in row order, either way (``tests/test_threads.py``: bitwise).

The cell table (``cell_slot``).  Dense: cell (cx, cy, cz) of the box is slot (cz ny + cy) nx + cx, one
per cell of the box, whose count grows with the box's volume.  Hashed: slot
h(cx, cy, cz) & (T - 1), with h = (73856093 cx) xor (19349663 cy) xor (83492791 cz) in 32-bit unsigned
arithmetic (Teschner et al. 2003, "Optimized spatial hashing for collision detection of deformable
objects") and T a power of two >= 2 N: any box, memory that grows with N.  Cells that collide share a
slot, so a slot may hold particles of far cells (the distance test rejects them) and two of the 27
neighbour cells may be one slot (``insert_key`` skips a key already in the row).  Either way a row is
the same sorted set of keys, so the table changes no bit of a trajectory (``tests/test_neighbours.py``).

Because a row is sorted by key and holds every partner in reach, the forces, their summation
order and the history do not depend on when the rebuilds happen: a run that rebuilds every
step (s = 0) is bitwise the same as one with a skin (``tests/test_neighbours.py``), the order of
the atomics in the binning does not matter (CPU threads, CUDA), and a checkpoint needs no list.

Particles outside the domain box are removed after each step, by the last force pass
(``keep_in_domain``: flag cleared, row emptied, counted; the partners let their entries go at
their next pass), and by ``remove_outside`` at the start of each ``run()``; along a periodic axis
(``law.periodic``) they are wrapped back instead,
x <- lo + (x - lo) - L floor((x - lo) / L).  Cells may be boxes: a periodic axis needs a whole
number of cells, at least 3, across its length.  wp.HashGrid would do the binning too, but
its CPU build is a host call that a CPU graph does not record.

Why one module of about 880 lines: the rebuild's kernels (the partial rebuild's choice, binning, row
building, linking, removal, the deferred marking) share the cell layout and the row invariants above, and
must change together.
"""

import collections
import functools

import warp as wp

from .contact_law import ContactLaw
from .primitives import FLAG_ACTIVE, FLAG_FIXED, SLOT_FREE, index_hint, is_moving, make_geometry
from .walls import make_wall_functions, make_wall_shape_struct

# rebuild flags (an int32 array of 3): [0] rebuild in this step, [1] requested for the next step
# (set by the integrator), [2] rebuilds done so far
REBUILD_NOW, REBUILD_NEXT, REBUILD_COUNT = 0, 1, 2
# the values of rebuild[0]: the integrator's request (a particle moved more than s/2: with partial rebuilds
# only the rows around the particles that moved are rebuilt) and a full rebuild (every row: the host's
# request after it changed particles, or a partial rebuild with too many particles moved)
REBUILD_MOVED, REBUILD_FULL = 1, 2
# the rebuild statistics (``State.rebuild_stats``, int64): [0] particles moved in this rebuild, [1] moving
# particles in it (both reset by ``choose_rebuild``), [2] rows rebuilt so far, [3] partial rebuilds so far
STAT_MOVED, STAT_MOVING, STAT_ROWS, STAT_PARTIAL = 0, 1, 2, 3
# a partial rebuild becomes a full one when more than this fraction of the moving particles moved
PARTIAL_FULL_ABOVE = 0.5
# a particle's mark in a partial rebuild (``State.moved``): moved (its row from the cells), its row from the cells
# (the edit pool was full), its row edited (``mark_rows``); 0: the row stays
MARK_MOVED, MARK_REBUILD, MARK_EDIT = 1, 2, 3


@wp.kernel(enable_backward=False)
def clear_cells(
    # State in:
    rebuild: wp.array(dtype=wp.int32),
    # State out:
    cell_count: wp.array(dtype=wp.int32),
):
    if rebuild[REBUILD_NOW] == 0:
        return
    cell_count[wp.tid()] = 0


@wp.func
def finish_step(rebuild: wp.array(dtype=wp.int32), step: wp.array(dtype=wp.int64)):
    """End of a step: count the rebuild done, pass the integrator's request on to the next step,
    advance the device-side step counter."""
    rebuild[REBUILD_COUNT] = rebuild[REBUILD_COUNT] + wp.min(rebuild[REBUILD_NOW], 1)
    rebuild[REBUILD_NOW] = rebuild[REBUILD_NEXT]
    rebuild[REBUILD_NEXT] = 0
    step[0] = step[0] + wp.int64(1)


@wp.kernel(enable_backward=False)
def end_step(
    # State out:
    rebuild: wp.array(dtype=wp.int32),
    step: wp.array(dtype=wp.int64),
):
    """``finish_step`` as its own launch (the one-kernel pair step does it in its last particle)."""
    finish_step(rebuild, step)


@wp.kernel(enable_backward=False)
def request_rebuild(
    # State out:
    rebuild: wp.array(dtype=wp.int32),
):
    """Rebuild every row in the next step (after the host changed particles: insertion, a restore, a sort)."""
    rebuild[REBUILD_NOW] = REBUILD_FULL


@functools.cache
def make_domain_keeper(law: ContactLaw):
    """``keep_in_domain(i, ...)``: wrap moving particle i back into the box along the periodic axes,
    x <- lo + (x - lo) - L floor((x - lo) / L); remove it when outside the box (also a NaN): flag
    cleared, row emptied, counted.  Its partners let go of its entries at their next force pass
    (``rows.pair_entry``: an inactive partner is not in contact), so nothing here writes another row."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    periodic = law.periodic

    @wp.func
    def wrap(x: ft, lo: ft, length: ft):
        """x wrapped into [lo, lo + length) (unchanged when inside)."""
        y = x
        if x < lo or x >= lo + length:
            u = x - lo
            u = u - length * wp.floor(u / length)
            if u >= length:  # rounding
                u = ft(0.0)
            y = lo + u
        return y

    @wp.func
    def keep_in_domain(
        i: int,
        domain_lo: vec3,
        domain_hi: vec3,
        box_len: vec3,
        particle_x: wp.array(dtype=vec3),
        particle_flags: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32),
        removed_out: wp.array(dtype=wp.int32),
    ):
        x = particle_x[i]
        if wp.static(periodic[0]):
            x[0] = wrap(x[0], domain_lo[0], box_len[0])
        if wp.static(periodic[1]):
            x[1] = wrap(x[1], domain_lo[1], box_len[1])
        if wp.static(periodic[2]):
            x[2] = wrap(x[2], domain_lo[2], box_len[2])
        if wp.static(periodic[0] or periodic[1] or periodic[2]):
            particle_x[i] = x
        inside = True
        for k in range(3):
            if not (x[k] >= domain_lo[k] and x[k] <= domain_hi[k]):  # also catches NaN
                inside = False
        if not inside:
            particle_flags[i] = 0
            contact_id[i, 0] = SLOT_FREE
            wp.atomic_add(removed_out, 0, 1)

    return keep_in_domain


GridKernels = collections.namedtuple(
    "GridKernels", "remove_outside select_moved choose_rebuild bin_particles mark_rows build_rows link_rows")


@functools.cache
def make_grid_kernels(law: ContactLaw) -> GridKernels:
    """The rebuild's per-law kernels (``clear_cells``, ``end_step``, ``request_rebuild`` and ``mark_deferred``
    are the same for every law)."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    periodic = law.periodic
    px, py, pz = periodic
    separation = make_geometry(law)

    keep_in_domain = make_domain_keeper(law)
    WallShape = make_wall_shape_struct(law)
    wall_listed = make_wall_functions(law).wall_listed

    @wp.func
    def cell_of(x: vec3, domain_lo: vec3, inv_h: vec3, dims: wp.vec3i):
        """The cell (cx, cy, cz) holding x, clamped to the grid."""
        return wp.vec3i(wp.clamp(int(wp.floor((x[0] - domain_lo[0]) * inv_h[0])), 0, dims[0] - 1),
                        wp.clamp(int(wp.floor((x[1] - domain_lo[1]) * inv_h[1])), 0, dims[1] - 1),
                        wp.clamp(int(wp.floor((x[2] - domain_lo[2]) * inv_h[2])), 0, dims[2] - 1))

    @wp.func
    def cell_slot(cx: int, cy: int, cz: int, dims: wp.vec3i, table_mask: int):
        """The table slot of cell (cx, cy, cz): its index in the box (dense, ``table_mask`` < 0) or its
        spatial hash masked to the table (module docstring)."""
        slot = (cz * dims[1] + cy) * dims[0] + cx
        if table_mask >= 0:
            h = (wp.uint32(cx) * wp.uint32(73856093)) ^ (wp.uint32(cy) * wp.uint32(19349663)) ^ \
                (wp.uint32(cz) * wp.uint32(83492791))
            slot = int(h & wp.uint32(table_mask))
        return slot

    @wp.kernel(enable_backward=False, module="unique")
    def remove_outside(
        # Model:
        domain_lo: vec3,
        domain_hi: vec3,
        box_len: vec3,
        # State out:
        particle_x: wp.array(dtype=vec3),
        particle_flags: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32),
        removed_out: wp.array(dtype=wp.int32),
    ):
        """``keep_in_domain`` for every moving particle: at the start of each ``run()`` (positions the host
        set); within a run the last force pass applies it after each particle's step."""
        i = wp.tid()
        f = particle_flags[i]
        if is_moving(f):
            keep_in_domain(i, domain_lo, domain_hi, box_len, particle_x, particle_flags, contact_id, removed_out)

    @wp.func
    def stencil(cc: wp.vec3i, dims: wp.vec3i):
        """The 27 cells around cell cc as index ranges [lo, hi) per axis: clipped to the grid along a bounded
        axis, unwrapped along a periodic one (``wrap_cell`` takes each back into the grid)."""
        lo = wp.vec3i(wp.max(cc[0] - 1, 0), wp.max(cc[1] - 1, 0), wp.max(cc[2] - 1, 0))
        hi = wp.vec3i(wp.min(cc[0] + 2, dims[0]), wp.min(cc[1] + 2, dims[1]), wp.min(cc[2] + 2, dims[2]))
        if wp.static(px):
            lo[0] = cc[0] - 1
            hi[0] = cc[0] + 2
        if wp.static(py):
            lo[1] = cc[1] - 1
            hi[1] = cc[1] + 2
        if wp.static(pz):
            lo[2] = cc[2] - 1
            hi[2] = cc[2] + 2
        return lo, hi

    @wp.func
    def wrap_cell(m: int, n: int, periodic: wp.bool):
        """Cell index m of an axis of n cells, wrapped when the axis is periodic."""
        out = m
        if periodic:
            out = (m + n) % n
        return out

    @wp.kernel(enable_backward=False, module="unique")
    def select_moved(
        # Model:
        moved_sq: ft,
        box_len: vec3,
        # State in:
        rebuild: wp.array(dtype=wp.int32),
        particle_flags: wp.array(dtype=wp.int32),
        particle_x: wp.array(dtype=vec3),
        # State out:
        x_ref: wp.array(dtype=vec3),
        moved: wp.array(dtype=wp.int8),
        stats: wp.array(dtype=wp.int64),
    ):
        """A partial rebuild's first pass (``rebuild[0] == REBUILD_MOVED``): ``moved[i] = 1`` for a moving
        particle more than sqrt(moved_sq) from its reference position, which becomes its position; 0 for
        the rest (``mark_rows`` then marks the rows that list a moved particle or come into its reach)."""
        if rebuild[REBUILD_NOW] != REBUILD_MOVED:
            return
        i = wp.tid()
        m = wp.int8(0)
        if is_moving(particle_flags[i]):
            wp.atomic_add(stats, STAT_MOVING, wp.int64(1))
            x = particle_x[i]
            u = separation(x, x_ref[i], box_len)
            if wp.dot(u, u) > moved_sq:
                m = wp.int8(MARK_MOVED)
                x_ref[i] = x
                wp.atomic_add(stats, STAT_MOVED, wp.int64(1))
        moved[i] = m

    @wp.kernel(enable_backward=False, module="unique")
    def choose_rebuild(
        # Model:
        full_above: float,
        # State out:
        rebuild: wp.array(dtype=wp.int32),
        stats: wp.array(dtype=wp.int64),
    ):
        """After ``select_moved`` (dim 1): a partial rebuild with more than ``full_above`` of the moving
        particles moved becomes a full one, where rebuilding every row costs less than finding the few
        that need none."""
        if rebuild[REBUILD_NOW] != REBUILD_MOVED:
            return
        moved = stats[STAT_MOVED]
        if float(moved) > full_above * float(stats[STAT_MOVING]):
            rebuild[REBUILD_NOW] = REBUILD_FULL
        else:
            stats[STAT_PARTIAL] = stats[STAT_PARTIAL] + wp.int64(1)
            stats[STAT_ROWS] = stats[STAT_ROWS] + moved
        stats[STAT_MOVED] = wp.int64(0)
        stats[STAT_MOVING] = wp.int64(0)

    @wp.kernel(enable_backward=False, module="unique")
    def bin_particles(
        # Model:
        domain_lo: vec3,
        inv_h: vec3,
        dims: wp.vec3i,
        table_mask: int,
        # State in:
        rebuild: wp.array(dtype=wp.int32),
        particle_x: wp.array(dtype=vec3),
        particle_flags: wp.array(dtype=wp.int32),
        # In:
        partial: int,
        # State out:
        x_ref: wp.array(dtype=vec3),
        cell_count: wp.array(dtype=wp.int32),
        cell_particles: wp.array2d(dtype=wp.int32),
        stats: wp.array(dtype=wp.int64),
        overflow_out: wp.array(dtype=wp.int32),
    ):
        """Each active particle into the cell of its reference position, which a full rebuild (or a solver
        without partial rebuilds) first sets to its position."""
        if rebuild[REBUILD_NOW] == 0:
            return
        i = wp.tid()
        f = particle_flags[i]
        if (f & FLAG_ACTIVE) == 0:
            return
        x = x_ref[i]
        if partial == 0 or rebuild[REBUILD_NOW] == REBUILD_FULL:
            x = particle_x[i]
            x_ref[i] = x
            if partial != 0 and (f & FLAG_FIXED) == 0:
                wp.atomic_add(stats, STAT_ROWS, wp.int64(1))
        cc = cell_of(x, domain_lo, inv_h, dims)
        c = cell_slot(cc[0], cc[1], cc[2], dims, table_mask)
        slot = wp.atomic_add(cell_count, c, 1)
        if slot < cell_particles.shape[1]:
            cell_particles[c, slot] = i
        else:
            if overflow_out[0] == 0:  # the first cause of a chunk is the one reported (``primitives``)
                overflow_out[0] = 2

    @wp.func
    def insert_key(contact_id: wp.array2d(dtype=wp.int32), i: int, n: int, key: int,
                   overflow: wp.array(dtype=wp.int32)):
        """Insert ``key`` into the sorted first n entries of row i; returns the new length.  A key already
        there is not inserted again (a hashed cell table can show one slot twice)."""
        b = n - 1
        while b >= 0:
            if contact_id[i, b] <= key:
                break
            b -= 1
        out = n
        if b >= 0 and contact_id[i, b] == key:
            out = n
        elif n >= contact_id.shape[1]:
            if overflow[0] == 0:
                overflow[0] = 1
        else:
            e = n - 1
            while e > b:
                contact_id[i, e + 1] = contact_id[i, e]
                e -= 1
            contact_id[i, b + 1] = key
            out = n + 1
        return out

    @wp.func
    def add_to_edit(j: int, i: int, moved: wp.array(dtype=wp.int8), edit_ends: wp.array2d(dtype=wp.int32),
                    edit_pool: wp.array2d(dtype=wp.int32), edit_used: wp.array(dtype=wp.int32),
                    stats: wp.array(dtype=wp.int64)):
        """Moved particle i is in reach of row j (j < i, which did not move): row j is marked ``MARK_EDIT``
        and i appended to its edit list, once (a hashed table can show one slot twice); when the pool is
        full, row j is marked ``MARK_REBUILD`` instead (its row from the cells)."""
        if moved[j] == wp.int8(0):
            moved[j] = wp.int8(MARK_EDIT)
            wp.atomic_add(stats, STAT_ROWS, wp.int64(1))
        head = edit_ends[j, 0]
        tail = index_hint(edit_ends[j, 1])
        again = False
        if head >= 0:
            again = edit_pool[tail, 0] == i
        if not again:
            c = edit_used[0]
            if c < edit_pool.shape[0]:
                edit_used[0] = c + 1
                edit_pool[c, 0] = i
                edit_pool[c, 1] = -1
                if head < 0:
                    edit_ends[j, 0] = c
                else:
                    edit_pool[tail, 1] = c
                edit_ends[j, 1] = c
            else:
                moved[j] = wp.int8(MARK_REBUILD)

    @wp.func
    def scan_row(skin: ft, particle_radius: wp.array(dtype=ft), wall_count: int, wall_point: wp.array(dtype=vec3),
                 wall_normal: wp.array(dtype=vec3), wall_shape: WallShape, domain_lo: vec3, box_len: vec3, inv_h: vec3,
                 dims: wp.vec3i, table_mask: int, cell_count: wp.array(dtype=wp.int32),
                 cell_particles: wp.array2d(dtype=wp.int32), particle_flags: wp.array(dtype=wp.int32),
                 x_ref: wp.array(dtype=vec3), owned_only: int, contact_id: wp.array2d(dtype=wp.int32),
                 overflow_out: wp.array(dtype=wp.int32), i: int, marks: int, moved: wp.array(dtype=wp.int8),
                 edit_ends: wp.array2d(dtype=wp.int32), edit_pool: wp.array2d(dtype=wp.int32),
                 edit_used: wp.array(dtype=wp.int32), stats: wp.array(dtype=wp.int64)):
        """Row i's keys from the walls and the 27 cells around its reference, by insertion in key order (the
        row rebuilt from the cells); returns its length.  With ``marks`` (a moved particle's row in
        ``mark_rows``), each moving j < i that did not move and is in reach is also given i in its edit list
        (``add_to_edit``), from the same scan."""
        xi = x_ref[i]  # the rows are those of the reference positions (``bin_particles``, ``select_moved``)
        ri = particle_radius[i]
        n = int(0)
        for w in range(wall_count):
            # t = 0: a wall whose place changes with t (a translating one) is listed whatever its place
            if wall_listed(wall_point, wall_normal, wall_shape, w, xi, ri, ft(0.0), skin):
                n = insert_key(contact_id, i, n, -2 - w, overflow_out)
        lo, hi = stencil(cell_of(xi, domain_lo, inv_h, dims), dims)
        cap = cell_particles.shape[1]
        for mz in range(lo[2], hi[2]):
            nz = wrap_cell(mz, dims[2], pz)
            for my in range(lo[1], hi[1]):
                ny = wrap_cell(my, dims[1], py)
                for mx in range(lo[0], hi[0]):
                    cell = index_hint(cell_slot(wrap_cell(mx, dims[0], px), ny, nz, dims, table_mask))
                    q_end = wp.min(cell_count[cell], cap)
                    q = int(0)
                    while q < q_end:
                        j = index_hint(cell_particles[cell, q])
                        keep = j != i
                        lower = False  # a moving j < i that did not move: its row may gain i (``marks``)
                        if owned_only != 0 and j < i:
                            fj = particle_flags[j]
                            keep = (fj & FLAG_FIXED) != 0  # a moving j < i owns the pair
                            if marks != 0 and is_moving(fj):
                                mj = moved[j]
                                lower = mj == wp.int8(0) or mj == wp.int8(MARK_EDIT)
                        if keep or lower:
                            delta = separation(xi, x_ref[j], box_len)
                            reach = ri + particle_radius[j] + skin
                            if wp.dot(delta, delta) < reach * reach:
                                if keep:
                                    n = insert_key(contact_id, i, n, j, overflow_out)
                                else:
                                    add_to_edit(j, i, moved, edit_ends, edit_pool, edit_used, stats)
                        q += 1
        return n

    @wp.func
    def edit_row(contact_id: wp.array2d(dtype=wp.int32), scratch_id: wp.array2d(dtype=wp.int32),
                 particle_flags: wp.array(dtype=wp.int32), moved: wp.array(dtype=wp.int8),
                 edit_ends: wp.array2d(dtype=wp.int32), edit_pool: wp.array2d(dtype=wp.int32), i: int, sr: int,
                 overflow_out: wp.array(dtype=wp.int32)):
        """Row i of a particle that did not move (``MARK_EDIT``): its old entries (scratch row ``sr``) with
        walls and active partners that did not move, merged in key order with its edit list (the moved
        partners in reach, ``mark_rows``; the two sets are disjoint); returns its length.  The same keys as
        ``scan_row`` finds, without the cells."""
        k_max = contact_id.shape[1]
        n = int(0)
        o = int(0)
        c = edit_ends[i, 0]
        while True:
            ko = int(SLOT_FREE)  # the next kept old entry
            while o < k_max:
                key = scratch_id[sr, o]
                if key == SLOT_FREE:
                    o = k_max
                elif key < 0:
                    ko = key
                    break
                elif moved[key] != wp.int8(MARK_MOVED) and (particle_flags[key] & FLAG_ACTIVE) != 0:
                    ko = key  # (a partner removed since is not binned, so a scan would not find it either)
                    break
                else:
                    o += 1
            if ko == SLOT_FREE and c < 0:
                break
            take_old = c < 0
            if not take_old and ko != SLOT_FREE:
                take_old = ko < edit_pool[index_hint(c), 0]
            key = ko
            if take_old:
                o += 1
            else:
                key = edit_pool[index_hint(c), 0]
                c = edit_pool[index_hint(c), 1]
            if n >= k_max:
                if overflow_out[0] == 0:
                    overflow_out[0] = 1
                break
            contact_id[i, n] = key
            n += 1
        return n

    @wp.func
    def build_row(skin: ft, particle_radius: wp.array(dtype=ft), wall_count: int, wall_point: wp.array(dtype=vec3),
                  wall_normal: wp.array(dtype=vec3), wall_shape: WallShape, domain_lo: vec3, box_len: vec3,
                  inv_h: vec3, dims: wp.vec3i, table_mask: int, cell_count: wp.array(dtype=wp.int32),
                  cell_particles: wp.array2d(dtype=wp.int32), particle_flags: wp.array(dtype=wp.int32),
                  x_ref: wp.array(dtype=vec3), moved: wp.array(dtype=wp.int8), edit_ends: wp.array2d(dtype=wp.int32),
                  edit_pool: wp.array2d(dtype=wp.int32), edit_used: wp.array(dtype=wp.int32),
                  stats: wp.array(dtype=wp.int64), owned_only: int, contact_id: wp.array2d(dtype=wp.int32),
                  contact_touch: wp.array2d(dtype=wp.int8), contact_shear: wp.array2d(dtype=vec3),
                  contact_roll: wp.array2d(dtype=vec3), scratch_id: wp.array2d(dtype=wp.int32),
                  scratch_touch: wp.array2d(dtype=wp.int8), scratch_shear: wp.array2d(dtype=vec3),
                  scratch_roll: wp.array2d(dtype=vec3), overflow_out: wp.array(dtype=wp.int32), i: int, sr: int,
                  edit: wp.bool, marks: int):
        """Moving particle i's row anew, its old row set aside in scratch row ``sr``: its keys by ``edit_row``
        (``edit``) or ``scan_row`` (with ``marks``: the moved row's scan in ``mark_rows``, which also fills
        the edit lists), then each entry's history from the old row."""
        k_max = contact_id.shape[1]
        # the old row aside (its history only where in contact), in the scratch row of this launch (a CPU
        # launch runs its rows one after the other) or of this row (CUDA: every row at once)
        k = int(0)
        while k < k_max:
            key = contact_id[i, k]
            scratch_id[sr, k] = key
            if key == SLOT_FREE:
                break
            t = contact_touch[i, k]
            scratch_touch[sr, k] = t
            if t != wp.int8(0):
                if wp.static(law.tangential):
                    scratch_shear[sr, k] = contact_shear[i, k]
                if wp.static(law.rolling_spring):
                    scratch_roll[sr, k] = contact_roll[i, k]
            k += 1
        n = int(0)
        if edit:
            n = edit_row(contact_id, scratch_id, particle_flags, moved, edit_ends, edit_pool, i, sr, overflow_out)
        else:
            n = scan_row(skin, particle_radius, wall_count, wall_point, wall_normal, wall_shape, domain_lo, box_len,
                         inv_h, dims, table_mask, cell_count, cell_particles, particle_flags, x_ref, owned_only,
                         contact_id, overflow_out, i, marks, moved, edit_ends, edit_pool, edit_used, stats)
        if n < k_max:
            contact_id[i, n] = SLOT_FREE
        # history: each new entry takes the old entry of the same key (both rows sorted)
        zero = vec3(ft(0.0), ft(0.0), ft(0.0))
        o = int(0)
        e = int(0)
        while e < n:
            key = contact_id[i, e]
            found = bool(False)
            while o < k_max:
                old = scratch_id[sr, o]
                if old == SLOT_FREE or old > key:
                    break
                if old == key:
                    found = True
                    break
                o += 1
            t = wp.int8(0)
            if found:
                t = scratch_touch[sr, o]
            contact_touch[i, e] = t
            s = zero
            r = zero
            if t != wp.int8(0):
                if wp.static(law.tangential):
                    s = scratch_shear[sr, o]
                if wp.static(law.rolling_spring):
                    r = scratch_roll[sr, o]
            if wp.static(law.tangential):
                contact_shear[i, e] = s
            if wp.static(law.rolling_spring):
                contact_roll[i, e] = r
            e += 1

    @wp.kernel(enable_backward=False, module="unique")
    def mark_rows(
        # Model:
        skin: ft,
        particle_radius: wp.array(dtype=ft),
        wall_count: int,
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_shape: WallShape,
        box_len: vec3,
        domain_lo: vec3,
        inv_h: vec3,
        dims: wp.vec3i,
        table_mask: int,
        # State in:
        rebuild: wp.array(dtype=wp.int32),
        cell_count: wp.array(dtype=wp.int32),
        cell_particles: wp.array2d(dtype=wp.int32),
        particle_flags: wp.array(dtype=wp.int32),
        x_ref: wp.array(dtype=vec3),
        # In:
        scratch_row: int,
        # State out:
        moved: wp.array(dtype=wp.int8),
        stats: wp.array(dtype=wp.int64),
        edit_ends: wp.array2d(dtype=wp.int32),
        edit_pool: wp.array2d(dtype=wp.int32),
        edit_used: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32),
        contact_touch: wp.array2d(dtype=wp.int8),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        scratch_id: wp.array2d(dtype=wp.int32),
        scratch_touch: wp.array2d(dtype=wp.int8),
        scratch_shear: wp.array2d(dtype=vec3),
        scratch_roll: wp.array2d(dtype=vec3),
        overflow_out: wp.array(dtype=wp.int32),
    ):
        """A partial rebuild's marks and its moved rows (after the binning; owner rows), one launch in index
        order (dim N, CPU).  A moved particle (``MARK_MOVED``) has its row built here, from the cells
        (``build_row``).  The owner row j of a moving particle that did not move changes only in its entries
        with moved particles, since a pair of two that did not move keeps its entry: it is marked
        ``MARK_EDIT`` when it lists a moved one (the entry may go) or comes within reach of a moved one's new
        reference (j < i: an entry to add), and the same scan that builds moved row i appends i to the edit
        list of each such j (``add_to_edit``: ``edit_ends[j]`` holds its head and tail in ``edit_pool``, rows
        (key, next)).  The moved particles are visited in index order, so each list is sorted; ``build_rows``
        merges it into the row's kept entries (``edit_row``).  When the pool is full, the row is rebuilt from
        the cells instead (``MARK_REBUILD``).  Either way every row is again the set of partners within reach
        of the reference positions.  Row j's list is emptied when j is visited, before any i > j appends to
        it; a row marked or built here is read by no later particle of this pass (the marks read the rows
        of particles that did not move, which change in ``build_rows``)."""
        if rebuild[REBUILD_NOW] != REBUILD_MOVED:
            return
        i = index_hint(wp.tid())  # (as in ``build_rows``: the indices are >= 0, the compiler is shown it)
        if i == 0:
            edit_used[0] = 0
        edit_ends[i, 0] = -1
        if moved[i] == wp.int8(MARK_MOVED):
            build_row(skin, particle_radius, wall_count, wall_point, wall_normal, wall_shape, domain_lo, box_len,
                      inv_h, dims, table_mask, cell_count, cell_particles, particle_flags, x_ref, moved, edit_ends,
                      edit_pool, edit_used, stats, 1, contact_id, contact_touch, contact_shear, contact_roll,
                      scratch_id, scratch_touch, scratch_shear, scratch_roll, overflow_out, i,
                      index_hint(scratch_row), False, 1)
        elif is_moving(particle_flags[i]):
            k_end = contact_id.shape[1]
            k = int(0)
            while k < k_end:
                key = contact_id[i, k]
                if key == SLOT_FREE:
                    break
                if key >= 0:
                    if moved[key] == wp.int8(MARK_MOVED):  # (key >= 0 here: no hint needed)
                        moved[i] = wp.int8(MARK_EDIT)
                        wp.atomic_add(stats, STAT_ROWS, wp.int64(1))
                        break
                k += 1

    @wp.kernel(enable_backward=False, module="unique")
    def build_rows(
        # Model:
        skin: ft,
        particle_radius: wp.array(dtype=ft),
        wall_count: int,
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_shape: WallShape,
        domain_lo: vec3,
        box_len: vec3,
        inv_h: vec3,
        dims: wp.vec3i,
        table_mask: int,
        # State in:
        rebuild: wp.array(dtype=wp.int32),
        cell_count: wp.array(dtype=wp.int32),
        cell_particles: wp.array2d(dtype=wp.int32),
        particle_flags: wp.array(dtype=wp.int32),
        x_ref: wp.array(dtype=vec3),
        moved: wp.array(dtype=wp.int8),
        edit_ends: wp.array2d(dtype=wp.int32),
        edit_pool: wp.array2d(dtype=wp.int32),
        edit_used: wp.array(dtype=wp.int32),
        stats: wp.array(dtype=wp.int64),
        # In:
        first: int,
        owned_only: int,
        scratch_row: int,
        partial: int,
        # State out:
        contact_id: wp.array2d(dtype=wp.int32),
        contact_touch: wp.array2d(dtype=wp.int8),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        scratch_id: wp.array2d(dtype=wp.int32),
        scratch_touch: wp.array2d(dtype=wp.int8),
        scratch_shear: wp.array2d(dtype=vec3),
        scratch_roll: wp.array2d(dtype=vec3),
        overflow_out: wp.array(dtype=wp.int32),
    ):
        if rebuild[REBUILD_NOW] == 0:
            return
        # every index of the row, the cell slots and the candidates is >= 0; ``index_hint`` lets the compiler
        # see it (no negative-index wrap per access), and counted while loops keep their counters visible
        i = index_hint(wp.tid() + first)
        # a partial rebuild's marked row that did not move is edited (``mark_rows``); a full one's marks are stale
        edit = False
        if partial != 0 and rebuild[REBUILD_NOW] != REBUILD_FULL:
            mi = moved[i]
            if mi == wp.int8(0) or mi == wp.int8(MARK_MOVED):
                return  # a partial rebuild: this row stays as it is, or ``mark_rows`` built it (it moved)
            edit = mi == wp.int8(MARK_EDIT)
        f = particle_flags[i]
        if not is_moving(f):
            contact_id[i, 0] = SLOT_FREE  # a fixed particle's contacts live in its moving partners' rows
            return
        # the old row's scratch row: this launch's (a CPU launch runs its rows one after the other) or this
        # row's (CUDA: every row at once)
        sr = i
        if scratch_row >= 0:
            sr = scratch_row
        build_row(skin, particle_radius, wall_count, wall_point, wall_normal, wall_shape, domain_lo, box_len, inv_h,
                  dims, table_mask, cell_count, cell_particles, particle_flags, x_ref, moved, edit_ends, edit_pool,
                  edit_used, stats, owned_only, contact_id, contact_touch, contact_shear, contact_roll, scratch_id,
                  scratch_touch, scratch_shear, scratch_roll, overflow_out, i, index_hint(sr), edit, 0)

    @wp.kernel(enable_backward=False, module="unique")
    def link_rows(
        # State in:
        rebuild: wp.array(dtype=wp.int32),
        particle_flags: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32),
        # In:
        first: int,
        # State out:
        contact_mirror: wp.array2d(dtype=wp.int32),
        overflow_out: wp.array(dtype=wp.int32),
    ):
        """After the rows: for each entry j > i of row i (a pair i evaluates, between moving particles),
        the position of i in row j (rows are symmetric: the same cut-off test on the same positions)."""
        if rebuild[REBUILD_NOW] == 0:
            return
        i = wp.tid() + first
        k_max = contact_id.shape[1]
        for k in range(k_max):
            j = contact_id[i, k]
            if j == SLOT_FREE:
                break
            if j > i:
                if (particle_flags[j] & FLAG_FIXED) == 0:
                    q = int(-1)
                    for m in range(k_max):
                        key = contact_id[j, m]
                        if key == i:
                            q = m
                            break
                        if key == SLOT_FREE or key > i:
                            break
                    if q < 0:
                        if overflow_out[0] == 0:  # j's row is full (its overflow is flagged too)
                            overflow_out[0] = 1
                        q = 0
                    contact_mirror[i, k] = q

    return GridKernels(remove_outside, select_moved, choose_rebuild, bin_particles, mark_rows, build_rows, link_rows)


@wp.kernel(enable_backward=False)
def mark_deferred(
    # State in:
    particle_flags: wp.array(dtype=wp.int32),
    contact_id: wp.array2d(dtype=wp.int32),
    # In:
    part: wp.array(dtype=wp.int32),
    # State out:
    defer: wp.array(dtype=wp.int8),
    slot: wp.array2d(dtype=wp.int32),
    head: wp.array(dtype=wp.int32),
    tail: wp.array(dtype=wp.int32),
    link: wp.array(dtype=wp.int32),
    slots_out: wp.array(dtype=wp.int32),
):
    """The deferred shares of the threaded one-kernel step (``step_threads.pair_threads``), after the owner
    rows are rebuilt; dim 1 (one sequential pass, in index order).  ``part[i]``: the thread of
    particle i.  A moving particle j is deferred when the owner row of another thread's particle lists
    it (``defer[j] = 1``).  Then every owned entry (i, k) whose moving partner j is deferred gets the
    next share slot, ``slot[i, k] = c``, appended to j's list (``head[j]``, ``link``) in owner order,
    the order in which one thread adds j's shares.  ``slots_out[0]``: slots needed; none is written
    beyond ``link``'s length (the host grows the slots and marks again)."""
    n = particle_flags.shape[0]
    for i in range(n):
        defer[i] = wp.int8(0)
        head[i] = -1
    for i in range(n):
        for k in range(contact_id.shape[1]):
            j = contact_id[i, k]
            if j == SLOT_FREE:
                break
            if j > i and part[j] != part[i] and is_moving(particle_flags[j]):  # owned; a fixed one takes no share
                defer[j] = wp.int8(1)
    c = int(0)
    cap = link.shape[0]
    for i in range(n):
        for k in range(contact_id.shape[1]):
            j = contact_id[i, k]
            if j == SLOT_FREE:
                break
            if j > i and defer[j] != wp.int8(0):
                if c < cap:
                    slot[i, k] = c
                    link[c] = -1
                    if head[j] < 0:
                        head[j] = c
                    else:
                        link[tail[j]] = c
                    tail[j] = c
                c += 1
    slots_out[0] = c


def launch_remove_outside(law: ContactLaw, model, state, record: bool = False):
    """Wrap/remove every moving particle (``keep_in_domain``): once at the start of a run."""
    g = model.grid
    return wp.launch(make_grid_kernels(law).remove_outside, dim=model.particle_count,
                     inputs=[g.lo, g.hi, g.length, state.particle_x, state.particle_flags, state.contact_id,
                             state.removed], device=model.device, record_cmd=record)


def launch_rebuild(law: ContactLaw, model, state, record: bool = False, rows: bool = True,
                   owned_only: bool = False, partial: float = 0.0):
    """The rebuild launches of a step (each returns at once unless ``rebuild[0]`` is set): with ``partial``
    (owner rows only; a fraction of the skin) the choice of the particles that moved more than that since
    their rows were built, cells, binning, the rows to rebuild; and with ``rows`` the rows and their links
    (the threaded solver launches the rows per range with ``launch_build_rows``).  ``record``: return the
    ``wp.Launch`` objects to replay instead."""
    gk = make_grid_kernels(law)
    g = model.grid
    dev = model.device
    n = model.particle_count
    on = int(partial > 0.0)
    out = []
    if on:
        moved_sq = law.float_type((partial * model.skin) ** 2)
        out += [wp.launch(gk.select_moved, dim=n, inputs=[moved_sq, g.length, state.rebuild, state.particle_flags,
                                                          state.particle_x, state.x_ref, state.moved,
                                                          state.rebuild_stats], device=dev, record_cmd=record),
                wp.launch(gk.choose_rebuild, dim=1, inputs=[PARTIAL_FULL_ABOVE, state.rebuild, state.rebuild_stats],
                          device=dev, record_cmd=record)]
    out += [
        wp.launch(clear_cells, dim=g.cell_total, inputs=[state.rebuild, state.cell_count], device=dev,
                  record_cmd=record),
        wp.launch(gk.bin_particles, dim=n, inputs=[g.lo, g.inv_h, g.dims, g.table_mask, state.rebuild,
                                                   state.particle_x, state.particle_flags, on, state.x_ref,
                                                   state.cell_count, state.cell_particles, state.rebuild_stats,
                                                   state.overflow], device=dev, record_cmd=record),
    ]
    if on:
        out.append(wp.launch(gk.mark_rows, dim=n, inputs=[
            law.float_type(model.skin), model.particle_radius, model.wall_count, model.wall_point, model.wall_normal,
            model.wall_shape, g.length, g.lo, g.inv_h, g.dims, g.table_mask, state.rebuild, state.cell_count,
            state.cell_particles, state.particle_flags, state.x_ref, 0, state.moved, state.rebuild_stats,
            state.edit_ends, state.edit_pool, state.edit_used, state.contact_id, state.contact_touch,
            state.contact_shear, state.contact_roll, state.scratch_id, state.scratch_touch, state.scratch_shear,
            state.scratch_roll, state.overflow], device=dev, record_cmd=record))
    if rows:
        out.append(launch_build_rows(law, model, state, record=record, owned_only=owned_only, partial=bool(on)))
        if not owned_only:  # owner rows have no mirror entries to link
            out.append(launch_link_rows(law, model, state, record=record))
    return out


def launch_build_rows(law: ContactLaw, model, state, first: int = 0, count: int | None = None, record: bool = False,
                      owned_only: bool = False, scratch_row: int = 0, partial: bool = False):
    """The row rebuild (flagged steps) of particles first .. first + count - 1 (with ``partial``, of those
    ``mark_rows`` marked, unless the rebuild is a full one), the old rows set aside in scratch row
    ``scratch_row`` (a CPU launch: one row at a time; each thread its own), or each in its own where the
    state has a scratch row per particle (CUDA)."""
    build_rows = make_grid_kernels(law).build_rows
    g = model.grid
    if state.scratch_id.shape[0] == model.particle_count:
        scratch_row = -1
    return wp.launch(
        build_rows, dim=model.particle_count - first if count is None else count,
        inputs=[law.float_type(model.skin), model.particle_radius, model.wall_count, model.wall_point,
                model.wall_normal, model.wall_shape, g.lo, g.length, g.inv_h, g.dims, g.table_mask, state.rebuild,
                state.cell_count, state.cell_particles, state.particle_flags, state.x_ref, state.moved, state.edit_ends,
                state.edit_pool, state.edit_used, state.rebuild_stats, int(first), int(owned_only),
                int(scratch_row), int(partial),
                state.contact_id, state.contact_touch, state.contact_shear, state.contact_roll, state.scratch_id,
                state.scratch_touch, state.scratch_shear, state.scratch_roll, state.overflow],
        device=model.device, record_cmd=record)


def launch_link_rows(law: ContactLaw, model, state, first: int = 0, count: int | None = None, record: bool = False):
    """The mirror positions (flagged steps) of rows first .. first + count - 1: after every row is built."""
    link_rows = make_grid_kernels(law).link_rows
    return wp.launch(link_rows, dim=model.particle_count - first if count is None else count,
                     inputs=[state.rebuild, state.particle_flags, state.contact_id, int(first), state.contact_mirror,
                             state.overflow],
                     device=model.device, record_cmd=record)
