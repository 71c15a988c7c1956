"""The laboratory protocols built on the moving walls: the lifting cylinder (a tube filled, settled and
lifted: ``poured-pile --case lifting-cylinder``) and the rotating drum (``drum``)."""

import math
import subprocess
import sys

import numpy as np
import pytest

from rollsim.engine.flags import is_moving
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp

from test_sleep import Capture, assert_resumed_run_is_the_same


def tube_cfg(*sets):
    """A small lifting cylinder: 300 grains in a tube of 30 mm (7.5 grain diameters)."""
    return resolve(pp.PARAMS, pp.CASES, "lifting-cylinder",
                   sets=["pour.count=300", "base.radius=0.04", "cylinder.diameter=0.03", "pour.radius=0.012",
                         "output.frame_interval=0", *sets])


def test_the_lifting_cylinder_fills_the_tube_lifts_it_and_leaves_a_cone():
    cfg = tube_cfg()
    summary, rep, solver = pp.simulate(cfg)
    r = cfg["particles.radius"]
    inner = cfg["cylinder.diameter"] / 2
    assert summary["fill_settled"] and summary["settled"]
    # the fill stood in the tube as a column: its height from the grains' volume at a packing of 0.5-0.65
    # (about a grain of it lower at the wall), above the base layer (2 r)
    volume = 300 * 4 / 3 * math.pi * r**3
    column = [volume / (phi * math.pi * inner**2) for phi in (0.65, 0.5)]
    assert column[0] < summary["fill_top"] - 2 * r < column[1] + 2 * r
    # lifted until its rim cleared the top by 2 r_max, at cylinder.speed
    assert summary["lift_time"] == pytest.approx((summary["fill_top"] + 2 * r) / cfg["cylinder.speed"], rel=1e-12)
    tube = solver.model.walls[-1]
    assert tube.point_at(solver.time)[2] == pytest.approx(summary["fill_top"] + 2 * r, rel=1e-12)
    # the material slumped out of the tube into a cone wider than it, lower than the column
    x = solver.state.particle_x.numpy().astype(float)
    mov = is_moving(solver.state.particle_flags.numpy())
    assert np.hypot(x[mov, 0], x[mov, 1]).max() > inner + 2 * r
    assert summary["pile_height"] < summary["fill_top"]
    assert 10.0 < summary["angle_of_repose_deg"] < 45.0


def test_a_run_resumed_during_the_lift_is_bitwise_the_uninterrupted_one():
    cfg = tube_cfg("settle.max_time=0.3")
    ref = pp.simulate_run(cfg)
    lift_mid = ref[0]["lift_start"] + 0.5 * ref[0]["lift_time"]
    cap = Capture(after=int(lift_mid / ref[0]["dt"]))
    pp.simulate_run(cfg, checkpoint=cap)
    arrays, meta = cap.saved
    assert meta["loop"]["phase"] == "lift"
    assert_resumed_run_is_the_same(ref, pp.simulate_run(cfg, resume=(arrays, meta)))


def test_the_drum_surface_estimator_recovers_a_known_slope():
    """A bed of grains filling the drum below a plane of slope 30 degrees (random grain centres at least
    r below it): the angle of the mean surface is 30 to 0.5 degrees."""
    from rollsim.scenes import drum

    rng = np.random.default_rng(5)
    big_r, r = 0.04, 0.002
    slope = math.tan(math.radians(30.0))
    profiles = []
    for _ in range(6):  # six snapshots, each a dense random bed
        x = rng.uniform(-big_r, big_r, size=(40000, 3))
        keep = (np.hypot(x[:, 0], x[:, 2]) < big_r - r) & (x[:, 2] + r <= 0.005 - slope * x[:, 0])
        profiles.append(drum.surface_profile(x[keep], np.full(keep.sum(), r), big_r, 2 * r))
    angle, b = drum.surface_angle(profiles)
    assert angle == pytest.approx(30.0, abs=0.5) and b < 0


def small_drum(*sets):
    from rollsim.scenes import drum

    return drum, resolve(drum.PARAMS, drum.CASES, "drum",
                         sets=["drum.radius=0.02", "drum.length=0.0135", "drum.fill=0.3", "drum.rpm=60",
                               "drum.start_up=0.5", "drum.revolutions=2", "drum.samples=3",
                               "output.frame_interval=0", *sets])


def test_a_small_drum_turns_its_fill_into_a_sloped_surface(tmp_path):
    drum, cfg = small_drum("output.frame_interval=0.25")
    summary = drum.run(cfg, tmp_path, "drum", progress=False)
    assert summary["n_particles"] == drum.grains(cfg) and summary["n_removed"] == 0
    assert summary["froude"] == pytest.approx((60 * 2 * math.pi / 60) ** 2 * 0.02 / 9.81)
    assert summary["sim_time"] == pytest.approx(2.5, abs=2 * summary["dt"])
    assert len(summary["revolution_angles_deg"]) == 2
    assert 10.0 < summary["dynamic_angle_deg"] < 70.0
    for f in ("summary.json", "final.vtu", "drum.pvd", "walls.pvd", "walls.vtu", "drum.png"):
        assert (tmp_path / f).exists(), f
    import meshio

    wall = meshio.read(tmp_path / "walls.vtu")
    rho = np.hypot(wall.points[:, 0], wall.points[:, 2])
    np.testing.assert_allclose(rho, 0.02, rtol=1e-12)


def funnel_cfg(*sets):
    """A small fixed funnel: outlet 24 mm (6 grain diameters) 16 mm above a rough base of 50 mm."""
    return resolve(pp.PARAMS, pp.CASES, "funnel",
                   sets=["pour.count=800", "base.radius=0.05", "funnel.outlet=0.024", "funnel.height=0.016",
                         "funnel.length=0.04", "pour.radius=0.015", "pour.z=0.04", "pour.rate=1500",
                         "output.frame_interval=0", *sets])


def test_the_funnel_feeds_a_cone_until_it_reaches_the_outlet():
    cfg = funnel_cfg()
    summary, rep, solver = pp.simulate(cfg)
    r = cfg["particles.radius"]
    assert summary["feed_stopped"] and summary["n_inserted"] < cfg["pour.count"] and summary["settled"]
    # the apex stands at the outlet: the pile's height above the base's top within a grain of funnel.height
    assert abs(summary["pile_height"] - 2 * r - cfg["funnel.height"]) < 2 * r
    assert summary["n_in_pile"] + summary["n_in_funnel"] + summary["n_removed"] == summary["n_inserted"]
    assert summary["n_in_funnel"] < 0.1 * summary["n_inserted"]
    assert 10.0 < summary["angle_of_repose_deg"] < 45.0
    # the cone is a wall the grains met: it is in the law
    assert solver.law.shaped_walls and not solver.law.moving_walls


@pytest.mark.slow
@pytest.mark.parametrize("threads,two_pass", [(2, False), (1, True)])
def test_every_way_of_stepping_gives_the_same_lifting_cylinder(monkeypatch, threads, two_pass):
    """Sleepers, a static tube and then a translating one (listed in every row, waking the sleepers it
    touches): two threads and the two-pass step (CUDA's) give one thread's bits."""
    from rollsim.engine.solver import Solver

    from test_sleep import _build_with

    monkeypatch.setattr(Solver, "MIN_PARTICLES_PER_THREAD", 1)
    cfg = tube_cfg("settle.max_time=0.2")
    out = []
    for t, tp in ((1, False), (threads, two_pass)):
        monkeypatch.setattr(pp, "build", _build_with(t, tp))
        summary, _, solver = pp.simulate(cfg)
        assert solver.threads == t and solver.way.owner_rows == (not tp)
        out.append((summary, solver.state.numpy()))
    a, b = out[0][1], out[1][1]
    for f in ("particle_flags", "particle_x", "particle_v", "particle_omega", "removed", "step"):
        np.testing.assert_array_equal(a[f], b[f], err_msg=f)
    assert out[0][0]["angle_of_repose_deg"] == out[1][0]["angle_of_repose_deg"]


@pytest.mark.parametrize("scene, case, sets, key", [
    ("poured-pile", "lifting-cylinder", ["cylinder.height=0.02"], "cylinder.height"),
    ("poured-pile", "lifting-cylinder", ["pour.radius=0.039"], "pour.radius"),
    ("poured-pile", "lifting-cylinder", ["base.radius=0.03"], "base.radius"),
    ("poured-pile", "lifting-cylinder", ["cylinder.speed=0"], "cylinder.speed"),
    ("poured-pile", "funnel", ["pour.follow=true"], "pour.follow"),
    ("poured-pile", "funnel", ["pour.radius=0.05"], "pour.radius"),
    ("poured-pile", "funnel", ["pour.z=0.01"], "pour.z"),
    ("poured-pile", "funnel", ["funnel.outlet=0.004"], "funnel.outlet"),
    ("drum", "drum", ["drum.radius=0.01"], "drum.radius"),
    ("drum", "drum", ["drum.fill=0.9"], "drum.fill"),
    ("drum", "drum", ["drum.rpm=0"], "drum.rpm"),
    ("drum", "drum", ["drum.revolutions=1"], "drum.revolutions"),
])
def test_bad_protocols_are_refused_in_one_line(tmp_path, scene, case, sets, key):
    cmd = [sys.executable, "-m", "rollsim", "run", scene, "--case", case, "--out", str(tmp_path / "o")]
    for s in sets:
        cmd += ["--set", s]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rollsim: error:") and key in lines[0], p.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
