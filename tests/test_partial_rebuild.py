"""Partial list rebuilds (``Solver(partial_rebuild=f)``, ``kernels/neighbours.py``): only the rows around the
particles that moved more than f x skin since their rows were built are rebuilt, every row stays the set of
partners within reach of the reference positions, and the trajectory is bitwise that of rebuilding every row."""

import numpy as np
import pytest

import rollsim as rs
from rollsim.errors import ConfigError
from rollsim.engine.pairs import touching_pairs


def falling_cloud(partial, periodic=False, threads=1, n=400, seed=7):
    """A jittered lattice of spheres over a floor (or in a periodic box), without gravity: its five lower layers at
    rest, the two above thrown down onto them, so that at a rebuild some particles have moved far and many
    little."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(8), np.arange(8), np.arange(7), indexing="ij"), -1).reshape(-1, 3)[:n]
    x = g * 0.0045 + rng.uniform(-0.0002, 0.0002, (n, 3)) + (0.0, 0.0, 0.0022)  # apart: 4.1 mm > 2 r_max
    r = rng.uniform(0.0015, 0.002, n)
    v = (rng.normal(scale=0.05, size=(n, 3)) + (0.0, 0.0, -0.5)) * (g[:, 2:] >= 5)  # the lowest five layers at rest
    b = rs.ModelBuilder(skin=4e-4)
    m = b.add_material(rs.Material("m", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=2e3, kt=600.0, cn=0.05, ct=0.0, mu=0.5,
                                         rolling=rs.Rolling("epsd", mu_r=0.1, eta_r=0.3)))
    if periodic:
        b.set_domain((-0.0025, -0.0025, -0.01), (0.0335, 0.0335, 0.06), periodic=(True, True, False))
    else:
        b.set_domain((-0.05, -0.05, -0.01), (0.08, 0.08, 0.06))
    b.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), m)
    b.add_spheres(x, r, m, v=v)
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=1e-5, gravity=(0.0, 0.0, 0.0), threads=threads, partial_rebuild=partial)
    return model, state, solver, r


def history(state):
    """Each touching pair's springs (the rows' other entries depend on when they were built)."""
    ids, sh, ro, tc = (state.contact_id.numpy(), state.contact_shear.numpy(), state.contact_roll.numpy(),
                       state.contact_touch.numpy())
    live = np.cumprod(ids != -1, axis=1).astype(bool)  # what follows a row's end is stale
    out = {}
    for i, k in zip(*np.nonzero((tc != 0) & live)):
        out[(int(i), int(ids[i, k]))] = (sh[i, k].tobytes(), ro[i, k].tobytes())
    return out


@pytest.mark.parametrize("periodic", [False, True], ids=["walls", "periodic"])
def test_partial_rebuilds_give_bitwise_the_full_rebuilds_trajectory(periodic):
    runs = []
    for partial in (0.0, 0.25, 0.5):
        model, state, solver, _ = falling_cloud(partial, periodic)
        solver.run(steps=3000, chunk=250)
        runs.append((solver, state))
    (s0, ref), *rest = runs
    assert s0.rebuild_stats() == {} and s0.rebuilds > 10
    for solver, st in rest:
        for name in ("particle_x", "particle_v", "particle_omega", "particle_f"):
            assert np.array_equal(getattr(ref, name).numpy(), getattr(st, name).numpy()), (solver.partial_rebuild, name)
        assert history(ref) == history(st) and len(history(st)) > 10
        stats = solver.rebuild_stats()
        # partial rebuilds happened and rebuilt fewer rows than every row at every rebuild would have
        assert stats["partial_rebuilds"] > 5, stats
        assert stats["rows_rebuilt"] < 0.7 * solver.rebuilds * model.particle_count, (stats, solver.rebuilds)


def test_a_poured_pile_is_bitwise_the_same_with_partial_rebuilds():
    """The pile scene (its default rebuilds partially): the same pour with every row rebuilt at every
    rebuild, bit for bit, with far fewer rows rebuilt."""
    from rollsim.params import resolve
    from rollsim.scenes import poured_pile as pp

    out = []
    for partial in (0.0, 0.25):
        cfg = resolve(pp.PARAMS, pp.CASES, "small", sets=["pour.count=300", "settle.max_time=0.05",
                                                          "output.frame_interval=0", f"neighbours.partial={partial}"])
        summary, _, solver = pp.simulate(cfg)
        out.append((summary, solver, solver.state.numpy()))
    (s0, v0, a), (s1, v1, b) = out
    for name in ("particle_x", "particle_v", "particle_omega", "contact_count"):  # not the rebuild count
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert s0["angle_of_repose_deg"] == s1["angle_of_repose_deg"]
    moving = int(np.sum((a["particle_flags"] & 3) == 1))
    stats = v1.rebuild_stats()
    assert stats["partial_rebuilds"] > 0.3 * v1.rebuilds and stats["rows_rebuilt"] < 0.7 * v1.rebuilds * moving, stats


def test_every_row_is_the_reach_of_the_reference_positions_at_every_step():
    """Stepping one step at a time: the rows flagged in contact are exactly the brute-force contacts, and each
    row lists exactly the partners of higher index within R_i + R_j + skin of the reference positions (each
    particle's own: a partial rebuild resets only those of the particles that moved)."""
    model, state, solver, r = falling_cloud(0.25, n=300)
    solver.run(steps=1)
    partial_seen = 0
    skin = model.skin
    for step in range(400):
        x = state.particle_x.numpy().copy()  # the positions this step's forces see
        solver.step()
        if step % 20 == 19 or step < 5:
            active = state.particle_flags.numpy() > 0
            idx = np.flatnonzero(active)
            d = np.linalg.norm(x[idx, None] - x[None, idx], axis=2)
            touch = (r[idx, None] + r[None, idx] - d > 0) & ~np.eye(len(idx), dtype=bool)
            expected = {(int(idx[a]), int(idx[b])) for a, b in zip(*np.nonzero(touch))}
            assert touching_pairs(state) == expected, step
            xr = state.x_ref.numpy()
            dr = np.linalg.norm(xr[:, None] - xr[None], axis=2)
            within = (dr < r[:, None] + r[None] + skin) & ~np.eye(len(r), dtype=bool)
            ids = state.contact_id.numpy()
            for i in np.flatnonzero(active):
                row = ids[i].tolist()
                row = row[: row.index(-1)] if -1 in row else row
                assert [j for j in row if j >= 0] == [j for j in np.flatnonzero(within[i] & active) if j > i], (step, i)
            partial_seen = solver.rebuild_stats()["partial_rebuilds"]
    assert partial_seen > 3
    assert int(state.overflow.numpy()[0]) == 0


def test_threads_with_partial_rebuilds_are_bitwise_one_thread(monkeypatch):
    monkeypatch.setattr(rs.Solver, "MIN_PARTICLES_PER_THREAD", 1)
    out = []
    for t in (1, 2):
        model, state, solver, _ = falling_cloud(0.25, threads=t)
        assert solver.threads == t
        solver.run(steps=1000, chunk=250)
        out.append((solver.rebuild_stats(), state.numpy()))
    assert out[0][0] == out[1][0] and out[0][0]["partial_rebuilds"] > 3
    for name in ("particle_x", "particle_v", "particle_omega", "particle_f", "rebuild"):
        np.testing.assert_array_equal(out[0][1][name], out[1][1][name], err_msg=name)


@pytest.mark.parametrize("bad", [-0.1, 0.6, "half", True, float("nan")])
def test_bad_partial_fractions_are_refused(bad):
    model, state, _, _ = falling_cloud(0.0, n=20)
    with pytest.raises(ConfigError, match="partial_rebuild"):
        rs.Solver(model, state, dt=1e-5, max_initial_overlap=float("inf"), guards=False, partial_rebuild=bad)


def test_the_two_pass_step_rebuilds_every_row():
    model, state, _, _ = falling_cloud(0.0, n=50)
    solver = rs.Solver(model, state, dt=1e-5, max_initial_overlap=float("inf"), guards=False, two_pass=True,
                       partial_rebuild=0.25)
    assert solver.partial_rebuild == 0.0  # its full rows carry links into other rows


def test_rows_that_did_not_move_are_edited_and_a_full_edit_pool_falls_back_to_the_cells():
    """A partial rebuild edits the rows of grains that did not move (their entries with moved grains dropped,
    the moved grains now in reach merged in: ``MARK_EDIT``) and rebuilds a row from the cells when the edit
    pool is full (``MARK_REBUILD``); both keep the trajectory bitwise that of rebuilding every row."""
    from rollsim.kernels.neighbours import MARK_EDIT, MARK_REBUILD
    import warp as wp

    runs = []
    for partial, pool in ((0.0, None), (0.25, None), (0.25, 3)):
        model, state, solver, _ = falling_cloud(partial)
        if pool is not None:  # a pool of 3 places: most lists find it full
            state.edit_pool = wp.zeros((pool, 2), dtype=wp.int32, device=state.edit_pool.device)
        marks = set()
        solver.run(steps=1)
        for _ in range(1500):  # step by step (``run`` starts with a full rebuild): the marks of each rebuild
            solver.step()
            if partial:
                marks |= set(np.unique(state.moved.numpy()).tolist())
        runs.append((state.numpy(), marks, solver))
    (ref, _, _), (edited, marks, s1), (fallback, marks_small, s2) = runs
    assert MARK_EDIT in marks and MARK_REBUILD not in marks, marks
    assert MARK_REBUILD in marks_small and MARK_EDIT in marks_small, marks_small
    for st in (edited, fallback):
        for name in ("particle_x", "particle_v", "particle_omega", "particle_f", "contact_count"):
            np.testing.assert_array_equal(ref[name], st[name], err_msg=name)
    assert s1.rebuild_stats() == s2.rebuild_stats() and s1.rebuild_stats()["partial_rebuilds"] > 5
