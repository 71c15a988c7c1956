"""Re-sorting the particles in storage for memory locality during a run (``Solver(sort_every=S)``).

A pour fills its slots in the order of arrival: the grains that land side by side on a cone's flank
arrived seconds apart, so a row's partners sit far apart in memory and each pair read misses the cache.
Measured on the 200 000-sphere pile as it ended (``python bench/pile_order.py``, docs/bench/pile-order.md):
the step costs more in the order of arrival than in cell order.  LAMMPS and LIGGGHTS re-sort their atoms
for the same reason (``atom_modify sort Nfreq binsize``, every 1000 steps by default).

At every step > 0 that is a multiple of ``S`` (``Solver.run`` ends a chunk there, so the steps of the sorts
do not depend on how a run was split into calls, and a resumed run sorts where the first did) the host:

1. orders the active particles by the cell of side 2 R_max they are in (``builder.spatial_order``: z, then
   y, then x; ties by slot; the Morton and Hilbert curves ran the step slower, docs/bench/pile-curves.md),
   among the slots that active particles hold: an inactive slot (a grain still to be poured, or removed)
   stays where it is, so insertion that activates slots in order is unchanged;
2. moves every particle-long array of the model and the state to the new slots (``PARTICLE_FIELDS``,
   ``MODEL_FIELDS``);
3. renumbers the rows: an entry keeps its history; a pair of two moving particles is evaluated by the
   lower slot (``kernels/rows.py``, ``owns``), so a pair whose order flips moves to its other particle's
   row, seen from that side: n -> -n, and the shear and rolling springs, relative displacements of the
   row's particle against its partner (``kernels/contact_law.py``: xi_t and the integral of
   w_roll = (w_i - w_j)_t), change sign; walls and fixed partners stay in their particle's row; each row
   sorted by key again;
4. flags a list rebuild (the cell table holds the old slots).

``State.particle_tag`` holds the particle's index in the model as built (``finalize``), so outputs name a
grain the same way whether or not it was moved (VTK ``id``), and a checkpoint restores the model's arrays
in the order the state was saved in (``apply_order``).

The sums of a particle's force change order (its partners' slots change), so a run with sorting is not
bitwise one without it; it is the same physics (``tests/test_reorder.py``: the rows' contents, and a
pack's trajectory against the unsorted one to round-off), and one thread and many still give the same
bits (the sort is host code on the same state).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .flags import is_active, is_fixed
from ..kernels.primitives import SLOT_FREE

# the state's particle-long arrays (moved with their particle); every other state field is a row field
# (``State.ROW_FIELDS``), transient (``State.TRANSIENT``) or not particle-long: ``tests/test_reorder.py``
# checks that every (N,) field of a model's state is one of these
PARTICLE_FIELDS = ("particle_flags", "particle_x", "particle_v", "particle_omega", "particle_q", "particle_f",
                   "particle_t", "x_ref", "contact_count", "particle_e", "particle_calm", "wake", "particle_tag")
# the model's: device arrays, then their host copies
MODEL_FIELDS = ("particle_radius", "particle_inv_mass", "particle_inv_inertia", "particle_rolling_inertia",
                "particle_material")
MODEL_HOST_FIELDS = ("radius_np", "mass_np", "material_np")


def allocate(state) -> None:
    """The arrays a sorting run keeps (once): ``particle_tag`` (N,) int32, the particle's index as built,
    and ``sorted_at`` (1,) int64, the step of the last sort (-1 before the first)."""
    if state.particle_tag is None:
        n = state.particle_flags.shape[0]
        dev = state.particle_flags.device
        state.particle_tag = wp.array(np.arange(n, dtype=np.int32), dtype=wp.int32, device=dev)
        state.sorted_at = wp.array(np.array([-1], dtype=np.int64), dtype=wp.int64, device=dev)


def slot_order(state, model) -> np.ndarray:
    """The permutation ``perm`` (new slot -> old slot) of a sort: the active particles' slots, refilled in
    cell order (``builder.spatial_order``); the inactive slots map to themselves."""
    from .builder import spatial_order

    flags = state.particle_flags.numpy()
    slots = np.flatnonzero(is_active(flags))
    perm = np.arange(len(flags))
    if len(slots) > 1:
        x = state.particle_x.numpy()[slots].astype(float)
        sub = spatial_order(x, model.radius_np[slots], np.ones(len(slots), dtype=bool))
        perm[slots] = slots[sub]
    return perm


def renumbered_rows(state, perm: np.ndarray, flags_new: np.ndarray) -> dict:
    """The owner rows (``kernels/rows.py``) of the state after moving particle ``perm[i]`` to slot i, as
    host arrays ``{contact_id, contact_touch, contact_shear, contact_roll}`` (those the state has) of width
    max(K, the longest new row); see the module doc, step 3.  Full rows give their owned entries (the
    rebuild that follows adds the mirror entries)."""
    ids = state.contact_id.numpy()
    n, k = ids.shape
    keep = state.owned_entries()
    r_old, c_old = np.nonzero(keep)
    key = ids[r_old, c_old].astype(np.int64)
    new_of = np.empty(n, dtype=np.int64)
    new_of[perm] = np.arange(n)
    a = new_of[r_old]
    pair = key >= 0
    b = np.where(pair, new_of[np.maximum(key, 0)], key)
    fixed_new = is_fixed(flags_new)
    swap = pair & ~fixed_new[np.maximum(b, 0)] & (b < a)
    row = np.where(swap, b, a)
    new_key = np.where(swap, a, b)
    order = np.lexsort((new_key, row))
    row, new_key = row[order], new_key[order]
    counts = np.bincount(row, minlength=n)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    col = np.arange(len(row)) - start[row]
    width = max(k, int(counts.max()) if n else 0)
    out = {"contact_id": np.full((n, width), SLOT_FREE, dtype=np.int32)}
    out["contact_id"][row, col] = new_key
    sign = np.where(swap, -1.0, 1.0)[order]
    for name in ("contact_touch", "contact_shear", "contact_roll"):
        arr = getattr(state, name)
        if arr is None:
            continue
        v = arr.numpy()
        new = np.zeros((n, width) + v.shape[2:], dtype=v.dtype)
        vals = v[r_old, c_old][order]
        if name != "contact_touch":
            vals = (vals * sign[:, None]).astype(v.dtype)
        new[row, col] = vals
        out[name] = new
    return out


def resort(model, state) -> bool:
    """Sort the particles in storage (the module doc); returns False (nothing done) when they are in cell
    order already.  Rows wider than the state's are allocated anew (``State.resize_rows``): the caller's
    captured graphs then hold old arrays.  Host side, between steps; the caller flags the list rebuild."""
    allocate(state)
    perm = slot_order(state, model)
    if np.array_equal(perm, np.arange(len(perm))):
        return False
    flags_new = state.particle_flags.numpy()[perm]
    rows = renumbered_rows(state, perm, flags_new)
    if rows["contact_id"].shape[1] != state.contact_id.shape[1]:
        state.resize_rows(rows["contact_id"].shape[1])
    for name, v in rows.items():
        getattr(state, name).assign(v)
    if state.contact_mirror is not None:
        state.contact_mirror.zero_()  # full rows: set again by the rebuild's link_rows
    for name in PARTICLE_FIELDS:
        a = getattr(state, name)
        if a is not None:
            a.assign(a.numpy()[perm])
    _move_model(model, perm)
    return True


def _move_model(model, perm: np.ndarray) -> None:
    for name in MODEL_FIELDS:
        a = getattr(model, name)
        if a is not None:
            a.assign(a.numpy()[perm])
    for name in MODEL_HOST_FIELDS:
        setattr(model, name, getattr(model, name)[perm])
    model.order = (np.arange(len(perm)) if model.order is None else model.order)[perm]


def apply_order(model, tag: np.ndarray) -> None:
    """Put the model's particle arrays in the order ``tag`` (slot -> index as built), wherever they are now:
    after a checkpoint of a sorting run is restored into a model as built."""
    tag = np.asarray(tag, dtype=np.int64)
    now = np.arange(len(tag)) if model.order is None else model.order
    if np.array_equal(now, tag):
        return
    slot_of = np.empty(len(now), dtype=np.int64)
    slot_of[now] = np.arange(len(now))
    _move_model(model, slot_of[tag])


def built_index(state) -> np.ndarray:
    """Each slot's particle index as built (``finalize``): the tag of a sorting run, else the slot."""
    n = state.particle_flags.shape[0]
    return state.particle_tag.numpy().copy() if state.particle_tag is not None else np.arange(n)

