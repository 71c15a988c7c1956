"""The host pair search (NumPy, O(N) by a cell hash): initial overlaps (the solver's set-up check), the
longest Verlet row (the automatic row length), and the contacts in force read back from the rows.
Brute-force twins of the kernels' search, used where the host needs an answer once, not every step."""

from __future__ import annotations

import numpy as np

from .flags import is_active, is_fixed


def initial_overlaps(model, state, limit: float = 0.1) -> dict:
    """Overlaps of the active particles with each other and with the walls (host NumPy, exact).

    Overlap of a pair d = R_i + R_j - |x_i - x_j| (minimum image along periodic axes), of a wall its
    overlap at the walls' start (``walls.gaps`` at t = 0: a plane's d = R_i - (x_i - p).n); reported
    relative to the smaller radius (the wall's: R_i).
    A cell hash of side 2 R_max finds the candidate pairs (the 27 neighbouring cells, each
    pair once), so the cost is O(N).  Returns count (d > 0), count_over (d > limit R_min),
    worst (largest d / R_min) and worst_pair (a description).
    """
    flags = state.particle_flags.numpy()
    act = np.nonzero(is_active(flags))[0]
    fixed = is_fixed(flags)
    x = state.particle_x.numpy()[act].astype(float)
    r = model.radius_np[act]
    out = {"count": 0, "count_over": 0, "worst": 0.0, "worst_pair": "none"}

    def note(rel, desc):
        if rel.size:
            out["count"] += int((rel > 0).sum())
            out["count_over"] += int((rel > limit).sum())
            k = int(np.argmax(rel))
            if rel[k] > out["worst"]:
                out["worst"] = float(rel[k])
                out["worst_pair"] = desc(k)

    from .walls import gaps

    d_walls = gaps(model.walls, x, r, 0.0)[0]
    for w in range(model.wall_count):
        d = d_walls[:, w]
        moving = ~fixed[act]
        rel = np.where(moving, d / r, 0.0)
        note(rel, lambda k, w=w: f"particle {act[k]} and wall {w}")
    if not model.law.pairs or len(act) < 2:
        return out
    g = model.grid
    for i_rep, j_rep, dist in near_pairs(x, g.lo_np, g.hi_np, g.h, g.dims, model.law.periodic):
        d = r[i_rep] + r[j_rep] - dist
        both_fixed = fixed[act[i_rep]] & fixed[act[j_rep]]
        rel = np.where(both_fixed, 0.0, d / np.minimum(r[i_rep], r[j_rep]))
        note(rel, lambda k: f"particles {act[i_rep[k]]} and {act[j_rep[k]]}")
    return out


def near_pairs(x, lo, hi, h, dims, periodic):
    """The candidate pairs of a cell hash of side h over [lo, hi] (27 neighbouring cells, each pair once,
    i < j), by blocks of one neighbour offset: yields (i, j, |x_i - x_j|) arrays, minimum image along
    the periodic axes.  Host NumPy, O(N)."""
    x = np.asarray(x, dtype=float)
    lo = np.asarray(lo, dtype=float)
    length = np.asarray(hi, dtype=float) - lo
    dims = np.array([dims[0], dims[1], dims[2]], dtype=np.int64)
    per = np.array(periodic)
    cell = np.clip(np.floor((x - lo) / np.asarray(h, dtype=float)).astype(np.int64), 0, dims - 1)

    def key(c):
        return (c[:, 2] * dims[1] + c[:, 1]) * dims[0] + c[:, 0]

    order = np.argsort(key(cell), kind="stable")
    skeys = key(cell)[order]
    offsets = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)]
    for off in offsets:  # a periodic axis has >= 3 cells, so the 27 cells are distinct
        nc = cell + np.array(off)
        nc = np.where(per, nc % dims, nc)
        ok = np.all((nc >= 0) & (nc < dims), axis=1)
        ii = np.nonzero(ok)[0]
        kk = key(nc[ok])
        start = np.searchsorted(skeys, kk, "left")
        end = np.searchsorted(skeys, kk, "right")
        cnt = end - start
        if cnt.sum() == 0:
            continue
        i_rep = np.repeat(ii, cnt)
        pos = np.repeat(start - np.cumsum(cnt) + cnt, cnt) + np.arange(cnt.sum())
        j_rep = order[pos]
        sel = i_rep < j_rep
        i_rep, j_rep = i_rep[sel], j_rep[sel]
        delta = x[i_rep] - x[j_rep]
        delta = np.where(per, delta - length * np.round(delta / length), delta)
        yield i_rep, j_rep, np.linalg.norm(delta, axis=1)


def verlet_row_fill(x, r, flags, walls, skin, grid, periodic, owner_rows: bool = False) -> int:
    """The longest Verlet row these positions give (``kernels/neighbours.py``): per moving particle, the
    walls within the skin (a translating wall: always; ``kernels/walls.py``) plus the active partners within
    R_i + R_j + skin (a fixed particle's row is empty).  ``owner_rows``: only the partners the row evaluates
    (of higher index, or fixed), the rows of the one-kernel step.  ``walls``: the ``walls.Wall`` list; host
    NumPy over ``near_pairs``."""
    act = np.nonzero(is_active(flags))[0]
    if len(act) == 0:
        return 0
    moving = ~is_fixed(flags[act])
    xa, ra = np.asarray(x, dtype=float)[act], np.asarray(r, dtype=float)[act]
    fill = np.zeros(len(act), dtype=np.int64)
    if walls:
        from .walls import gaps

        d = gaps(walls, xa, ra, 0.0)[0]
        listed = (d > -skin) | np.array([w.translating for w in walls])[None, :]
        fill += listed.sum(axis=1).astype(np.int64)
    for i_rep, j_rep, dist in near_pairs(xa, grid.lo_np, grid.hi_np, grid.h, grid.dims, periodic):
        near = dist < ra[i_rep] + ra[j_rep] + skin
        if owner_rows:
            a, b = i_rep[near], j_rep[near]
            lower = np.where(act[a] < act[b], a, b)
            higher = np.where(act[a] < act[b], b, a)
            owner = np.where(moving[lower], lower, higher)  # the lower index, unless it is fixed
            np.add.at(fill, owner[moving[owner]], 1)  # two fixed particles: no row holds the pair
        else:
            np.add.at(fill, i_rep[near], 1)
            np.add.at(fill, j_rep[near], 1)
    return int(fill[moving].max()) if moving.any() else 0


def touching_pairs(state, walls: bool = False) -> set[tuple[int, int]]:
    """The contacts in force at the last step, read from the contact rows: ordered pairs (i, j), both
    (i, j) and (j, i) for two particles in contact; with ``walls``, also (i, -2 - w) for particle i on
    wall w.

    With particle pairs the rows are Verlet lists (every partner within the skin): a contact is read
    from the entry of the row that owns it (a wall; a partner of higher index; a fixed partner: a fixed
    particle has an empty row), in contact while its ``contact_touch`` flag is set (the mirror entries'
    flags belong to the two-pass step: ``kernels/step_two_pass.py``).  Without, a row holds only the contacts
    in force.  A row ends at its first -1; what follows is left over from earlier rows."""
    ids = state.contact_id.numpy()
    if state.contact_touch is None:
        on = np.cumprod(ids != -1, axis=1).astype(bool)  # a row ends at its first -1 (the rest is stale)
    else:
        on = state.owned_entries() & (state.contact_touch.numpy() != 0)
    out = set()
    for i, k in zip(*np.nonzero(on)):
        j = int(ids[i, k])
        if j >= 0:
            out.add((int(i), j))
            out.add((j, int(i)))
        elif walls:
            out.add((int(i), j))
    return out
