"""Cell-list neighbour search against O(N^2) brute force; contact history through rebuilds."""

import math

import numpy as np
import pytest

import rollsim as rs


def brute_force_contacts(x, r, active):
    idx = np.flatnonzero(active)
    d = np.linalg.norm(x[idx, None, :] - x[None, idx, :], axis=2)
    touch = (r[idx, None] + r[None, idx] - d > 0) & ~np.eye(len(idx), dtype=bool)
    return {(int(idx[a]), int(idx[b])) for a, b in zip(*np.nonzero(touch))}


def contacts_from_slots(state):
    from rollsim.engine.pairs import touching_pairs

    return touching_pairs(state)


def make_cloud(kind, n, rng):
    r = rng.uniform(0.001, 0.003, n)  # size ratio 3:1
    if kind == "sparse":
        x = rng.uniform(-0.08, 0.02, (n, 3))
    elif kind == "clustered":
        centres = rng.uniform(-0.04, 0.0, (5, 3))
        x = centres[rng.integers(5, size=n)] + rng.normal(scale=0.006, size=(n, 3))
    else:  # dense: a jittered lattice with many contacts
        side = int(math.ceil(n ** (1 / 3)))
        g = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3)[:n]
        x = -0.03 + g * 0.004 + rng.normal(scale=0.0005, size=(n, 3))
    return x, r


@pytest.mark.parametrize("kind", [pytest.param("sparse", marks=pytest.mark.slow), "clustered",
                                  pytest.param("dense", marks=pytest.mark.slow)])  # fast tier: one
def test_cell_list_finds_exactly_the_brute_force_contacts(kind):
    rng = np.random.default_rng({"sparse": 1, "clustered": 2, "dense": 3}[kind])
    n = 600
    x, r = make_cloud(kind, n, rng)
    b = rs.ModelBuilder(contact_slots=64)
    m = b.add_material(rs.Material("m", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=1.0, kt=0.5, cn=0.0, ct=0.0, mu=0.5,
                                         rolling=rs.Rolling("epsd", mu_r=0.1)))
    b.set_domain((-0.2, -0.2, -0.2), (0.2, 0.2, 0.2), cell_capacity=96)
    v = rng.normal(scale=0.5, size=(n, 3))
    b.add_spheres(x, r, m, v=v)
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=2e-4, gravity=(0, 0, 0), force_dt=True, max_initial_overlap=float("inf"), guards=False)
    # the host-side initial-overlap check (cell hash in NumPy) counts the same contacts
    from rollsim.engine.pairs import initial_overlaps

    assert 2 * initial_overlaps(model, state)["count"] == len(brute_force_contacts(x, r, np.ones(n, bool)))  # ordered
    total = 0
    for step in range(40):
        xs = state.particle_x.numpy().copy()  # on the CPU device .numpy() is a view
        solver.run(steps=1)
        found = contacts_from_slots(state)
        expected = brute_force_contacts(xs, r, state.particle_flags.numpy() > 0)
        assert found == expected, (step, len(found ^ expected))
        counts = state.contact_count.numpy()
        assert counts.sum() == len(expected)
        total += len(expected)
    assert total > 40 * (20 if kind != "sparse" else 1)


def test_resting_sphere_keeps_static_friction_through_rebuilds():
    """A sphere on a fixed sphere under tilted gravity (tan a = 0.15 < mu, and below the rolling limit):
    it must stay put, holding the load in its tangential and rolling springs, step after step."""
    R, rho, kn = 0.002, 2500.0, 1e4
    m = rho * 4 / 3 * math.pi * R**3
    alpha = math.atan(0.15)
    g = 9.81
    grav = (g * math.sin(alpha), 0.0, -g * math.cos(alpha))
    b = rs.ModelBuilder()
    mat = b.add_material(rs.Material("m", rho))
    c = rs.ContactParams(kn=kn, kt=kn * 2 / 7, cn=2 * math.sqrt(m / 2 * kn) * 0.5, ct=0.01, mu=0.5,
                         rolling=rs.Rolling("epsd", mu_r=0.8, eta_r=0.5))
    b.set_contact(mat, mat, c)
    b.set_domain((-0.02, -0.02, -0.02), (0.02, 0.02, 0.03))
    b.add_sphere((0, 0, 0), R, mat, fixed=True)
    delta = m * g * math.cos(alpha) / kn
    top = b.add_sphere((0, 0, 2 * R - delta), R, mat)
    model, state = b.finalize()
    solver = rs.Solver(model, state, gravity=grav)
    solver.run(0.05)
    x1 = state.particle_x.numpy()[top].copy()
    slot = list(state.contact_id.numpy()[top]).index(0)
    solver.run(0.2)
    x2 = state.particle_x.numpy()[top]
    assert list(state.contact_id.numpy()[top]).index(0) == slot
    # the load is carried by the shear spring: |k_t s| ~ m g sin(a)
    s = state.contact_shear.numpy()[top, slot]
    assert np.linalg.norm(c.kt * s) == pytest.approx(m * g * math.sin(alpha), rel=0.05)
    # no creep: over 0.2 s it moves far less than one step of free sliding would allow
    assert np.linalg.norm(x2 - x1) < 1e-3 * R
    assert np.linalg.norm(state.particle_v.numpy()[top]) < 1e-4


def test_periodic_box_finds_the_minimum_image_contacts_and_wraps():
    """x and y periodic (L = 0.03 m, 5 cells of 6 mm): the kernel's contacts equal a brute-force
    minimum-image search every step, particles leaving a periodic side re-enter, none is removed."""
    rng = np.random.default_rng(7)
    n, L = 400, 0.03
    r = rng.uniform(0.001, 0.003, n)
    x = rng.uniform(0, L, (n, 3)) * (1, 1, 0.5)
    b = rs.ModelBuilder(contact_slots=64)
    m = b.add_material(rs.Material("m", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=1.0, kt=0.5, cn=0.0, ct=0.0, mu=0.5))
    b.set_domain((0, 0, -0.1), (L, L, 0.1), cell_capacity=96, periodic=(True, True, False))
    b.add_spheres(x, r, m, v=rng.normal(scale=0.4, size=(n, 3)) * (1, 1, 0.1))
    model, state = b.finalize()
    assert tuple(model.law.periodic) == (True, True, False)
    solver = rs.Solver(model, state, dt=2e-4, gravity=(0, 0, 0), force_dt=True, max_initial_overlap=float("inf"), guards=False)
    wrapped = 0
    for step in range(60):
        xs = state.particle_x.numpy().copy()
        solver.run(steps=1)
        xn = state.particle_x.numpy()
        wrapped += int(np.sum(np.abs(xn[:, :2] - xs[:, :2]) > L / 2))
        # wrapped at the start of each step, so at most one step's travel outside [0, L)
        assert np.all((xn[:, :2] >= -2e-4) & (xn[:, :2] < L + 2e-4))
        delta = xs[:, None, :] - xs[None, :, :]
        delta[..., :2] -= L * np.round(delta[..., :2] / L)
        touch = (r[:, None] + r[None, :] - np.linalg.norm(delta, axis=2) > 0) & ~np.eye(n, dtype=bool)
        expected = {(int(a), int(c)) for a, c in zip(*np.nonzero(touch))}
        assert contacts_from_slots(state) == expected, step
    assert wrapped > 10
    assert int(state.removed.numpy()[0]) == 0
    f = state.particle_f.numpy()
    assert np.abs(f.sum(0)).max() < 1e-12 * np.abs(f).sum()  # third law across the periodic seam


def _verlet_cloud(skin, kind="dense", n=500, seed=11):
    rng = np.random.default_rng(seed)
    x, r = make_cloud(kind, n, rng)
    b = rs.ModelBuilder(contact_slots=96, skin=skin)
    m = b.add_material(rs.Material("m", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=20.0, kt=6.0, cn=0.0, ct=0.0, mu=0.5,
                                         rolling=rs.Rolling("epsd", mu_r=0.1, eta_r=0.3)))
    b.add_plane((0, 0, -0.04), (0, 0, 1), m)
    b.set_domain((-0.2, -0.2, -0.2), (0.2, 0.2, 0.2), cell_capacity=128)
    b.add_spheres(x, r, m, v=rng.normal(scale=0.05, size=(n, 3)))
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=2e-4, gravity=(0, 0, -9.81), force_dt=True,
                       max_initial_overlap=float("inf"), guards=False)
    return model, state, solver, r


@pytest.mark.parametrize("skin", [pytest.param(0.0, marks=pytest.mark.slow), 2e-4,
                                  pytest.param(1e-3, marks=pytest.mark.slow)])  # fast tier: one
def test_verlet_rows_hold_every_contact_between_rebuilds(skin):
    """Stepping without forced rebuilds (``Solver.step``): the rows flagged in contact are exactly the
    brute-force contacts at every step, and a row lists every partner within R_i + R_j + skin of the
    positions at its last rebuild (``x_ref``) that it evaluates: one thread, owner rows (partners of higher
    index; no particle here is fixed)."""
    model, state, solver, r = _verlet_cloud(skin)
    solver.run(steps=1)  # the first (forced) rebuild
    for step in range(60):
        xs = state.particle_x.numpy().copy()
        solver.step()
        expected = brute_force_contacts(xs, r, state.particle_flags.numpy() > 0)
        assert contacts_from_slots(state) == expected, step
    xr = state.x_ref.numpy()
    ids = state.contact_id.numpy()
    d = np.linalg.norm(xr[:, None] - xr[None], axis=2)
    within = (d < r[:, None] + r[None] + skin) & ~np.eye(len(r), dtype=bool)
    for i in range(len(r)):
        row = ids[i].tolist()
        row = row[: row.index(-1)] if -1 in row else row
        assert sorted(j for j in row if j >= 0) == [j for j in np.flatnonzero(within[i]) if j > i], i
    rebuilds = solver.rebuilds
    if skin == 0.0:
        assert rebuilds == 61  # every step
    else:
        assert 1 <= rebuilds < 61
    assert int(state.overflow.numpy()[0]) == 0


def test_trajectory_does_not_depend_on_the_rebuild_schedule():
    """Rows sorted by key and holding every partner in reach: a skin of 0 (a rebuild every step) and a
    skin of 1 mm (a few rebuilds) give bitwise the same positions, velocities and springs."""
    out = []
    for skin in (0.0, 1e-3):
        model, state, solver, r = _verlet_cloud(skin)
        solver.run(steps=150)
        out.append((solver.rebuilds, state.particle_x.numpy().copy(), state.particle_v.numpy().copy(),
                    state.particle_omega.numpy().copy(), sorted(contacts_from_slots(state))))
    (n0, *a), (n1, *b) = out
    assert n0 == 150 and n1 < n0 // 2, (n0, n1)
    for u, w in zip(a[:3], b[:3]):
        np.testing.assert_array_equal(u, w)
    assert a[3] == b[3] and len(a[3]) > 50


@pytest.mark.slow
def test_rows_widen_on_demand_and_the_trajectory_is_that_of_long_rows():
    """Automatic row length: a sparse cloud (short initial rows) falls onto a floor and packs; each
    rebuild that needs longer rows widens them and reruns the chunk, and the result is bitwise the
    run with long fixed rows (rows hold their keys in order, whatever their length)."""
    rng = np.random.default_rng(5)
    n = 240
    r = rng.uniform(0.001, 0.0015, n)
    g = np.stack(np.meshgrid(np.arange(6), np.arange(6), np.arange(7), indexing="ij"), -1).reshape(-1, 3)[:n]
    x = g * 0.0045 + rng.uniform(-0.0005, 0.0005, (n, 3)) + (0.0, 0.0, 0.002)
    out = []
    for slots in (None, 64):
        b = rs.ModelBuilder(contact_slots=slots)
        m = b.add_material(rs.Material("m", 2500.0))
        b.set_contact(m, m, rs.ContactParams(kn=2e3, kt=600.0, cn=0.02, ct=0.0, mu=0.5,
                                             rolling=rs.Rolling("epsd", mu_r=0.1, eta_r=0.3)))
        b.add_plane((0, 0, 0), (0, 0, 1), m)
        b.set_domain((-0.005, -0.005, -0.01), (0.03, 0.03, 0.05), periodic=(True, True, False))
        b.add_spheres(x, r, m)
        model, state = b.finalize()
        solver = rs.Solver(model, state)
        k0 = state.contact_id.shape[1]  # the rows the solver fitted
        solver.run(0.15)
        out.append((k0, state.contact_id.shape[1], solver.row_widenings, state.particle_x.numpy().copy(),
                    state.particle_omega.numpy().copy(), sorted(contacts_from_slots(state))))
    (k0, k1, wid, *a), (_, k_fixed, wid_fixed, *b) = out
    assert k0 < 8 and wid >= 1 and k1 > k0 and k_fixed == 64 and wid_fixed == 0, (k0, k1, wid)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2] and len(a[2]) > 0


def _cloud_run(cell_table, periodic=False, steps=300, shrink_cells=False):
    """A clustered, moving cloud with gravity on a floor (or in a periodic box), on one cell table."""
    rng = np.random.default_rng(7)
    n = 400
    x, r = make_cloud("clustered", n, rng)
    b = rs.ModelBuilder()
    m = b.add_material(rs.Material("m", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=2e3, kt=600.0, cn=0.05, ct=0.0, mu=0.5,
                                         rolling=rs.Rolling("epsd", mu_r=0.1)))
    if periodic:
        b.set_domain((-0.06, -0.06, -0.1), (0.02, 0.02, 0.1), periodic=(True, True, False), cell_table=cell_table)
    else:
        b.set_domain((-0.3, -0.3, -0.1), (0.3, 0.3, 0.2), cell_table=cell_table)
    b.add_plane((0.0, 0.0, -0.06), (0.0, 0.0, 1.0), m)
    b.add_spheres(x, r, m, v=rng.normal(scale=0.2, size=(n, 3)))
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=1e-5, max_initial_overlap=float("inf"), guards=False)  # (deep overlaps)
    if shrink_cells:  # one place per slot: the first rebuild overflows and the solver must widen them
        import warp as wp

        state.cell_particles = wp.zeros((model.grid.cell_total, 1), dtype=wp.int32, device=model.device)
    solver.run(steps=steps, chunk=50)
    return model, state, solver


@pytest.mark.parametrize("periodic", [False, True], ids=["walls", "periodic"])
def test_hashed_and_dense_cell_tables_give_bitwise_the_same_trajectory(periodic):
    md, sd, _ = _cloud_run("dense", periodic)
    mh, sh, _ = _cloud_run("hash", periodic)
    assert not md.grid.hashed and mh.grid.hashed
    assert mh.grid.cell_total < md.grid.cell_total or periodic  # memory with N, not with the box
    for name in ("particle_x", "particle_v", "particle_omega", "contact_id", "contact_shear", "contact_roll"):
        assert np.array_equal(getattr(sd, name).numpy(), getattr(sh, name).numpy()), name
    assert int(sd.rebuild.numpy()[2]) > 3  # the rows were rebuilt several times on the way


def test_a_full_cell_slot_gets_more_places_and_changes_nothing():
    _, ref, _ = _cloud_run("hash", steps=100)
    _, st, solver = _cloud_run("hash", steps=100, shrink_cells=True)
    assert solver.cell_widenings >= 2 and st.cell_particles.shape[1] > 1
    assert np.array_equal(ref.particle_x.numpy(), st.particle_x.numpy())


def _fcc(radius, spacing, n=12):
    """Centres of an fcc crystal of spheres of ``radius``, neighbours ``spacing`` x 2 R apart (1: touching)."""
    a = 2.0 * math.sqrt(2.0) * radius * spacing
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return ((g[:, None, :] + basis[None]) * a).reshape(-1, 3)


def _most_centres_in_a_cell(x, h, rng, shifts=50):
    most = 0
    for _ in range(shifts):  # the grid's origin anywhere against the crystal
        _, counts = np.unique(np.floor((x + rng.uniform(0.0, h, 3)) / h).astype(int), axis=0, return_counts=True)
        most = max(most, int(counts.max()))
    return most


@pytest.mark.parametrize("side", [2.2, 2.6, 4.0])
def test_cell_places_the_densest_pack_needs_fit_the_estimate_and_crushed_ones_the_bound(side):
    """The places per cell slot when none are given (``builder.cell_places``), against brute-force counts
    of centres in the cells of an fcc crystal (the densest packing): the touching crystal fits the
    estimate, so a dense pack never widens the slots; the crystal crushed to 0.9 of its spacing (an
    overlap of 0.2 R at every contact) fits the bound a monitored run gets."""
    from rollsim.engine.builder import cell_places

    rng = np.random.default_rng(3)
    radius = 0.002
    h = np.full(3, side * radius)
    cap, bound = cell_places(h, radius, hashed=False)
    assert _most_centres_in_a_cell(_fcc(radius, 1.0), h[0], rng) <= cap < bound
    assert _most_centres_in_a_cell(_fcc(radius, 0.9), h[0], rng) <= bound
    cap_h, bound_h = cell_places(h, radius, hashed=True)
    assert (cap_h, bound_h) == (cap + (cap + 1) // 2, bound + (bound + 1) // 2)


def test_a_monitored_run_gets_the_bound_of_places_at_once():
    """A monitored chunk cannot be run again, so its cell slots cannot widen on demand (``Solver.add_monitor``)."""
    b = rs.ModelBuilder()
    m = b.add_material(rs.Material("m", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=1e3, kt=300.0, cn=0.0, ct=0.0, mu=0.5))
    b.set_domain((-0.05, -0.05, -0.05), (0.05, 0.05, 0.05))
    b.add_spheres(np.array([[0.0, 0.0, 0.0], [0.0039, 0.0, 0.0]]), 0.002, m)
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=1e-5, gravity=(0, 0, 0))
    assert state.cell_particles.shape[1] == model.grid.capacity < model.grid.capacity_bound
    solver.add_monitor(rs.TrackParticle(model, state, index=0, record_every=1))
    assert state.cell_particles.shape[1] == model.grid.capacity_bound
    solver.run(steps=10)
    assert state.contact_id.numpy()[0, 0] == 1


def test_a_domain_of_any_size_fits_in_a_table_sized_by_the_particles():
    b = rs.ModelBuilder()
    m = b.add_material(rs.Material("m", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=1e3, kt=300.0, cn=0.0, ct=0.0, mu=0.5))
    b.set_domain((-50.0, -50.0, -1.0), (50.0, 50.0, 1.0))  # 10^11 cells of 4 mm: a dense grid cannot
    b.add_spheres(np.array([[0.0, 0.0, 0.0], [0.0039, 0.0, 0.0], [40.0, 40.0, 0.5]]), 0.002, m)
    model, state = b.finalize()
    assert model.grid.hashed and model.grid.cell_total == 64
    rs.Solver(model, state, dt=1e-5, gravity=(0, 0, 0)).run(steps=10)
    assert state.contact_id.numpy()[0, 0] == 1  # the touching pair is found
