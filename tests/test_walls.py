"""Walls beyond fixed planes (``kernels/walls.py``, ``rollsim/engine/walls.py``): the device geometry of each
primitive and side against the NumPy reference and closed forms; a sphere rolling in a cylinder with
the rolling pendulum's period; a sphere carried by a translating plane and by a turning drum; a sleeper
woken by a wall that starts to move; bad walls refused."""

import math

import numpy as np
import pytest

import rollsim as rs
from rollsim.errors import ConfigError
from rollsim.kernels.primitives import FLAG_ASLEEP
from rollsim.engine.solver import Solver
from rollsim.engine.walls import device_gaps, gaps, surface

G = 9.81


def glass(b, mu=0.5, **kw):
    m = b.add_material(rs.Material("glass", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=kw.get("kn", 1e5), kt=kw.get("kt", 4e4), cn=kw.get("cn", 0.05),
                                         ct=kw.get("ct", 0.02), mu=mu))
    return m


def every_wall(precision="float64"):
    """One wall of each kind and side, all moving, and particles all round them."""
    b = rs.ModelBuilder(precision=precision)
    m = glass(b)
    b.add_plane((0.0, 0.0, -0.02), (0.0, 0.3, 1.0), m, velocity=(0.01, 0.0, 0.02), spin=2.0, window=(0.1, 0.4))
    b.add_cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01, m, length=0.02, velocity=(0.0, 0.0, 0.05),
                   spin=-3.0, window=(0.05, 1.0))  # a finite tube, lifted
    b.add_cylinder((0.0, 0.0, 0.0), (1.0, 1.0, 0.0), 0.015, m, spin=5.0)  # an infinite drum, turning
    b.add_cone((0.0, 0.0, 0.005), (0.0, 0.0, 1.0), 0.002, 0.012, 0.01, m, velocity=(0.003, 0.0, 0.0),
               window=(0.0, 0.2))  # a funnel, sliding
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.02, 0.03, size=(200, 3))
    b.add_spheres(x, 5e-4, m)
    b.particle_pairs = False
    return b.finalize()


@pytest.mark.parametrize("t", [0.0, 0.07, 0.3, 2.0])
def test_the_device_geometry_is_the_numpy_reference(t):
    model, state = every_wall()
    assert model.law.shaped_walls and model.law.moving_walls
    x = state.particle_x.numpy()
    d, n, v, w = device_gaps(model, x, 5e-4, t)
    d0, n0, v0, w0 = gaps(model.walls, x, 5e-4, t)
    np.testing.assert_allclose(d, d0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(n, n0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, v0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(w, w0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(n, axis=2), 1.0, atol=1e-12)


def test_float32_geometry_agrees_to_its_precision():
    model, state = every_wall("float32")
    x = state.particle_x.numpy().astype(float)
    d, n, v, w = device_gaps(model, x, 5e-4, 0.3)
    d0, n0, v0, w0 = gaps(model.walls, x, 5e-4, 0.3)
    np.testing.assert_allclose(d, d0, atol=2e-8)
    # a normal from a centre dist from the wall carries the positions' rounding (~3e-9 m here) / dist
    dist = np.abs(5e-4 - d0)
    assert np.all(np.abs(n - n0) <= 1e-5 + 1e-8 / dist[:, :, None])


def test_closed_forms_of_each_primitive_and_side():
    """Inside and outside a cylinder, beyond its rim, on a cone's inside, on a plane: the overlap,
    normal and contact against the formulas."""
    b = rs.ModelBuilder()
    m = glass(b)
    b.add_cylinder((0, 0, 0), (0, 0, 1), 0.01, m, length=0.02)  # wall 0: z in [0, 0.02]
    b.add_cone((0, 0, 0), (0, 0, 1), 0.002, 0.012, 0.01, m)  # wall 1: 45 degrees, outlet r 2 mm at z = 0
    b.add_plane((0, 0, 0), (0, 0, 1), m)  # wall 2
    b.add_sphere((0, 0, 0.05), 1e-3, m)
    model, _ = b.finalize()
    r = 1e-3
    pts = np.array([
        [0.0095, 0.0, 0.01],     # inside the tube, 0.5 mm from it
        [0.0, -0.0104, 0.01],    # outside it, 0.4 mm away
        [0.0097, 0.0, -0.0004],  # below the rim: touches the edge
        [0.004, 0.0, 0.004],     # in the funnel at 45 degrees
        [0.3, 0.2, 0.0007],      # on the plane
    ])
    d, n, _, _ = device_gaps(model, pts, r)
    assert d[0, 0] == pytest.approx(r - 0.0005, abs=1e-15) and np.allclose(n[0, 0], [-1, 0, 0])
    assert d[1, 0] == pytest.approx(r - 0.0004, abs=1e-15) and np.allclose(n[1, 0], [0, -1, 0])
    edge = np.array([0.01, 0.0, 0.0])
    gap = np.linalg.norm(pts[2] - edge)
    assert d[2, 0] == pytest.approx(r - gap, abs=1e-15)
    np.testing.assert_allclose(n[2, 0], (pts[2] - edge) / gap, atol=1e-12)
    # the cone's surface rho = 0.002 + z: the point (0.004, 0.004) is (0.004 - 0.002 - 0.004)/sqrt(2) off it
    assert d[3, 1] == pytest.approx(r - 0.002 / math.sqrt(2), abs=1e-15)
    np.testing.assert_allclose(n[3, 1], [-1 / math.sqrt(2), 0, 1 / math.sqrt(2)], atol=1e-12)
    assert d[4, 2] == pytest.approx(r - 0.0007, abs=1e-15)
    pts_s, tri = surface(model.walls[1], 0.0, 1.0)
    rho = np.hypot(pts_s[:, 0], pts_s[:, 1])
    np.testing.assert_allclose(rho, 0.002 + pts_s[:, 2], atol=1e-15)
    assert tri.max() < len(pts_s)


def pendulum_period(radius_c, r, theta0, dt):
    b = rs.ModelBuilder()
    m = glass(b, mu=1.0, kn=2e4, kt=2e4 * 2 / 7 * 3.5, cn=0.0, ct=0.0)
    b.add_cylinder((0, 0, 0), (0, 1, 0), radius_c, m)
    ell = radius_c - r
    b.add_sphere((ell * math.sin(theta0), 0.0, -ell * math.cos(theta0)), r, m)
    model, state = b.finalize()
    s = Solver(model, state, dt=dt, gravity=(0.0, 0.0, -G))
    t_end = 3.2 * 2 * math.pi * math.sqrt(7 * ell / (5 * G))
    xs = []
    for _ in range(int(t_end / (200 * dt))):
        s.run(steps=200)
        xs.append(float(state.particle_x.numpy()[0, 0]))
    xs = np.array(xs)
    ts = (np.arange(len(xs)) + 1) * 200 * dt
    down = np.nonzero((xs[:-1] > 0) & (xs[1:] <= 0))[0]  # crossings of the bottom, moving in -x
    tc = ts[down] + (ts[down + 1] - ts[down]) * xs[down] / (xs[down] - xs[down + 1])
    return float(np.mean(np.diff(tc))), state


def test_a_sphere_rolls_in_a_cylinder_with_the_rolling_pendulum_period():
    """T = 2 pi sqrt(7 (R_c - r) / (5 g)) at small amplitude (no slip: mu = 1, theta0 = 0.05)."""
    radius_c, r = 0.05, 0.005
    period, state = pendulum_period(radius_c, r, 0.05, 2e-5)
    expected = 2 * math.pi * math.sqrt(7 * (radius_c - r) / (5 * G))
    assert period == pytest.approx(expected, rel=2e-3)
    assert abs(period - 2 * math.pi * math.sqrt((radius_c - r) / G)) > 0.1 * expected  # not a sliding bead


@pytest.mark.parametrize("mu_r", [0.0, 0.3])
def test_a_sphere_on_a_translating_plane_is_carried_at_its_speed(mu_r):
    """A sphere at rest put on a belt moving at V: friction spins it up until it rolls without slip, at
    v = 2/7 V (angular momentum about the contact point is conserved, I = 2/5 m r^2); it rolls on so
    without rolling resistance, and with it ends carried at v = V, w = 0."""
    r, speed = 1e-3, 0.05
    b = rs.ModelBuilder()
    m = b.add_material(rs.Material("glass", 2500.0))
    rolling = rs.Rolling(rs.RollingModel.EPSD, mu_r=mu_r) if mu_r else rs.Rolling(rs.RollingModel.NONE)
    b.set_contact(m, m, rs.ContactParams(kn=1e5, kt=4e4, cn=0.05, ct=0.05, mu=0.3, rolling=rolling))
    b.add_plane((0, 0, 0), (0, 0, 1), m, velocity=(speed, 0.0, 0.0))
    mass = 2500.0 * 4 / 3 * math.pi * r**3
    b.add_sphere((0, 0, r - mass * G / 1e5), r, m)
    model, state = b.finalize()
    s = Solver(model, state, dt=1e-5, gravity=(0.0, 0.0, -G))
    s.run(t_end=0.5)  # slip ends after 2/7 V / (mu g) = 5 ms
    v = state.particle_v.numpy()[0]
    w = state.particle_omega.numpy()[0]
    assert abs(v[1]) < 1e-12 and abs(v[2]) < 1e-9
    if mu_r == 0:
        assert v[0] == pytest.approx(2 / 7 * speed, rel=1e-4)
        assert -w[1] * r == pytest.approx(speed - v[0], rel=1e-4)  # rolls: the contact point moves at V
    else:
        assert abs(v[0] - speed) < 1e-6 * speed
        assert np.linalg.norm(w) < 1e-6 * speed / r


def test_a_turning_drum_carries_a_grain_round_with_it():
    """A grain moving with the wall of a drum turning at Omega (Froude number Omega^2 R / g = 3.3: above
    1, centrifuged) goes round with it, a revolution in 2 pi / Omega, with the wall's velocity and spin:
    the wall's surface velocity and spin are what its contact sees (with a wall at rest the grain would
    slide down at once)."""
    radius_c, r, omega = 0.02, 1e-3, 40.0
    b = rs.ModelBuilder()
    m = b.add_material(rs.Material("glass", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=1e5, kt=4e4, cn=0.05, ct=0.05, mu=0.5,
                                         rolling=rs.Rolling(rs.RollingModel.EPSD, mu_r=0.5)))
    # held without rolling on the wall where mu_r N > m g r / r*: N = m Omega^2 rho = 3 m g, so mu_r > 1/3
    b.add_cylinder((0, 0, 0), (0, 1, 0), radius_c, m, spin=omega)
    x0 = np.array([0.0, 0.0, -(radius_c - r)])
    axis = np.array([0.0, 1.0, 0.0])
    b.add_sphere(x0, r, m, v=omega * np.cross(axis, x0), omega=omega * axis)
    model, state = b.finalize()
    s = Solver(model, state, dt=1e-5, gravity=(0.0, 0.0, -G))
    turn = 2 * math.pi / omega
    s.run(t_end=turn)
    x1 = state.particle_x.numpy()[0].copy()
    s.run(t_end=0.25 * turn)  # a quarter more: the grain is carried up the side
    x = state.particle_x.numpy()[0]
    v = state.particle_v.numpy()[0]
    rho = math.hypot(x[0], x[2])
    assert rho == pytest.approx(radius_c - r, abs=1e-6)
    turned = math.atan2(x1[2] * x[0] - x1[0] * x[2], x1[0] * x[0] + x1[2] * x[2])  # about +y, from x1 to x
    assert turned == pytest.approx(math.pi / 2, rel=1e-3)
    np.testing.assert_allclose(v, omega * np.cross(axis, x), atol=1e-3 * omega * rho)
    np.testing.assert_allclose(state.particle_omega.numpy()[0], omega * axis, atol=1e-3 * omega)


def test_a_wall_that_starts_moving_wakes_the_sleepers_it_touches():
    r = 1e-3
    b = rs.ModelBuilder(sleep=(1e-3, 2e-3))
    m = glass(b, mu=0.5, cn=0.05, ct=0.05)
    floor = b.add_plane((0, 0, 0), (0, 0, 1), m, moving=True)
    b.add_spheres([(0, 0, r), (4 * r, 0, r)], r, m)
    model, state = b.finalize()
    assert model.law.sleep and model.law.moving_walls
    s = Solver(model, state, dt=1e-5, gravity=(0.0, 0.0, -G))
    s.run(t_end=0.05)
    assert ((state.particle_flags.numpy() & FLAG_ASLEEP) != 0).all()
    s.set_wall_motion(floor, velocity=(0.02, 0.0, 0.0), window=(s.time, math.inf))
    s.run(t_end=0.2)
    assert ((state.particle_flags.numpy() & FLAG_ASLEEP) == 0).all()
    assert np.all(state.particle_x.numpy()[:, 0] > np.array([0, 4 * r]) + 1e-3)


def test_planes_alone_compile_no_wall_option():
    b = rs.ModelBuilder()
    m = glass(b)
    b.add_plane((0, 0, 0), (0, 0, 1), m)
    b.add_sphere((0, 0, 0.01), 1e-3, m)
    model, _ = b.finalize()
    assert not model.law.shaped_walls and not model.law.moving_walls


@pytest.mark.parametrize("call, key", [
    (lambda b, m: b.add_cylinder((0, 0, 0), (0, 0, 0), 0.01, m), "wall.axis"),
    (lambda b, m: b.add_cylinder((0, 0, 0), (0, 0, 1), -0.01, m), "wall.radius"),
    (lambda b, m: b.add_cylinder((0, 0, 0), (0, 0, 1), 0.01, m, length=0.0), "wall.length"),
    (lambda b, m: b.add_cone((0, 0, 0), (0, 0, 1), 0.0, 0.0, 0.01, m), "wall.radius"),
    (lambda b, m: b.add_plane((0, 0, 0), (0, 0, 1), m, velocity=(0, float("nan"), 0)), "wall.velocity"),
    (lambda b, m: b.add_plane((0, 0, 0), (0, 0, 1), m, window=(1.0, 0.5)), "wall.window"),
    (lambda b, m: b.add_plane((0, 0, 0), (0, 0, 1), m, spin=float("inf")), "wall.spin"),
])
def test_bad_walls_are_refused_naming_the_key(call, key):
    b = rs.ModelBuilder()
    m = glass(b)
    with pytest.raises(ConfigError) as e:
        call(b, m)
    assert key in str(e.value)


def test_the_first_fault_of_a_chunk_is_the_one_reported():
    """A capacity overflow (a row too short) drops contacts, so the overlaps that follow it in the same
    chunk must not be reported as a blow-up (the solver widens the rows and runs the chunk again); and a
    blow-up is not turned into an overflow by what follows it.  Each writer writes only over 0."""
    r = 1e-3
    b = rs.ModelBuilder(contact_slots=4)
    m = glass(b, kn=10.0, kt=3.0)  # soft: nothing stops the two spheres going through each other
    b.add_spheres([(0, 0, r), (1.6 * r, 0, r)], r, m)
    model, state = b.finalize()
    s = Solver(model, state, dt=1e-6, gravity=(0.0, 0.0, 0.0), max_initial_overlap=0.5)
    x0 = state.particle_x.numpy().copy()

    def close_in(code_before):
        state.particle_x.assign(x0)
        state.particle_v.assign(np.array([[5.0, 0, 0], [-5.0, 0, 0]], dtype=x0.dtype))  # 0.6 r in 60 steps
        state.overflow.assign(np.array([code_before], dtype=np.int32))
        for _ in range(60):
            s.step()
        return int(state.overflow.numpy()[0])

    assert close_in(0) == 5  # the overlap guard trips
    assert close_in(1) == 1  # after a row overflow in the same chunk it is the overflow that is reported


def test_the_hertz_time_step_limit_counts_the_walls_surface_speed():
    """A grain at rest meets a turning drum's wall at its surface speed Omega R: the impact speed that
    sizes a Hertz pair's stiffness (``timestep.default_impact_speed``) adds it, and the limit shrinks."""
    from rollsim.engine.timestep import default_impact_speed, stability_limit

    def drum(spin):
        b = rs.ModelBuilder()
        m = b.add_material(rs.Material("glass", 2500.0, youngs_modulus=1e8, poisson_ratio=0.3))
        b.set_contact(m, m, rs.HertzMindlin(restitution=0.5, mu=0.5))
        b.add_cylinder((0, 0, 0), (0, 1, 0), 0.05, m, spin=spin)
        b.add_sphere((0, 0, -0.049), 1e-3, m)
        return b.finalize()

    still, turning = drum(0.0), drum(100.0)
    assert default_impact_speed(*turning) == pytest.approx(default_impact_speed(*still) + 100.0 * 0.05, rel=1e-12)
    assert stability_limit(turning[0], state=turning[1]).dt < stability_limit(still[0], state=still[1]).dt
