"""``ModelBuilder``: collects particles, walls and material pairs, checks them, and allocates the device
arrays of a ``Model`` and its ``State`` (``model.py``), only those the scene's contact law needs."""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import warp as wp

from . import walls as walls_mod
from ..errors import ConfigError
from ..kernels.contact_law import (
    NO_LIMIT,
    NORMAL_CODES,
    ROLLING_CODES,
    WIDTH_CODES,
    ContactLaw,
    make_pair_params_struct,
)
from ..kernels.neighbours import REBUILD_FULL
from ..kernels.primitives import FLAG_ACTIVE, FLAG_FIXED, SLOT_FREE
from .materials import ContactParams, HertzMindlin, Material, RollingModel
from .walls import wall_shape_struct
from .model import PRECISIONS, ROW_MARGIN, SKIN_FRACTION, GridSpec, Model, State, estimate_bytes


SORT_CURVES = ("zyx", "morton", "hilbert")  # the storage orders of ``spatial_order``; "zyx" is ``sort=True``'s


def morton_key(c: np.ndarray, bits: int) -> np.ndarray:
    """The Morton (Z-order) index of integer cells c (n, 3), each coordinate < 2^bits: the coordinates'
    bits interleaved, x lowest (Morton 1966)."""
    k = np.zeros(len(c), dtype=np.int64)
    for b in range(bits):
        for d in range(3):
            k |= ((c[:, d].astype(np.int64) >> b) & 1) << (3 * b + d)
    return k


def hilbert_key(c: np.ndarray, bits: int) -> np.ndarray:
    """The Hilbert index of integer cells c (n, 3), each coordinate < 2^bits: consecutive indices are
    face neighbours (``tests/test_model_options.py``).  Skilling's transform (J. Skilling, "Programming
    the Hilbert curve", AIP Conf. Proc. 707, 381 (2004): ``AxestoTranspose``), on all cells at once: the
    inverse undo of the excess work, the Gray encoding, then the transposed index's bits read out
    most significant first."""
    X = [c[:, d].astype(np.int64).copy() for d in range(3)]
    q = 1 << (bits - 1)
    while q > 1:
        p = q - 1
        for i in range(3):
            hi = (X[i] & q) != 0
            if i == 0:
                X[0] = np.where(hi, X[0] ^ p, X[0])
            else:
                t = (X[0] ^ X[i]) & p
                X[0], X[i] = np.where(hi, X[0] ^ p, X[0] ^ t), np.where(hi, X[i], X[i] ^ t)
        q >>= 1
    for i in (1, 2):
        X[i] ^= X[i - 1]
    t = np.zeros_like(X[0])
    q = 1 << (bits - 1)
    while q > 1:
        t = np.where((X[2] & q) != 0, t ^ (q - 1), t)
        q >>= 1
    k = np.zeros(len(c), dtype=np.int64)
    for b in range(bits - 1, -1, -1):
        for i in range(3):
            k = (k << 1) | (((X[i] ^ t) >> b) & 1)
    return k


def spatial_order(x: np.ndarray, r: np.ndarray, active: np.ndarray, curve: str = "zyx") -> np.ndarray:
    """A storage order for memory locality: the active particles by the cell of side 2 R_max they are in,
    along ``curve`` ("zyx": z-major, then y, then x; "morton" or "hilbert": that space-filling curve over
    the cells), ties by index, then the inactive ones in their order.  Returns the permutation (new
    position -> old index).  Measured on whole piles (``bench/pile_curves.py``,
    docs/bench/pile-curves.md): the step is fastest in "zyx", the order the solver's re-sorts use."""
    if curve not in SORT_CURVES:
        raise ConfigError("curve", curve, "one of " + ", ".join(SORT_CURVES))
    idx = np.arange(len(x))
    order_inactive = idx[~active]
    xa = x[active]
    if len(xa) == 0:
        return idx
    h = 2.0 * float(r.max())
    c = np.floor((xa - xa.min(0)) / h).astype(np.int64)
    if curve == "zyx":
        keys = (idx[active], c[:, 0], c[:, 1], c[:, 2])
    else:
        bits = max(1, int(c.max()).bit_length())
        keys = (idx[active], (morton_key if curve == "morton" else hilbert_key)(c, bits))
    order_active = idx[active][np.lexsort(keys)]
    return np.concatenate([order_active, order_inactive])


def cell_places(h, r_min: float, hashed: bool) -> tuple[int, int]:
    """Places per cell slot when none are given: (the estimate allocated, the bound no packing exceeds).

    The bound: every sphere whose centre lies in a cell of sides h lies in the cell grown by R_min on
    every side, so it holds at most the smallest spheres densely packed (0.74) in that volume, plus 2 for
    overlaps.  It is several times what a pile needs, and the cell table is then a large share of the
    device memory (``bench/pile_large.py`` lists each pile's places and widenings, and its bytes per
    particle).  The estimate: twice the mean count of a dense pack of the smallest spheres,
    0.74 h^3 / (4/3 pi R_min^3), plus 2 (an fcc crystal fits it: ``tests/test_neighbours.py``); the
    solver widens the slots if a rebuild ever needs more (``Solver._widen_cells``: the chunk is run
    again, no bit changes), and a run with a monitor, which cannot be rerun, gets the bound
    (``Solver.add_monitor``).  A hashed slot may hold the particles of two cells (collisions): half as
    much again, either way."""
    vol = 4.0 / 3.0 * math.pi * r_min**3
    bound = int(math.ceil(0.74 * float(np.prod(np.asarray(h) + 2 * r_min)) / vol)) + 2
    cap = min(bound, int(math.ceil(2.0 * 0.74 * float(np.prod(h)) / vol)) + 2)
    if hashed:
        cap, bound = cap + (cap + 1) // 2, bound + (bound + 1) // 2
    return cap, bound


class ModelBuilder:
    """Collects particles, walls and material pairs, then allocates the device arrays.

    >>> b = ModelBuilder(precision="float64")
    >>> steel = b.add_material(Material("steel", 7800.0))
    >>> b.set_contact(steel, steel, ContactParams(kn=1e5, kt=1e5, cn=5.0, ct=1.0, mu=0.5))
    """

    def __init__(self, *, precision: str = "float64", device: str | None = None, contact_slots: int | None = None,
                 particle_pairs: bool | None = None, normal_tension: bool = False, origin=None,
                 skin: float | None = None, orientation: bool = True, sort: bool | str = False,
                 sleep: tuple[float, float] | None = None):
        """particle_pairs: None = particle-particle contacts whenever there is more than one particle;
        False = particles only meet walls (e.g. many independent balls, one per parameter set).
        normal_tension: False (default) clips the normal force at zero; True lets the dashpot pull.
        origin: None (positions as given), "auto" (the centre of the particles' bounding box) or a point:
        positions, walls and the domain are stored relative to it (``Model.origin``, float64 on the host),
        so that float32 keeps its resolution for a scene far from (0, 0, 0); add ``Model.origin`` back
        for world coordinates.
        skin: the Verlet skin [m] of the neighbour lists (default ``SKIN_FRACTION`` x the smallest radius; 0
        rebuilds the lists every step); contact_slots: entries per row (default: the longest Verlet row of the
        initial positions + ``ROW_MARGIN``, widened by the solver whenever a rebuild needs more; a value
        given here is fixed, and a longer row stops the run with a slot-overflow error).
        orientation: True (default) integrates each particle's orientation quaternion (``State.particle_q``);
        False keeps none, for a scene that never reads it (the poured pile, the speed benchmark: LIGGGHTS
        does not integrate one for spheres either).
        sort: False (default) keeps the particles in the order they were added; True stores the active ones
        in the order of the cells of side 2 R_max they start in (z, then y, then x; inactive ones after
        them, in their order), so that contact partners sit close in memory (as LIGGGHTS' atom sorting
        does): ``Model.builder_index`` maps a particle back to its add_spheres index.  Done once, here:
        particles that travel far lose the locality (``Solver(sort_every=...)`` re-sorts during a run).
        A curve name of ``SORT_CURVES`` sorts along that curve (``spatial_order``; True is "zyx").
        sleep: None (default) or (speed [m/s], time [s]): a particle whose speed |v| and spin |w| R stay
        below ``speed`` for ``time`` and whose net force is below half its weight sleeps until its force
        balance moves by its weight, a contact with an awake particle starts, opens or moves fast, or a
        moving wall touches it or leaves it (``kernels/sleep.py``; with particle pairs only)."""
        if precision not in PRECISIONS:
            raise ConfigError("precision", precision, "one of " + ", ".join(PRECISIONS))
        self.precision = precision
        # the device: given, else $ROLLSIM_DEVICE (e.g. cuda:0: every scene and benchmark then runs there), else cpu
        self.device = device or os.environ.get("ROLLSIM_DEVICE", "cpu")
        self.contact_slots = contact_slots
        if skin is not None and not (isinstance(skin, (int, float)) and math.isfinite(skin) and skin >= 0):
            raise ConfigError("skin", skin, "a finite length >= 0 m")
        self.skin = skin
        self.particle_pairs = particle_pairs
        self.normal_tension = bool(normal_tension)
        self.orientation = bool(orientation)
        if not (isinstance(sort, bool) or sort in SORT_CURVES):
            raise ConfigError("sort", sort, "True, False or one of " + ", ".join(SORT_CURVES))
        self.sort = ("zyx" if sort else None) if isinstance(sort, bool) else sort
        self.origin = origin
        if sleep is not None:
            speed, duration = sleep
            if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
                raise ConfigError("sleep.speed", speed, "a finite speed > 0 m/s")
            if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration >= 0):
                raise ConfigError("sleep.time", duration, "a finite time >= 0 s")
            sleep = (float(speed), float(duration))
        self.sleep = sleep
        self.periodic = (False, False, False)
        self.domain = None
        self.cell_capacity = None
        self.cell_table = "auto"
        self.materials: list[Material] = []
        self.contacts: dict[tuple[int, int], ContactParams] = {}
        self._x, self._v, self._w, self._r, self._mat, self._fixed, self._active = [], [], [], [], [], [], []
        self._walls: list[tuple[np.ndarray, np.ndarray, int]] = []

    # ---- materials ---------------------------------------------------------
    def add_material(self, material: Material) -> int:
        if any(m.name == material.name for m in self.materials):
            raise ConfigError("material.name", material.name, "a name not used by another material")
        self.materials.append(material)
        return len(self.materials) - 1

    def _mat_index(self, m) -> int:
        if isinstance(m, str):
            for k, mat in enumerate(self.materials):
                if mat.name == m:
                    return k
            raise ConfigError("material", m, "one of " + ", ".join(x.name for x in self.materials))
        if not 0 <= int(m) < len(self.materials):
            raise ConfigError("material", m, f"an index in [0, {len(self.materials) - 1}]")
        return int(m)

    def set_contact(self, a, b, params: ContactParams | HertzMindlin):
        """Contact parameters of the pair (a, b), symmetric; a or b may be a wall's material."""
        ia, ib = self._mat_index(a), self._mat_index(b)
        self.contacts[(ia, ib)] = params
        self.contacts[(ib, ia)] = params

    # ---- geometry ----------------------------------------------------------
    def set_domain(self, lo, hi, *, cell_capacity: int | None = None, periodic=(False, False, False),
                   cell_table: str = "auto"):
        """The simulation box [m]: particles that leave it are removed (and counted); the cell list of the
        neighbour search covers it.  Default (with particle pairs): the particles' bounding box, padded.
        periodic (x, y, z): along a periodic axis particles wrap around and contacts use the minimum
        image (the box must span at least 3 cells of side 2 R_max + skin there).
        cell_table: 'dense' (a slot per cell of the box), 'hash' (a table of about 2 N slots, any box) or
        'auto' (dense where the box has no more cells than the table would have slots, else hashed: the
        memory never grows with the box).  The contact rows, and so every bit of a trajectory, are the
        same either way."""
        if cell_table not in ("auto", "dense", "hash"):
            raise ConfigError("cell_table", cell_table, "'auto', 'dense' or 'hash'")
        self.cell_table = cell_table
        per = tuple(bool(p) for p in periodic)
        if len(per) != 3:
            raise ConfigError("domain.periodic", periodic, "three booleans (x, y, z)")
        self.periodic = per
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo)) or not np.all(hi > lo):
            raise ConfigError("domain", f"{_corner(lo)} .. {_corner(hi)} m", "finite corners lo < hi in x, y and z")
        self.domain = (lo, hi)
        self.cell_capacity = cell_capacity

    def add_plane(self, point, normal, material, **motion) -> int:
        """An infinite plane wall through ``point`` [m]; particles live on the side ``normal`` points to.
        ``motion``: ``velocity``, ``spin`` (about the normal), ``window``, ``moving`` (``_add_wall``)."""
        n = np.asarray(normal, dtype=float)
        ln = np.linalg.norm(n) if n.shape == (3,) else float("nan")
        if not np.isfinite(ln) or ln == 0:
            raise ConfigError("wall.normal", tuple(np.atleast_1d(normal)), "a non-zero finite vector")
        w = walls_mod.Wall(walls_mod.KIND_PLANE, np.asarray(point, dtype=float), n / ln, self._mat_index(material))
        return self._add_wall(w, **motion)

    def add_cylinder(self, point, axis, radius: float, material, *, length: float | None = None, **motion) -> int:
        """A cylinder of ``radius`` [m] about the axis through ``point`` along ``axis``, from ``point`` for
        ``length`` [m] (None: infinite); a shell touched from inside (a tube, a drum) or outside."""
        return self._add_wall(walls_mod.frustum(point, axis, radius, radius, length, self._mat_index(material)),
                              **motion)

    def add_cone(self, point, axis, radius_lo: float, radius_hi: float, length: float, material, **motion) -> int:
        """A cone frustum from ``point`` (radius ``radius_lo``) along ``axis`` for ``length`` [m] (radius
        ``radius_hi`` there): a funnel with its outlet at ``point`` for radius_lo < radius_hi, axis up."""
        return self._add_wall(walls_mod.frustum(point, axis, radius_lo, radius_hi, length,
                                                self._mat_index(material)), **motion)

    def add_disc(self, point, normal, radius: float, material, *, inner_radius: float = 0.0, **motion) -> int:
        """A flat disc of ``radius`` [m] about ``point`` normal to ``normal`` (with ``inner_radius`` > 0 an
        annulus: a silo's floor round its orifice); a shell touched from either side (a trapdoor, a gate)."""
        return self._add_wall(walls_mod.disc(point, normal, radius, inner_radius, self._mat_index(material)), **motion)

    def _add_wall(self, w, *, velocity=(0.0, 0.0, 0.0), spin: float = 0.0, window=(0.0, float("inf")),
                  moving: bool = False) -> int:
        """Add wall ``w`` with its motion: translation ``velocity`` [m/s] and ``spin`` [rad/s] about its
        axis during ``window`` (t_on, t_off) [s]; ``moving``: compile the motion in even though the wall is
        at rest now (a scene sets it later: ``Solver.set_wall_motion``)."""
        w.velocity, w.spin, w.window = walls_mod.check_motion(velocity, spin, window)
        w.moving = bool(moving) or w.translating or w.spin != 0.0
        self._walls.append(w)
        return len(self._walls) - 1

    def add_sphere(self, x, radius: float, material, *, v=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0), fixed=False) -> int:
        return int(self.add_spheres([x], [radius], material, v=[v], omega=[omega], fixed=fixed)[0])

    def add_spheres(self, x, radius, material, *, v=None, omega=None, fixed=False, active=True) -> np.ndarray:
        """Add many spheres at once (arrays (N, 3) and (N,)); returns their indices.

        active=False reserves particles that enter later (insertion activates them)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        nn = x.shape[0]
        radius = np.broadcast_to(np.asarray(radius, dtype=float), (nn,))
        if not np.all(np.isfinite(x)):
            raise ConfigError("particle.x", "non-finite", "finite positions")
        if not np.all(np.isfinite(radius) & (radius > 0)):
            raise ConfigError("particle.radius", float(np.min(radius)), "> 0 m")
        v = np.zeros((nn, 3)) if v is None else np.broadcast_to(np.asarray(v, dtype=float), (nn, 3))
        omega = np.zeros((nn, 3)) if omega is None else np.broadcast_to(np.asarray(omega, dtype=float), (nn, 3))
        m = self._mat_index(material)
        start = sum(len(a) for a in self._x)
        self._x.append(x)
        self._v.append(np.array(v))
        self._w.append(np.array(omega))
        self._r.append(np.array(radius))
        self._mat.append(np.full(nn, m, dtype=np.int32))
        self._fixed.append(np.full(nn, bool(fixed)))
        self._active.append(np.full(nn, bool(active)))
        return np.arange(start, start + nn)

    # ---- finalize ----------------------------------------------------------
    def _law(self, used_pairs) -> ContactLaw:
        params = [self.contacts[p] for p in used_pairs]
        rolling = tuple(sorted({c.rolling.model.value for c in params} - {RollingModel.NONE.value}))
        normal = tuple(sorted({"hertz" if isinstance(c, HertzMindlin) else "linear" for c in params})) or ("linear",)
        return ContactLaw(
            normal=normal,
            precision=self.precision,
            tangential=any(c.tangential for c in params),
            rolling=rolling,
            pairs=self._pairs(),
            tension=self.normal_tension,
            periodic=self.periodic if self._pairs() else (False, False, False),
            orientation=self.orientation,
            sleep=self.sleep is not None and self._pairs(),
            shaped_walls=any(w.kind != walls_mod.KIND_PLANE for w in self._walls),
            moving_walls=any(w.moving for w in self._walls),
        )

    def _pairs(self) -> bool:
        n = sum(len(a) for a in self._x)
        return n > 1 if self.particle_pairs is None else (bool(self.particle_pairs) and n > 1)

    def finalize(self) -> tuple[Model, State]:
        if not self._x:
            raise ConfigError("particles", 0, "at least one particle")
        x = np.concatenate(self._x)
        if self.origin is None:
            origin = np.zeros(3)
        elif isinstance(self.origin, str) and self.origin == "auto":
            origin = 0.5 * (x.min(0) + x.max(0))
        else:
            origin = np.asarray(self.origin, dtype=float)
            if origin.shape != (3,) or not np.all(np.isfinite(origin)):
                raise ConfigError("origin", self.origin, "None, 'auto' or a finite point (x, y, z)")
        x = x - origin
        domain = self.domain
        if domain is not None:
            domain = (domain[0] - origin, domain[1] - origin)
        v = np.concatenate(self._v)
        w = np.concatenate(self._w)
        r = np.concatenate(self._r)
        mat = np.concatenate(self._mat)
        fixed = np.concatenate(self._fixed)
        active = np.concatenate(self._active)
        n = len(x)
        builder_index = None
        if self.sort:
            builder_index = spatial_order(x, r, active, self.sort)
            x, v, w, r, mat, fixed, active = (a[builder_index] for a in (x, v, w, r, mat, fixed, active))
        nm = len(self.materials)
        dens = np.array([m.density for m in self.materials])[mat]
        mass = dens * 4.0 / 3.0 * math.pi * r**3
        inv_mass = np.where(fixed, 0.0, 1.0 / mass)
        inv_inertia = np.where(fixed, 0.0, 1.0 / (0.4 * mass * r**2))
        flags = np.where(fixed, FLAG_ACTIVE | FLAG_FIXED, FLAG_ACTIVE).astype(np.int32)
        flags[~active] = 0

        present = sorted(set(mat.tolist()))
        wall_mats = sorted({w.material for w in self._walls})
        used = set()
        if self._pairs():
            used |= {(a, b) for a in present for b in present}
        used |= {(wm, a) for wm in wall_mats for a in present}
        for a, b in sorted(used):
            if (a, b) not in self.contacts:
                raise ConfigError(f"contact[{self.materials[a].name}, {self.materials[b].name}]", "(not set)",
                                  "contact parameters for every pair of materials that can touch (set_contact)")
        law = self._law(sorted(used))
        ft = law.float_type
        vec3 = wp.types.vector(3, ft)
        quat = wp.types.quaternion(dtype=ft)
        np_ft = np.float64 if ft == wp.float64 else np.float32
        dev = self.device

        pair_params = pair_params_array(ft, self.materials, self.contacts, dev)

        skin = 0.0
        if self._pairs():
            skin = SKIN_FRACTION * float(r.min()) if self.skin is None else float(self.skin)
        grid = self._grid(x, r, ft, vec3, domain, skin)
        walls = [dataclasses.replace(w, point=np.asarray(w.point, float) - origin) for w in self._walls]
        if walls:
            wall_point = np.array([w.point for w in walls])
            wall_normal = np.array([w.axis for w in walls])
            wall_mat = np.array([w.material for w in walls], dtype=np.int32)
        else:
            wall_point = np.zeros((0, 3))
            wall_normal = np.zeros((0, 3))
            wall_mat = np.zeros(0, dtype=np.int32)
        k_slots = self.contact_slots
        auto_slots = k_slots is None
        if auto_slots:
            if self._pairs():
                # as long as the longest Verlet row of the initial positions, plus a margin; the solver
                # widens the rows when a rebuild finds a longer one (Solver: slot overflow)
                from .pairs import verlet_row_fill

                k_slots = verlet_row_fill(x, r, flags, walls, skin, grid, self.periodic)
                k_slots += ROW_MARGIN
            else:
                k_slots = len(self._walls)
        k_slots = max(int(k_slots), 1)
        from .resources import check_memory

        need = estimate_bytes(law, n, k_slots, grid.cell_total, grid.capacity, cpu=wp.get_device(self.device).is_cpu)
        check_memory(need, f"{n} particles with {k_slots} contact slots each and {grid.cell_total} cells of "
                     f"{grid.capacity} places", device=self.device)

        def arr(a, dtype):
            return wp.array(np.ascontiguousarray(a, dtype=np_ft if dtype in (ft, vec3) else None), dtype=dtype, device=dev)

        rot = law.rotation
        model = Model(
            law=law,
            device=dev,
            particle_count=n,
            material_count=nm,
            wall_count=len(self._walls),
            materials=list(self.materials),
            contacts=dict(self.contacts),
            radius_np=r,
            mass_np=mass,
            material_np=mat,
            wall_material_np=wall_mat,
            particle_radius=arr(r, ft),
            particle_inv_mass=arr(inv_mass, ft),
            particle_inv_inertia=arr(inv_inertia, ft) if rot else None,
            particle_rolling_inertia=arr(np.where(fixed, 0.0, 0.4 * mass * r**2 + mass * r**2), ft)
            if "epsd" in law.rolling else None,
            particle_material=wp.array(mat, dtype=wp.int32, device=dev),
            wall_point=arr(wall_point, vec3),
            wall_normal=arr(wall_normal, vec3),
            wall_material=wp.array(wall_mat, dtype=wp.int32, device=dev),
            walls=walls,
            wall_shape=wall_shape_struct(law, walls, dev),
            pair_params=pair_params,
            contact_slots=k_slots,
            auto_slots=auto_slots,
            grid=grid,
            skin=skin,
            origin=origin,
            builder_index=builder_index,
            sleep_speed=self.sleep[0] if law.sleep else 0.0,
            sleep_time=self.sleep[1] if law.sleep else 0.0,
        )
        q0 = np.zeros((n, 4), dtype=np_ft)
        q0[:, 3] = 1.0
        state = State(
            particle_flags=wp.array(flags, dtype=wp.int32, device=dev),
            particle_x=arr(x, vec3),
            particle_v=arr(v, vec3),
            particle_omega=arr(w, vec3) if rot else None,
            particle_q=wp.array(q0, dtype=quat, device=dev) if law.quaternion else None,
            particle_f=wp.zeros(n, dtype=vec3, device=dev),
            particle_t=wp.zeros(n, dtype=vec3, device=dev) if rot else None,
            contact_id=wp.array(np.full((n, k_slots), SLOT_FREE, dtype=np.int32), dtype=wp.int32, device=dev),
            contact_shear=wp.zeros((n, k_slots), dtype=vec3, device=dev) if law.tangential else None,
            contact_roll=wp.zeros((n, k_slots), dtype=vec3, device=dev) if law.rolling_spring else None,
            contact_touch=wp.zeros((n, k_slots), dtype=wp.int8, device=dev) if law.pairs else None,
            contact_mirror=None,  # the two-pass step's (``State.allocate_step_arrays``)
            x_ref=arr(x, vec3) if law.pairs else None,
            rebuild=wp.array([REBUILD_FULL, 0, 0], dtype=wp.int32, device=dev) if law.pairs else None,
            contact_count=wp.zeros(n, dtype=wp.int32, device=dev),
            particle_e=wp.zeros(n, dtype=ft, device=dev),
            overflow=wp.zeros(1, dtype=wp.int32, device=dev),
            fault=wp.zeros(2, dtype=wp.int64, device=dev),
            step=wp.zeros(1, dtype=wp.int64, device=dev),
            removed=wp.zeros(1, dtype=wp.int32, device=dev),
            cell_count=wp.zeros(grid.cell_total, dtype=wp.int32, device=dev),
            cell_particles=wp.zeros((grid.cell_total, grid.capacity), dtype=wp.int32, device=dev),
        )
        if law.sleep:
            state.particle_calm = wp.zeros(n, dtype=wp.int32, device=dev)
            state.wake = wp.zeros(n, dtype=wp.int32, device=dev)
        if law.pairs:
            state.allocate_scratch(law, 1 if wp.get_device(dev).is_cpu else n)
            state.allocate_partial(1)  # N with partial rebuilds (``Solver``)
            state.rebuild_stats = wp.zeros(4, dtype=wp.int64, device=dev)
        if not rot and np.any(w != 0):
            raise ConfigError("particle.omega", "non-zero", "zero when the contact law has no rotation "
                              "(no tangential force and no rolling resistance)")
        return model, state

    MAX_CELLS = 1 << 25

    def _grid(self, x, r, ft, vec3, domain, skin: float = 0.0) -> GridSpec:
        """Cell list over the domain (cells of side 2 R_max + skin); a single dummy cell without particle pairs."""
        if not self._pairs():
            lo = np.full(3, -np.inf) if domain is None else domain[0]
            hi = np.full(3, np.inf) if domain is None else domain[1]
            big = np.finfo(np.float32).max
            lo, hi = np.maximum(lo, -big), np.minimum(hi, big)
            one = np.ones(3)
            return GridSpec(vec3(*lo), vec3(*hi), vec3(*np.minimum(hi - lo, big)), one, vec3(*one),
                            wp.vec3i(1, 1, 1), 1, 1, lo, hi)
        if domain is None:
            pad = max(20 * r.max(), 0.5 * float(np.max(x.max(0) - x.min(0))))
            lo, hi = x.min(0) - pad, x.max(0) + pad
        else:
            lo, hi = domain
        h_min = (2.0 * float(r.max()) + skin) * (1 + 1e-6)
        span = hi - lo
        dims = np.maximum(np.ceil(span / h_min).astype(int), 1)
        h = np.full(3, h_min)
        for k, per in enumerate(self.periodic):
            if per:  # a whole number of cells across the period
                dims[k] = int(np.floor(span[k] / h_min))
                if dims[k] < 3:
                    raise ConfigError(f"domain.periodic[{'xyz'[k]}]", float(span[k]),
                                      f">= 3 cells of {h_min:.3g} m (2 R_max + skin) across a periodic axis: "
                                      f"a length >= {3 * h_min:.3g} m")
                h[k] = span[k] / dims[k]
        dense_total = int(np.prod(dims.astype(np.float64)))  # (as a float: a huge box overflows int64)
        table = max(64, 1 << int(math.ceil(math.log2(max(2 * len(x), 1)))))  # a power of two >= 2 N
        hashed = self.cell_table == "hash" or (self.cell_table == "auto" and dense_total > table)
        if not hashed and dense_total > self.MAX_CELLS:
            raise ConfigError("domain", f"{_corner(lo)} .. {_corner(hi)} m", f"a box of at most {self.MAX_CELLS} cells "
                              f"of side {h_min:.3g} m with cell_table='dense' (this one needs {dense_total}); "
                              "shrink it, or leave cell_table at 'auto'")
        if np.any(dims > 2**30):
            raise ConfigError("domain", f"{_corner(lo)} .. {_corner(hi)} m", f"at most 2^30 cells of side "
                              f"{h_min:.3g} m along an axis")
        cap = bound = self.cell_capacity
        if cap is None:
            cap, bound = cell_places(h, float(r.min()), hashed)
        return GridSpec(vec3(*lo), vec3(*hi), vec3(*span), h, vec3(*(1.0 / h)), wp.vec3i(*dims.tolist()),
                        table if hashed else dense_total, int(cap), lo, hi, table - 1 if hashed else -1,
                        self.cell_capacity is None, int(bound))

    @staticmethod
    def _pair_struct(PairParams, ft, c, mat_i: Material | None = None, mat_j: Material | None = None,
                     wall: bool = False):
        """The kernels' coefficients of one pair table row: particle of ``mat_i`` against a partner (or a
        wall) of ``mat_j`` (the materials are read by a Hertz-Mindlin pair only)."""
        p = PairParams()
        if c is None:
            p.kn = ft(0.0)
            p.rolling_model = 0
            p.width_rule = 0
            p.kr_coef = ft(0.0)
            p.normal_model = 0
            return p
        ro = c.rolling
        if isinstance(c, HertzMindlin):
            e_star, g_star = c.moduli(mat_i, mat_j)
            p.normal_model = NORMAL_CODES["hertz"]
            p.kn, p.kt, p.cn, p.ct = ft(0.0), ft(0.0), ft(0.0), ft(0.0)
            p.e_star, p.g_star, p.beta = ft(e_star), ft(g_star), ft(c.beta)
            p.rho_i, p.rho_j = ft(mat_i.density), ft(0.0 if wall else mat_j.density)
            p.mu = ft(c.mu if c.tangential else 0.0)
            p.kr_coef = ft(c.kr_coef(e_star, g_star))
        else:
            p.normal_model = NORMAL_CODES["linear"]
            p.kn, p.kt, p.cn, p.ct, p.mu = (ft(v) for v in (c.kn, c.kt, c.cn, c.ct, c.mu))
            p.kr_coef = ft(c.kr_coef)
        p.rolling_model = ROLLING_CODES[ro.model.value]
        p.mu_r, p.eta_r, p.c_r, p.gamma = (ft(v) for v in (ro.mu_r, ro.eta_r, ro.c_r, ro.gamma))
        p.zeta_r = ft(NO_LIMIT if math.isinf(ro.zeta_r) else ro.zeta_r)
        if isinstance(ro.width, str):
            p.width_rule = WIDTH_CODES[ro.width]
            p.width = ft(0.0)
        else:
            p.width_rule = WIDTH_CODES["fixed"]
            p.width = ft(ro.width)
        return p


def pair_params_array(ft, materials: list, contacts: dict, device, wall_contacts: dict | None = None) -> wp.array:
    """The kernels' pair table: rows 0 .. nm^2-1 particle-particle (a * nm + b), then for wall material wm
    nm^2 + wm * nm + a; both halves index the same symmetric contact table (``ModelBuilder.finalize``), or the
    walls' rows ``wall_contacts`` (the solver's, where it sets a pair's damping for its time step)."""
    nm = len(materials)
    PairParams = make_pair_params_struct(ft)
    table = []
    for k in range(2 * nm * nm):
        key = divmod(k % (nm * nm), nm)
        wall = k >= nm * nm
        mat_i, mat_j = (key[1], key[0]) if wall else key  # the row's particle, its partner (or wall)
        source = wall_contacts if wall and wall_contacts is not None else contacts
        table.append(ModelBuilder._pair_struct(PairParams, ft, source.get(key), materials[mat_i], materials[mat_j],
                                               wall))
    return wp.array(table, dtype=PairParams, device=device)


def _corner(p) -> str:
    """A box corner as a reader writes it: (x, y, z) of plain numbers."""
    return "(" + ", ".join(f"{float(v):g}" for v in p) + ")"
