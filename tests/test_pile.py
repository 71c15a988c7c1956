"""Angle-of-repose measurement on synthetic cones; the poured-pile scene end to end."""

import json
import math
import os
import subprocess
import sys

import meshio
import numpy as np
import pytest

from rollsim.measure.repose import angle_of_repose
from rollsim.engine.flags import is_active
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp
from rollsim.scenes.pile.insertion import Pour, random_sites
from rollsim.scenes.pile.setup import build, hex_layer
from rollsim.studies.synthetic_pile import cone_pile


@pytest.mark.parametrize("angle", [15.0, 25.0, 35.0])
def test_the_angle_of_a_synthetic_sphere_pile_is_recovered_within_half_a_degree(angle):
    """2000 spheres in a random loose packing inside a cone of known angle on the rough base (the bound
    of the validation page, docs/angle-estimator.md, from 2000 spheres up)."""
    p = cone_pile(angle, 2000, seed=7)
    rep = angle_of_repose(p.x[~p.fixed], p.radius[~p.fixed], z0=p.z0)
    assert abs(rep.angle_deg - angle) < 0.5, rep.sector_angles_deg
    assert rep.height == pytest.approx(p.height, abs=2 * 0.002)
    assert rep.base_radius == pytest.approx(p.base_radius, rel=0.1)
    assert all(abs(q - angle) < 2.0 for q in rep.sector_angles_deg)
    assert abs(rep.silhouette_angle_deg - angle) < 1.0 and abs(rep.height_diameter_angle_deg - angle) < 4.0


@pytest.mark.parametrize("cut", [1.0, 0.6])
def test_a_truncated_cone_is_flagged_and_its_flat_top_measured(cut):
    """A synthetic cone of 30 deg (3000 spheres) cut flat at ``cut`` of its height: the cut one has a plateau
    of radius (1 - cut) R_b, which ``top_radius`` reads within 0.08 R_b, and is flagged; the whole cone's top
    (its rounded apex) reads under a quarter of R_b, and is not.  The flank's angle is the same in both."""
    p = cone_pile(30.0, 3000, seed=5)
    keep = ~p.fixed & (p.x[:, 2] + p.radius <= p.z0 + cut * p.height + 1e-12)
    rep = angle_of_repose(p.x[keep], p.radius[keep], z0=p.z0)
    assert abs(rep.angle_deg - 30.0) < 1.0
    assert rep.truncated_cone == (cut < 1.0)
    if cut < 1.0:
        assert rep.top_radius == pytest.approx((1 - cut) * p.base_radius, abs=0.08 * p.base_radius)
        assert rep.as_dict()["truncated_cone"] is True
    else:
        assert rep.top_radius < 0.25 * p.base_radius


def test_the_overall_angle_is_the_mean_of_the_sector_angles_by_construction():
    p = cone_pile(25.0, 500, seed=3)
    rep = angle_of_repose(p.x[~p.fixed], p.radius[~p.fixed], z0=p.z0, sectors=6)
    assert len(rep.sector_angles_deg) == 6
    assert rep.angle_deg == pytest.approx(np.mean(rep.sector_angles_deg), abs=1e-12)
    assert rep.sector_std_deg == pytest.approx(np.std(rep.sector_angles_deg, ddof=1), abs=1e-12)
    assert len(rep.silhouette_angles_deg) == 8


def test_a_synthetic_pile_has_no_overlaps_and_stays_inside_its_cone():
    p = cone_pile(30.0, 800, seed=1)
    x = p.x[~p.fixed]
    d = np.linalg.norm(x[:, None] - x[None], axis=2) + np.eye(len(x))
    assert d.min() >= 2 * 0.002 * (1 - 1e-12) and len(x) == 800
    rho = np.hypot(x[:, 0], x[:, 1])
    dist = (p.z0 + p.height - rho * math.tan(math.radians(30.0)) - x[:, 2]) * math.cos(math.radians(30.0))
    assert dist.min() >= 0.002 * (1 - 1e-9) and (x[:, 2] >= p.z0 + 0.002 - 1e-12).all()
    assert p.surface_count > 100 and np.isclose(dist, 0.002).sum() == p.surface_count


def test_a_spread_monolayer_measures_near_zero():
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-0.05, 0.05, 400), rng.uniform(-0.05, 0.05, 400), np.full(400, 0.002)])
    rep = angle_of_repose(x, np.full(400, 0.002))
    assert abs(rep.angle_deg) < 1.0 and rep.height == pytest.approx(0.004)
    # a flat fit meets the base nowhere near the particles: no base radius, not a huge number
    flat = np.column_stack([x[:, :2], np.full(400, 0.002)])
    flat[:, 0] = np.repeat(np.linspace(0.0, 0.05, 20), 20)
    assert np.isnan(angle_of_repose(flat, np.full(400, 0.002)).base_radius)


def test_hex_base_layer_is_close_packed_and_inside_the_disc():
    p = hex_layer(0.02, 0.002)
    d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p))
    assert d.min() == pytest.approx(0.004)
    assert np.all(np.hypot(p[:, 0], p[:, 1]) <= 0.018 + 1e-12)
    assert np.sum(np.abs(d - 0.004) < 1e-9, axis=1).max() == 6


@pytest.mark.parametrize("sites", ["lattice", "random"])
def test_insertion_never_overlaps(sites):
    cfg = resolve(pp.PARAMS, pp.CASES, "small", sets=["pour.count=200", "pour.rate=20000", "pour.interval=0.002",
                                                      "base.radius=0.02", f"pour.sites={sites}"])
    solver, first, n_base, radii, rng = build(cfg)
    pour = Pour(cfg, solver, first, radii, rng, 2 * cfg["particles.radius"])
    for _ in range(30):
        before = pour.inserted
        pour.insert(cfg["pour.interval"])
        st = solver.state
        act = is_active(st.particle_flags.numpy())
        new = np.arange(first + before, first + pour.inserted)
        x = st.particle_x.numpy()
        r = solver.model.radius_np
        others = np.flatnonzero(act)
        d = np.linalg.norm(x[new][:, None] - x[others][None], axis=2)
        gap = d - (r[new][:, None] + r[others][None])
        gap[new[:, None] == others[None, :]] = 1.0
        assert gap.size == 0 or gap.min() >= 0  # a new particle touches nothing, old or new
        # inside the cylinder: centres within pour.radius - r of the axis
        assert np.all(np.hypot(x[new, 0], x[new, 1]) <= cfg["pour.radius"] - r[new] + 1e-12)
        solver.run(steps=200)
    assert pour.inserted >= 150


def _clear_of_all_pairs(cand, xe, re, rmax):
    """The all-pairs reference of ``insertion.clear_of``."""
    if not len(xe):
        return cand
    d = np.linalg.norm(cand[:, None, :] - xe[None, :, :], axis=2)
    return cand[np.all(d > rmax + re[None, :] + 1e-9, axis=1)]


def _random_sites_all_pairs(rng, want, zb, rc, hc, rmax, xe, re, tries=10000):
    """The reference of ``insertion.random_sites``: every candidate tested against every site taken."""
    out, left = [], tries
    while len(out) < want and left > 0:
        n = min(left, 4 * want)
        left -= n
        rho = (rc - rmax) * np.sqrt(rng.uniform(0.0, 1.0, n))
        phi = rng.uniform(0.0, 2.0 * np.pi, n)
        cand = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(zb + rmax, zb + hc - rmax, n)])
        for c in _clear_of_all_pairs(cand, xe, re, rmax):
            if len(out) == want:
                break
            if not out or np.all(np.linalg.norm(np.asarray(out) - c, axis=1) > 2 * rmax + 1e-9):
                out.append(c)
    return np.asarray(out).reshape(-1, 3)


@pytest.mark.parametrize("seed", range(6))
def test_the_insertion_cell_lists_take_the_sites_the_all_pairs_tests_take(seed):
    """``clear_of`` and ``random_sites`` look only at the spheres in reach (cell lists): bit for bit the
    sites of the all-pairs tests, on a cylinder crowded with spheres of mixed radii (some touching sites)
    and sites packed against each other."""
    from rollsim.scenes.pile.insertion import clear_of

    rng = np.random.default_rng(seed)
    rc, hc, r = 0.03, 0.02, 0.002
    n_e = [0, 1, 40, 400, 900, 1500][seed]
    xe = np.column_stack([rng.uniform(-rc, rc, (n_e, 2)), rng.uniform(-0.005, hc + 0.005, n_e)])
    re = r * rng.uniform(0.5, 1.5, n_e)
    cand = np.column_stack([rng.uniform(-rc, rc, (3000, 2)), rng.uniform(0.0, hc, 3000)])
    if n_e:  # candidates at exactly the touching distance of a sphere, either side of it
        k = rng.integers(0, n_e, 200)
        u = rng.normal(size=(200, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        cand[:200] = xe[k] + u * (r + re[k] + 1e-9)[:, None] * (1 + rng.choice([-1e-15, 0.0, 1e-15], 200))[:, None]
    np.testing.assert_array_equal(clear_of(cand, xe, re, r), _clear_of_all_pairs(cand, xe, re, r))
    for want in (50, 600):
        a = random_sites(np.random.default_rng(seed), want, 0.0, rc, hc, r, xe, re)
        b = _random_sites_all_pairs(np.random.default_rng(seed), want, 0.0, rc, hc, r, xe, re)
        np.testing.assert_array_equal(a, b)
    assert len(a) > 100 or n_e > 400  # sites were taken (a crowded cylinder takes fewer)


def test_random_sites_fill_the_cylinder_uniformly_without_overlaps():
    """pour.sites = random: uniform over the disc's area and the height (the mean radius^2 of the sites is
    (rc - r)^2 / 2, their mean height the middle), clear of each other and of spheres already there, and no
    more than asked."""
    rng = np.random.default_rng(3)
    rc, hc, r = 0.03, 0.02, 0.002
    xe = np.array([[0.0, 0.0, 0.01]])
    sites = np.concatenate([random_sites(rng, 60, 0.0, rc, hc, r, xe, np.array([0.003])) for _ in range(40)])
    assert len(sites) == 40 * 60
    one = random_sites(np.random.default_rng(4), 60, 0.0, rc, hc, r, xe, np.array([0.003]))
    d = np.linalg.norm(one[:, None] - one[None], axis=2) + np.eye(len(one))
    assert d.min() > 2 * r and np.linalg.norm(one - xe, axis=1).min() > r + 0.003
    rho2 = (sites[:, 0] ** 2 + sites[:, 1] ** 2)
    assert rho2.max() <= (rc - r) ** 2 * (1 + 1e-12) and sites[:, 2].min() >= r and sites[:, 2].max() <= hc - r
    assert abs(rho2.mean() / ((rc - r) ** 2 / 2) - 1) < 0.03 and abs(sites[:, 2].mean() / (hc / 2) - 1) < 0.03
    full = random_sites(np.random.default_rng(5), 10_000, 0.0, rc, hc, r, xe[:0], np.zeros(0), tries=2000)
    assert 0 < len(full) < 10_000  # the tries run out before the cylinder takes them all


@pytest.mark.slow
def test_small_pile_end_to_end(tmp_path):
    out = tmp_path / "pile"
    p = subprocess.run([sys.executable, "-m", "rollsim", "run", "poured-pile", "--case", "small",
                        "--set", "pour.count=150", "--set", "base.radius=0.03", "--set", "settle.max_time=0.3",
                        "--set", "output.frame_interval=0.05", "--out", str(out)], capture_output=True, text=True,
                       timeout=600, env=os.environ | {"PYTHONWARNINGS": "ignore"})
    assert p.returncode == 0, p.stderr
    s = json.loads((out / "summary.json").read_text())
    for key in ("angle_of_repose_deg", "pile_height", "pile_base_radius", "n_inserted", "n_in_pile", "n_removed",
                "sim_time", "steps", "dt", "wall_time_s", "particle_steps_per_s", "mean_contacts_per_particle",
                "config"):
        assert key in s
    assert s["n_inserted"] == 150 and s["n_in_pile"] + s["n_removed"] == 150
    assert s["pile_height"] > 2 * 0.002 and 0 < s["angle_of_repose_deg"] < 60
    assert 0 < s["list_rebuilds"] < s["steps"]  # a pour moves its grains: the lists are rebuilt, not every step
    assert 100 < s["device_bytes_per_particle"] < 5000
    # what the memory is made of: the rows grew from the base's short ones as the pile formed
    assert s["contact_slots"] >= 4 and s["row_widenings"] >= 1 and s["cell_places"] >= 2 and s["cell_slots"] >= 64
    assert 0 < s["pour_wall_s"] < s["wall_time_s"]  # the pour, then its settling
    final = meshio.read(out / "final.vtu")
    assert set(final.point_data) >= {"radius", "velocity", "angular_velocity", "id", "contact_count"}
    assert len(final.points) == s["n_in_pile"] + s["n_base_particles"]
    pvd = (out / "pile.pvd").read_text()
    frames = sorted((out / "frames").glob("pile_*.vtu"))
    assert len(frames) >= 5 and all(f.name in pvd for f in frames)
    assert (out / "pile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # rollsim render: one frame and the final state
    p = subprocess.run([sys.executable, "-m", "rollsim", "render", str(out), "--frame", "2", "--out",
                        str(tmp_path / "f2.png")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "f2.png").stat().st_size > 10000
    p = subprocess.run([sys.executable, "-m", "rollsim", "render", str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 2 and "one with final.vtu" in p.stderr
    # rollsim angle on the final frame measures exactly what the summary says (the base: the fixed particles)
    p = subprocess.run([sys.executable, "-m", "rollsim", "angle", str(out / "final.vtu"), "--center", "0,0",
                        "--json", "--no-png"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    a = json.loads(p.stdout)
    for key in ("angle_of_repose_deg", "sector_std_deg", "height_diameter_angle_deg", "silhouette_angle_deg"):
        assert a[key] == pytest.approx(s[key], abs=1e-12), key
    assert (out / "profile.csv").read_text().startswith("sector,r,h,fitted")


def test_pile_runs_are_bitwise_deterministic():
    cfg = resolve(pp.PARAMS, pp.CASES, "small", sets=["pour.count=60", "base.radius=0.02", "settle.max_time=0.02",
                                                      "output.frame_interval=0"])
    _, _, s1 = pp.simulate(cfg)
    _, _, s2 = pp.simulate(cfg)
    a, b = s1.state.numpy(), s2.state.numpy()
    for k in ("particle_x", "particle_v", "particle_omega", "contact_shear", "contact_roll", "contact_id"):
        np.testing.assert_array_equal(a[k], b[k])


def _flat_angle(mu_r, count, max_time, half_width=0.1):
    cfg = resolve(pp.PARAMS, pp.CASES, "flat", sets=[f"rolling.mu_r={mu_r}", f"pour.count={count}",
                                                     f"settle.max_time={max_time}", "output.frame_interval=0",
                                                     f"base.radius={half_width}"])
    s, rep, _ = pp.simulate(cfg)
    return s


@pytest.mark.slow
def test_flat_floor_angle_rises_with_rolling_resistance_small():
    """A 200-sphere flat-floor pile: without rolling resistance it spreads into a monolayer; with it
    (epsd, mu = 0.5) a pile stands.  So small a pile also spreads at mu_r = 0.1 (measured: a monolayer), so
    this quick version uses 0, 0.2, 0.4; the preset's 0, 0.1, 0.3 run in the benchmark below.  The order
    of 0.2 and 0.4 is not asserted: one pile each cannot resolve it (their difference is below a single
    pile's scatter; the replicated study, docs/paper-pile-study/report.md, resolves the trend)."""
    s = [_flat_angle(m, 200, 0.3, 0.06) for m in (0.0, 0.2, 0.4)]
    a = [x["angle_of_repose_deg"] for x in s]
    assert a[0] + 5.0 < min(a[1], a[2]), a
    assert a[0] < 3.0 and s[0]["pile_height"] < 3 * 2 * 0.002  # spread: at most ~1-2 layers, low angle


@pytest.mark.benchmark
def test_flat_floor_preset_angle_rises_with_rolling_resistance():
    """The same on the full 'flat' preset (600 spheres; minutes): pytest -m benchmark."""
    s = [_flat_angle(m, 600, 1.0) for m in (0.0, 0.1, 0.3)]
    a = [x["angle_of_repose_deg"] for x in s]
    assert a[0] < a[1] < a[2], a
    assert a[0] < 3.0


def test_the_skin_changes_no_bit_of_a_pour():
    """The Verlet skin sets how often the lists are rebuilt and how long the rows are, not which pairs
    touch: a pour with the builder's skin (0.2 r) and with the scene's default (0.6 r) is bitwise the same."""
    from rollsim.params import resolve
    from rollsim.scenes import poured_pile as pp

    out = []
    for skin in ("0.2", "0.6"):
        cfg = resolve(pp.PARAMS, pp.CASES, "small", sets=["pour.count=150", "base.radius=0.02", "settle.max_time=0.05",
                                                          "output.frame_interval=0", f"neighbours.skin={skin}"])
        summary, _, solver = pp.simulate(cfg)
        out.append((summary, solver.state.numpy(), solver.rebuilds))
    for f in ("particle_x", "particle_v", "particle_omega", "particle_f", "contact_count", "particle_e", "step"):
        np.testing.assert_array_equal(out[0][1][f], out[1][1][f], err_msg=f)
    assert out[0][0]["angle_of_repose_deg"] == out[1][0]["angle_of_repose_deg"]
    assert out[1][2] < 0.6 * out[0][2]  # fewer rebuilds


def test_the_printed_line_says_a_truncated_cone():
    """``rollsim run``'s line for a pile whose top is flat says so, naming the top's radius; a cone's does not."""
    from rollsim.scenes.pile.report import report

    p = cone_pile(30.0, 1500, seed=2)
    summary = {"angle_of_repose_deg": 30.0, "sector_std_deg": 1.0, "height_diameter_angle_deg": 25.0,
               "silhouette_angle_deg": 30.0, "silhouette_std_deg": 1.0, "pile_height": 0.03,
               "pile_base_radius": p.base_radius, "n_in_pile": 1500, "n_removed": 0, "steps": 10,
               "wall_time_s": 1.0, "particle_steps_per_s": 1e6, "settled": True, "case": "lifting-cylinder"}
    assert "TRUNCATED" not in report(summary | {"top_radius": 0.004, "truncated_cone": False})
    line = report(summary | {"top_radius": 0.03, "truncated_cone": True})
    assert "a TRUNCATED cone: a flat top 30.0 mm in radius" in line
