"""The closed drum (``drum --case closed``): end discs that turn with the mantle, per-pair friction, and
the two views' surface estimators against synthetic beds of known slope."""

import math

import numpy as np
import pytest

import rollsim as rs
from rollsim import Solver
from rollsim.params import resolve
from rollsim.scenes import drum

G = 9.81


def carried_grain(end_spin: float):
    """A grain on an end disc (normal +y) with gravity along -y, so that only the disc holds it: 10 mm from
    the axis, started with the velocity and spin of a disc turning at Omega = 12 rad/s (its centripetal
    force Omega^2 rho = 0.3 mu g comes from the disc's friction); the disc turns at ``end_spin``.  Returns
    (the angle it turned about +y in the quarter turn after one revolution, its position, velocity and spin
    then, Omega)."""
    r, omega, rho = 1e-3, 12.0, 0.01
    b = rs.ModelBuilder()
    m = b.add_material(rs.Material("glass", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=1e5, kt=4e4, cn=0.05, ct=0.05, mu=0.5,
                                         rolling=rs.Rolling(rs.RollingModel.EPSD, mu_r=0.5)))
    b.add_disc((0, 0, 0), (0, 1, 0), 0.02, m, spin=end_spin)
    axis = np.array([0.0, 1.0, 0.0])
    x0 = np.array([0.0, r, -rho])
    b.add_sphere(x0, r, m, v=omega * np.cross(axis, x0), omega=omega * axis)
    model, state = b.finalize()
    s = Solver(model, state, dt=1e-5, gravity=(0.0, -G, 0.0))
    turn = 2 * math.pi / omega
    s.run(t_end=turn)
    x1 = state.particle_x.numpy()[0].astype(float)
    s.run(t_end=0.25 * turn)
    x = state.particle_x.numpy()[0].astype(float)
    turned = math.atan2(x1[2] * x[0] - x1[0] * x[2], x1[0] * x[0] + x1[2] * x[2])  # about +y, from x1 to x
    return turned, x, state.particle_v.numpy()[0].astype(float), state.particle_omega.numpy()[0].astype(float), omega


def test_an_end_disc_carries_a_grain_round_with_it():
    """A grain moving with a turning disc goes round with it: a quarter turn in a quarter period to 1e-3,
    with the disc's velocity Omega a x (c - p) and spin Omega a: the disc's surface motion enters the contact
    (``kernels/walls.py``), so that a grain carried without slip feels no friction but the centripetal one."""
    turned, x, v, w, omega = carried_grain(12.0)
    axis = np.array([0.0, 1.0, 0.0])
    assert turned == pytest.approx(math.pi / 2, rel=1e-3)
    rho = math.hypot(x[0], x[2])
    assert rho == pytest.approx(0.01, rel=1e-3)
    np.testing.assert_allclose(v, omega * np.cross(axis, x), atol=1e-3 * omega * rho)
    np.testing.assert_allclose(w, omega * axis, atol=1e-3 * omega)


def test_a_disc_at_rest_stops_the_grain():
    """The control: on a disc at rest the same grain is stopped by friction, so the test above sees the
    disc's motion."""
    turned, x, v, *_ = carried_grain(0.0)
    assert abs(turned) < 1e-3 and np.linalg.norm(v) < 1e-4


def closed_cfg(*sets):
    return resolve(drum.PARAMS, drum.CASES, "closed", sets=list(sets))


def test_the_closed_drum_has_two_end_discs_turning_with_the_mantle_and_their_own_pairs():
    cfg = closed_cfg("drum.end_mu=0.2", "drum.end_mu_r=0.05", "drum.mantle_mu=0.7")
    solver, _ = drum.build(cfg)
    walls = solver.model.walls
    assert len(walls) == 3
    om = drum.omega(cfg)
    assert all(w.spin == pytest.approx(om) for w in walls)
    law = solver.model.law
    mat = {m.name: k for k, m in enumerate(solver.model.materials)}
    got = {name: solver.model.contacts[(mat["grain"], mat[name])] for name in ("grain", "drum", "ends")}
    assert {k: v.mu for k, v in got.items()} == {"grain": 0.5, "drum": 0.7, "ends": 0.2}
    assert {k: v.rolling.mu_r for k, v in got.items()} == {"grain": 0.1, "drum": 0.1, "ends": 0.05}
    assert law.moving_walls and law.shaped_walls
    # a periodic drum reads none of the ends' settings
    assert "drum.end_mu" in drum.unused(resolve(drum.PARAMS, drum.CASES, "drum"))
    assert "drum.end_mu" not in drum.unused(cfg)


def bed(surface, big_r, length, r, rng, n=60000):
    """Random grain centres (overlaps allowed: only the top matters) filling the drum's cross-section
    below z = surface(x) - r, over 0 < y < length."""
    x = rng.uniform(-big_r, big_r, n)
    z = rng.uniform(-big_r, big_r, n)
    y = rng.uniform(r, length - r, n)
    keep = (np.hypot(x, z) <= big_r - r) & (z + r <= surface(x))
    return np.column_stack([x, y, z])[keep]


@pytest.mark.parametrize("angle", [30.0, 40.0, 48.0])
def test_the_wall_view_recovers_a_synthetic_beds_angle(angle):
    """A bed under a plane of known slope, as the closed case's wall view sees it (grains within 4 mm of the
    front disc, bins 1.5 d): the ``frames`` estimator over 24 beds recovers the angle within 0.5 deg, and the
    ``profile`` estimator of the same beds too."""
    cfg = closed_cfg()
    big_r, length, r = cfg["drum.radius"], cfg["drum.length"], cfg["particles.radius"]
    width = cfg["drum.bin"] * 2 * r
    rng = np.random.default_rng(7)
    b = -math.tan(math.radians(angle))  # falling to +x, as the drum turning about +y leaves it
    got, profiles = [], []
    for _ in range(24):
        x = bed(lambda u: -0.15 * big_r + b * u, big_r, length, r, rng)
        sel = drum.views(cfg, x)["wall"]
        assert 0 < sel.sum() < len(x)
        rr = np.full(sel.sum(), r)
        got.append(drum.chord_angle(x[sel], rr, big_r, width, cfg["drum.chord_fraction"])[0])
        profiles.append(drum.surface_profile(x[sel], rr, big_r, width))
    assert np.mean(got) == pytest.approx(angle, abs=0.5)
    assert drum.surface_angle(profiles)[0] == pytest.approx(angle, abs=0.5)


def test_on_an_s_shaped_surface_each_estimator_measures_the_mean_slope_of_its_window():
    """A flowing surface is S-shaped: z = a + b x + c x^3 / R^2 (steeper in the middle for c b > 0).  Its
    angle then depends on the part of the surface fitted.  Each estimator returns the least-squares slope of
    the bins' surface over its own window, within 0.5 deg (a bin's surface: the curve's highest point over
    the bin, which its highest grain top approaches in a dense bed): ``frames`` over the middle of the chord
    (the window it reports), ``profile`` over |x| < R / 2.  Both windows lie about the drum's centre, so
    that on this curve (the slope 35 deg at x = 0, 49 deg at the ends of the profile's window) they differ
    by less than 1 deg: the window alone does not double an estimator's sensitivity to mu_r."""
    cfg = closed_cfg()
    big_r, length, r = cfg["drum.radius"], cfg["drum.length"], cfg["particles.radius"]
    width = cfg["drum.bin"] * 2 * r
    a0, b0, c0 = -0.1 * big_r, -math.tan(math.radians(35.0)), -0.6

    def surface(u):
        return a0 + b0 * u + c0 * u**3 / big_r**2

    def ls_slope(edges, lo=-np.inf, hi=np.inf):  # each estimator's own bins (edges), in the window [lo, hi]
        centres = 0.5 * (edges[:-1] + edges[1:])
        centres = centres[(centres >= lo) & (centres <= hi)]
        highest = [surface(np.linspace(c - 0.5 * width, c + 0.5 * width, 201)).max() for c in centres]
        return np.polyfit(centres, highest, 1)[0]

    rng = np.random.default_rng(11)
    frames, windows, profiles = [], [], []
    for _ in range(24):
        x = bed(surface, big_r, length, r, rng)
        rr = np.full(len(x), r)
        ang, _, _, window = drum.chord_angle(x, rr, big_r, width, cfg["drum.chord_fraction"])
        frames.append(ang)
        windows.append(window)
        profiles.append(drum.surface_profile(x, rr, big_r, width))
    lo, hi = np.mean(windows, axis=0)
    want_frames = math.degrees(math.atan(abs(ls_slope(np.arange(-big_r, big_r + 1e-12, width), lo, hi))))
    want_profile = math.degrees(math.atan(abs(ls_slope(np.arange(-0.5 * big_r, 0.5 * big_r + 1e-12, width)))))
    assert np.mean(frames) == pytest.approx(want_frames, abs=0.5)
    assert drum.surface_angle(profiles)[0] == pytest.approx(want_profile, abs=0.5)
    assert abs(want_frames - want_profile) < 1.0


def test_a_closed_drum_runs_and_reports_both_views_by_both_estimators(tmp_path):
    cfg = closed_cfg("drum.radius=0.02", "drum.length=0.02", "drum.bulk_margin=0.004", "drum.fill=0.3",
                     "drum.rpm=60", "drum.start_up=0.5", "drum.revolutions=2", "drum.samples=3",
                     "output.frame_interval=0.25")
    summary = drum.run(cfg, tmp_path, "closed", progress=False)
    assert summary["view"] == "wall" and summary["estimator"] == "profile"
    assert summary["dynamic_angle_deg"] == summary["wall_profile_deg"]
    for key in ("wall_profile_deg", "wall_frames_deg", "bulk_profile_deg", "bulk_frames_deg"):
        assert 10.0 < summary[key] < 80.0, key
    assert summary["n_removed"] == 0
    for f in ("summary.json", "final.vtu", "drum.pvd", "walls.vtu", "drum.png"):
        assert (tmp_path / f).exists(), f
    import meshio

    walls = meshio.read(tmp_path / "walls.vtu")
    y = walls.points[:, 1]
    assert y.min() == pytest.approx(0.0, abs=1e-9) and y.max() == pytest.approx(0.02, abs=1e-9)


def test_a_closed_drum_too_short_for_its_bulk_view_is_refused():
    from rollsim.errors import ConfigError

    with pytest.raises(ConfigError, match="drum.length"):
        drum.check(closed_cfg("drum.length=0.01"))
    with pytest.raises(ConfigError, match="drum.view_depth"):  # no grain's centre that near the glass: no view
        drum.check(closed_cfg("drum.view_depth=0.001"))
