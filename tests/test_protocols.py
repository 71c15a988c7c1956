"""The laboratory protocols built on the moving walls: the lifting cylinder (a tube filled, settled and
lifted: ``poured-pile --case lifting-cylinder``) and the rotating drum (``drum``)."""

import math
import subprocess
import sys

import numpy as np
import pytest

from rollsim.flags import is_moving
from rollsim.io.checkpoint import state_arrays
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp

from test_sleep import Capture, touching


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
    res = pp.simulate_run(cfg, resume=(arrays, meta))
    a, b = state_arrays(ref[2].state), state_arrays(res[2].state)
    rows = ("state/contact_id", "state/contact_shear", "state/contact_roll", "state/contact_touch",
            "state/contact_mirror")
    for k in a.keys() - set(rows):
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert touching(a) == touching(b)
    assert res[0]["angle_of_repose_deg"] == ref[0]["angle_of_repose_deg"]


@pytest.mark.parametrize("sets, key", [
    (["cylinder.height=0.02"], "cylinder.height"),
    (["pour.radius=0.039"], "pour.radius"),
    (["base.radius=0.03"], "base.radius"),
    (["cylinder.speed=0"], "cylinder.speed"),
])
def test_bad_lifting_cylinders_are_refused_in_one_line(tmp_path, sets, key):
    cmd = [sys.executable, "-m", "rollsim", "run", "poured-pile", "--case", "lifting-cylinder",
           "--out", str(tmp_path / "o")]
    for s in sets:
        cmd += ["--set", s]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rollsim: error:") and key in lines[0], p.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
