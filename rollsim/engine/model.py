"""Model (what does not change during a run) and State (what does), built by ModelBuilder.

Struct of arrays, subject first, SI units:

    particle_x [m] (N,) vec3         particle_v [m/s] (N,) vec3
    particle_omega [rad/s] (N,) vec3 particle_q (N,) quaternion (x, y, z, w), body to world
    particle_radius [m] (N,)         particle_inv_mass [1/kg] (N,)
    particle_inv_inertia [1/(kg m^2)] (N,)  (solid sphere: I = 2/5 m R^2)
    particle_material (N,) int32     particle_flags (N,) int32 (1 active, 2 fixed)
    wall_point [m], wall_normal (W,) vec3, wall_material (W,) int32
    contact_id (N, K) int32, contact_shear [m] (N, K) vec3, contact_roll [rad] (N, K) vec3
    (with particle pairs the rows are Verlet lists: every partner within R_i + R_j + skin at the last
    rebuild, key order, ``contact_touch`` (N, K) int8 = 1 while in contact; ``kernels/neighbours.py``)

Arrays the contact law does not need are not allocated (``None``): no angular
state without rotation, no shear springs without a tangential force, no rolling
springs unless a pair uses a spring-type rolling model (epsd, paper).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from .flags import is_fixed
from ..kernels.contact_law import ContactLaw
from ..kernels.primitives import SLOT_FREE, share_vector

PRECISIONS = ("float32", "float64")
# automatic row length: the longest initial Verlet row + this many; a rebuild that needs more widens the
# rows (Solver._widen_rows).  Short rows are fast: on the 32k speed pack rows of K = 12 / 10 / 9 / 8 ran
# x1.00 / 1.14 / 1.14 / 1.25 (the same trajectory each time).
ROW_MARGIN = 1
# the threaded rebuild's scratch rows: thread t's is row t x this, so that no two threads write one cache line
# (16 rows of the narrowest array, the int8 touch flags, are 16 K >= 64 bytes)
SCRATCH_STRIDE = 16
SKIN_FRACTION = 0.2  # default Verlet skin: 0.2 R_min (0.4 mm for 2 mm spheres, LIGGGHTS' usual 0.1 d)


@dataclasses.dataclass
class Model:
    law: ContactLaw
    device: str
    particle_count: int
    material_count: int
    wall_count: int
    materials: list
    contacts: dict  # (particle material, material) -> ContactParams, symmetric, walls included
    # host copies for set-up computations (time-step limit, outputs)
    radius_np: np.ndarray
    mass_np: np.ndarray
    material_np: np.ndarray
    wall_material_np: np.ndarray
    # device arrays
    particle_radius: wp.array
    particle_inv_mass: wp.array
    particle_inv_inertia: wp.array | None
    particle_rolling_inertia: wp.array | None  # I + m R^2 [kg m^2] (0 for a fixed particle), epsd damping only
    particle_material: wp.array
    wall_point: wp.array
    wall_normal: wp.array
    wall_material: wp.array
    walls: list  # host ``walls.Wall`` of each wall (positions relative to ``origin``), the motion as set now
    wall_shape: object  # ``kernels.walls.WallShape`` (arrays unset for fixed planes)
    pair_params: wp.array
    contact_slots: int  # K at finalize; the state's rows may grow from there (auto_slots)
    auto_slots: bool  # K from the initial rows (no contact_slots given): the solver widens the rows on demand
    grid: "GridSpec"
    skin: float  # [m] Verlet skin (0 without particle pairs)
    origin: np.ndarray  # world position of the local (0, 0, 0) [m]; positions on the device are relative

    # ModelBuilder(sort=True): builder_index[i] is the builder's index (add_spheres) of particle i; else None
    builder_index: np.ndarray | None = None
    # a sorting run (``reorder.py``): order[i] is the index as built of the particle whose arrays are in slot
    # i now; None: as built
    order: np.ndarray | None = None
    # sleeping particles (``kernels/sleep.py``, ``law.sleep``): a particle calm (|v|, |w| R below
    # sleep_speed [m/s]) for sleep_time [s] sleeps
    sleep_speed: float = 0.0
    sleep_time: float = 0.0

    @property
    def vec3(self):
        return wp.types.vector(3, self.law.float_type)

    def bytes_per_particle(self, state: "State", cells: bool = False) -> float:
        """Device bytes per particle of the particle-long arrays (model and state, the threaded step's
        deferred slots); ``cells``: with the cell table too (its slots are not particle-long)."""
        arrays = [self.particle_radius, self.particle_inv_mass, self.particle_inv_inertia, self.particle_rolling_inertia,
                  self.particle_material] + [
            getattr(state, f.name) for f in dataclasses.fields(State)]
        total = sum(a.capacity for a in arrays if isinstance(a, wp.array) and a.shape and a.shape[0] == self.particle_count)
        # the threaded step's deferred share slots (N / 4 or more, not N long)
        total += sum(a.capacity for a in (state.defer_link, state.defer_share) if a is not None and a.shape[0] != self.particle_count)
        if cells:
            total += state.cell_particles.capacity + state.cell_count.capacity
        return total / self.particle_count


@dataclasses.dataclass
class GridSpec:
    """The cell list over the domain box [lo, hi] (cells of side h >= 2 R_max + skin); removal outside it.

    Dense (``table_mask`` -1): one slot per cell of the box, ``cell_total`` = the product of ``dims``.
    Hashed (``table_mask`` = T - 1): cell (cx, cy, cz) lives in slot hash(cx, cy, cz) & (T - 1) of a table
    of T = ``cell_total`` slots (a power of two >= 2 N), so the memory grows with the particles, not with
    the box (``kernels/neighbours.py``).  ``auto_capacity``: the places per slot were estimated (no
    ``cell_capacity`` given): the solver widens them when a slot overflows, up to ``capacity_bound``
    at once for a run with a monitor (it cannot be rerun)."""

    lo: object  # vec3 of the law's precision
    hi: object
    length: object  # vec3: hi - lo (the period along a periodic axis)
    h: np.ndarray  # cell sides [m] (each >= 2 R_max + skin)
    inv_h: object  # vec3: 1 / h
    dims: wp.vec3i
    cell_total: int
    capacity: int
    lo_np: np.ndarray
    hi_np: np.ndarray
    table_mask: int = -1
    auto_capacity: bool = False
    capacity_bound: int = 0  # places no packing exceeds (``builder.cell_places``); a monitored run gets these

    @property
    def hashed(self) -> bool:
        return self.table_mask >= 0


@dataclasses.dataclass
class State:
    particle_flags: wp.array  # (N,) int32: 1 active, 2 fixed; 0 = not (yet / any more) in the simulation
    particle_x: wp.array
    particle_v: wp.array
    particle_omega: wp.array | None
    particle_q: wp.array | None
    particle_f: wp.array
    particle_t: wp.array | None
    contact_id: wp.array
    contact_shear: wp.array | None
    contact_roll: wp.array | None
    contact_touch: wp.array | None  # (N, K) int8, with particle pairs: 1 while the entry is in contact
    contact_mirror: wp.array | None  # (N, K) int32: for an entry j > i, the position of i in row j (the
    # two-pass step's full rows only; set at each rebuild)
    x_ref: wp.array | None  # (N,) positions at the last list rebuild (particle pairs)
    rebuild: wp.array | None  # (3,) int32: rebuild now, rebuild next step, rebuilds so far
    contact_count: wp.array
    particle_e: wp.array  # (N,) elastic energy held in the particle's contacts (pairs: half each) [J]
    overflow: wp.array  # (1,) int32: 1 contact slots full, 2 a cell full, 3 non-finite, 4 too fast
    fault: wp.array  # (2,) int64: particle and step of a blow-up (overflow 3 or 4)
    step: wp.array  # (1,) int64, device-side step counter
    removed: wp.array  # (1,) int32: particles removed for leaving the domain
    cell_count: wp.array  # (cells,) int32
    cell_particles: wp.array  # (cells, capacity) int32
    # the old row during its rebuild (particle pairs; transient, not saved): one row per row rebuilt at once,
    # (N, K) on CUDA, (T, K) on the CPU, whose launches run their rows one after the other (T threads)
    scratch_id: wp.array | None = None
    scratch_touch: wp.array | None = None
    scratch_shear: wp.array | None = None
    scratch_roll: wp.array | None = None
    # per-entry results of the two-pass force step (particle pairs, CUDA or two_pass; recomputed every
    # step, not saved): allocated by ``allocate_step_arrays``
    entry_f: wp.array | None = None
    entry_t: wp.array | None = None
    entry_e: wp.array | None = None
    # per-particle mirror shares of the one-kernel step (particle pairs, CPU; zero between
    # steps): (F, T, energy, contacts) as one vector of 8 (``kernels.primitives.share_vector``)
    share: wp.array | None = None
    # the threaded one-kernel step's deferred shares (``kernels.primitives.make_deferred_struct``; set at each rebuild by
    # ``neighbours.mark_deferred``): threads only
    defer: wp.array | None = None
    defer_slot: wp.array | None = None
    defer_head: wp.array | None = None
    defer_tail: wp.array | None = None
    defer_link: wp.array | None = None
    defer_share: wp.array | None = None
    # sleeping particles (``law.sleep``, ``kernels/sleep.py``): calm steps in a row, wake requests
    particle_calm: wp.array | None = None
    wake: wp.array | None = None
    # a sorting run (``Solver(sort_every=S)``, ``reorder.py``): each slot's particle index as built, and the
    # step of the last sort
    particle_tag: wp.array | None = None
    sorted_at: wp.array | None = None
    # partial rebuilds (``Solver(partial_rebuild=f)``, ``kernels/neighbours.py``): each particle's mark at a rebuild
    # (N,) int8 (one entry without; transient), and the rebuild statistics, int64 (``neighbours.STAT_*``; saved)
    moved: wp.array | None = None
    rebuild_stats: wp.array | None = None
    # a partial rebuild's edit lists (``neighbours.mark_rows``; transient): each row's head and tail (N, 2) in a
    # pool of (key, next) (P, 2), and the pool's places used (1,)
    edit_ends: wp.array | None = None
    edit_pool: wp.array | None = None
    edit_used: wp.array | None = None

    # rebuilt or recomputed from the rest (cell list, the old rows during a rebuild, the force step's
    # per-entry results and shares): not checkpointed, not kept as the last good state
    TRANSIENT = ("contact_mirror", "cell_count", "cell_particles", "scratch_id", "scratch_touch", "scratch_shear", "scratch_roll",
                 "entry_f", "entry_t", "entry_e", "share", "defer", "defer_slot", "defer_head", "defer_tail",
                 "defer_link", "defer_share", "moved", "edit_ends", "edit_pool", "edit_used")
    ROW_FIELDS = ("contact_id", "contact_shear", "contact_roll", "contact_touch", "contact_mirror", "scratch_id",
                  "scratch_touch", "scratch_shear", "scratch_roll", "entry_f", "entry_t", "entry_e", "defer_slot")

    def allocate_partial(self, n: int):
        """The partial rebuild's marks and edit lists for ``n`` particles (1: placeholders, without partial
        rebuilds); the pool has a place per particle (a row whose list finds the pool full is rebuilt from the
        cells instead: ``neighbours.mark_rows``)."""
        dev = self.contact_id.device
        self.moved = wp.zeros(n, dtype=wp.int8, device=dev)
        self.edit_ends = wp.zeros((n, 2), dtype=wp.int32, device=dev)
        self.edit_pool = wp.zeros((max(n, 64) if n > 1 else 1, 2), dtype=wp.int32, device=dev)
        self.edit_used = wp.zeros(1, dtype=wp.int32, device=dev)

    def allocate_step_arrays(self, law, fused: bool, threads: int = 1):
        """The arrays the force step of ``law`` needs (particle pairs only): ``fused`` (the one-kernel
        step) a per-particle share vector, else three per-entry arrays (N, K); each once.  With
        ``threads`` > 1 also the deferred shares (their slots start at N / 4 and grow at a rebuild
        that needs more: ``grow_defer_slots``)."""
        if not law.pairs:
            return
        if threads > 1 and self.scratch_id.shape[0] < threads * SCRATCH_STRIDE:  # a row rebuilt on each
            self.allocate_scratch(law, threads * SCRATCH_STRIDE)  # thread at once, a cache line or more apart
        if not fused and self.contact_mirror is None:
            n, k = self.contact_id.shape
            self.contact_mirror = wp.zeros((n, k), dtype=wp.int32, device=self.contact_id.device)
        if fused and threads > 1 and self.defer is None:
            n, k = self.contact_id.shape
            dev = self.contact_id.device
            self.defer = wp.zeros(n, dtype=wp.int8, device=dev)
            self.defer_slot = wp.zeros((n, k), dtype=wp.int32, device=dev)
            self.defer_head = wp.zeros(n, dtype=wp.int32, device=dev)
            self.defer_tail = wp.zeros(n, dtype=wp.int32, device=dev)
            self.grow_defer_slots(law, max(64, n // 4))
        n, k = self.contact_id.shape
        dev = self.contact_id.device
        vec3 = self.particle_x.dtype
        ft = law.float_type
        if fused and self.share is None:
            self.share = wp.zeros(n, dtype=share_vector(law), device=dev)
        if not fused and self.entry_f is None:
            self.entry_f = wp.zeros((n, k), dtype=vec3, device=dev)
            self.entry_t = wp.zeros((n, k), dtype=vec3, device=dev) if law.rotation else None
            self.entry_e = wp.zeros((n, k), dtype=ft, device=dev)

    def allocate_scratch(self, law, rows: int):
        """The rebuild's scratch rows: ``rows`` rows of the state's K (``kernels/neighbours.py``, ``build_rows``:
        row i uses scratch row ``scratch_row``, or i where there are N)."""
        k = self.contact_id.shape[1]
        dev = self.contact_id.device
        vec3 = self.particle_x.dtype
        self.scratch_id = wp.empty((rows, k), dtype=wp.int32, device=dev)
        self.scratch_touch = wp.empty((rows, k), dtype=wp.int8, device=dev)
        self.scratch_shear = wp.empty((rows, k), dtype=vec3, device=dev) if law.tangential else None
        self.scratch_roll = wp.empty((rows, k), dtype=vec3, device=dev) if law.rolling_spring else None

    def grow_defer_slots(self, law, slots: int):
        """Room for ``slots`` deferred shares (threaded one-kernel step; reallocated zero, host side)."""
        dev = self.contact_id.device
        self.defer_link = wp.zeros(slots, dtype=wp.int32, device=dev)
        self.defer_share = wp.zeros(slots, dtype=share_vector(law), device=dev)

    def owned_entries(self) -> np.ndarray:
        """(N, K) bool: the live entries (before their row's first -1; what follows is stale) that their
        row evaluates: walls, partners of higher index, fixed partners (``kernels.rows.owns``).  Host side."""
        ids = self.contact_id.numpy()
        live = np.cumprod(ids != SLOT_FREE, axis=1).astype(bool)
        fixed = is_fixed(self.particle_flags.numpy())
        return live & ((ids < 0) | (ids > np.arange(len(ids))[:, None]) | fixed[np.maximum(ids, 0)])

    def keep_owner_entries(self) -> int:
        """Owner rows from whatever rows the state holds: each row keeps, in order, only the entries it
        evaluates (walls, partners of higher index, fixed partners: ``kernels.rows.owns``) with their history;
        the rest of the row is freed.  Host side, between steps (before a shorter ``resize_rows``);
        returns the longest row left."""
        keep = self.owned_entries()
        n = keep.shape[0]
        order = np.argsort(~keep, axis=1, kind="stable")  # kept entries first, in their order
        kept = np.take_along_axis(keep, order, axis=1)
        for name in ("contact_id", "contact_touch", "contact_shear", "contact_roll"):
            a = getattr(self, name)
            if a is None:
                continue
            v = a.numpy()
            idx = order.reshape(order.shape + (1,) * (v.ndim - 2))
            new = np.take_along_axis(v, idx, axis=1)
            new[~kept] = SLOT_FREE if name == "contact_id" else 0
            a.assign(new)
        return int(kept.sum(axis=1).max()) if n else 0

    def resize_cells(self, places: int):
        """Cell slots of ``places`` places each, empty: the table is binned afresh at every list rebuild, so
        nothing in it needs keeping.  Host side, between steps."""
        a = self.cell_particles
        self.cell_particles = wp.zeros((a.shape[0], places), dtype=wp.int32, device=a.device)

    def resize_rows(self, k: int):
        """Rows of k entries (k >= the longest row in use): each (N, K) array is reallocated, its rows
        copied into the first columns, the rest free (-1) and zero.  Host side, between steps."""
        for name in self.ROW_FIELDS:
            a = getattr(self, name)
            if a is None or a.shape[1] == k:
                continue
            old = a.numpy()
            new = np.full((old.shape[0], k) + old.shape[2:], SLOT_FREE if name.endswith("_id") else 0,
                          dtype=old.dtype)
            m = min(k, old.shape[1])
            new[:, :m] = old[:, :m]
            setattr(self, name, wp.array(new, dtype=a.dtype, device=a.device))

    def numpy(self) -> dict:
        """Host copies of the state arrays (one transfer each; not for the hot loop)."""
        out = {}
        for f in dataclasses.fields(self):
            a = getattr(self, f.name)
            if a is not None:
                out[f.name] = a.numpy().copy()  # on the CPU device .numpy() is a view
        return out


def estimate_bytes(law: ContactLaw, n: int, k_slots: int, cells: int, capacity: int, fused: bool = False,
                   cpu: bool = True) -> int:
    """Device memory of a model and its state (the arrays ``finalize`` allocates, and those of the force
    step, ``State.allocate_step_arrays``: ``fused`` the one-kernel step's shares, else the per-entry
    results, the larger) [bytes]."""
    f = 8 if law.precision == "float64" else 4
    rot = law.rotation
    per = f * (1 + 1 + (1 if rot else 0) + (1 if "epsd" in law.rolling else 0)) + 4  # radius, 1/m, 1/I, I_r, material
    per += 4 + 3 * f * 3 + (3 * f * 2 if rot else 0) + (4 * f if law.quaternion else 0)  # flags, x v f, omega t, q
    entry = 4 + (3 * f if law.tangential else 0) + (3 * f if law.rolling_spring else 0)
    per += k_slots * entry
    rows_aside = 0
    if law.pairs:  # touch flags, reference positions; the shares, or the two-pass step's mirrors and per-entry
        # results; the rebuild's scratch rows: one per particle on CUDA, one on the CPU (and one more per thread
        # beyond the first: a few kB)
        per += k_slots + 3 * f
        per += 8 * f if fused else k_slots * (4 + 3 * f * (2 if rot else 1) + f)
        per += 0 if cpu else k_slots * (entry + 1)
        rows_aside = k_slots * (entry + 1) if cpu else 0
    per += 4 + f  # contact count, elastic energy
    return int(n * per + cells * (capacity + 1) * 4 + rows_aside + 4096)
