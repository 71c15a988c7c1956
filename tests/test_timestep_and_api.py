"""Stability limit against verification.md 1.1 / 2.6, dt refusal, and the README's custom scene."""

import math
import re
from pathlib import Path

import pytest

import rollsim as rs
from rollsim.params import resolve
from rollsim.scenes import ball_on_plate as bp
from rollsim.engine.timestep import damped_limit

KN = 10822786.69
M = 1946 * 4 / 3 * math.pi * 0.1**3


def test_single_mode_limits_match_reference():
    # verification.md 1.1
    assert damped_limit(KN, 0.0, M) == pytest.approx(1.73571e-3, rel=1e-5)
    assert damped_limit(KN, 1637.58, M) == pytest.approx(1.59098e-3, rel=1e-5)
    assert damped_limit(KN, 0.0, 2 * M / 7) == pytest.approx(0.927774e-3, rel=1e-5)
    assert damped_limit(KN, 163.758, 2 * M / 7) == pytest.approx(0.912766e-3, rel=1e-5)
    assert damped_limit(0.0, 2.0, 3.0) == 3.0  # pure damper: 2 m / c


def _solver(case, *sets):
    cfg = resolve(bp.PARAMS, bp.CASES, case, sets=list(sets))
    return bp.build(cfg)[0]


def test_ball_limit_is_the_tangential_mode():
    s = _solver("fig6")
    assert s.limit.mode == "ball-plate/tangential"
    assert s.limit.dt == pytest.approx(0.912766e-3, rel=1e-5)
    assert s.dt == pytest.approx(rs.engine.solver.DEFAULT_DT_FRACTION * s.limit.dt)
    # without tangential damping the limit is 2 sqrt(2m/(7 ks)) (verification.md 1.1)
    assert _solver("fig10").limit.modes["ball-plate/tangential"] == pytest.approx(0.927774e-3, rel=1e-5)


def test_stiff_epsd_rolling_spring_becomes_the_limit():
    # EPSD k_r = 2.25 k_n mu_r^2 R^2 with mu_r = 1 : single-DOF bound 2 sqrt(I/k_r) (verification.md 2.6)
    s = _solver("epsd", "rolling.mu_r=1.0", "rolling.eta_r=0.0")
    kr = 2.25 * KN * 0.01
    assert s.limit.modes["ball-plate/rolling"] == pytest.approx(2 * math.sqrt(0.4 * M * 0.01 / kr), rel=1e-9)
    assert s.limit.mode == "ball-plate/rolling"


def test_dt_above_limit_is_refused_unless_forced():
    with pytest.raises(rs.ConfigError, match="stability limit"):
        _solver("fig6", "time.dt=1e-3")
    assert _solver("fig6", "time.dt=1e-3", "time.force_dt=true").dt == 1e-3


def test_readme_custom_scene_runs():
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = re.search(r"## A scene of your own\n\n```python\n(.*?)```", text, re.S).group(1)
    assert 15 <= len(block.strip().splitlines()) <= 25
    ns = {}
    exec(compile(block, "README.md", "exec"), ns)
    s = ns["summary"]
    # slip phase then constant-torque rolling: v after slip 5/7 * 0.2, stops after ~7 v^2 / (10 mu_r g)
    v1 = 5 / 7 * 0.2
    assert s["stop_time"] is not None
    assert s["max_displacement"] == pytest.approx(7 * v1**2 / (10 * 0.1 * 9.81), rel=0.05)


def test_the_energy_guard_is_off_where_gravity_runs_along_a_periodic_axis():
    """A chute (gravity tilted along a periodic axis) gains energy without bound and jumps -m g.x at each
    wrap: the energy guard is off there, on where gravity is across every periodic axis (a drum's slice)."""
    import rollsim as rs

    def solver(gravity, periodic):
        b = rs.ModelBuilder(precision="float64")
        g = b.add_material(rs.Material("g", 2500.0))
        b.set_contact(g, g, rs.ContactParams(kn=1e4, kt=1e4, cn=0.1, ct=0.1, mu=0.5))
        b.set_domain((0, 0, 0), (0.04, 0.04, 0.04), periodic=periodic)
        b.add_spheres([(0.01, 0.02, 0.02), (0.03, 0.02, 0.02)], [0.002, 0.002], g)
        model, state = b.finalize()
        return rs.Solver(model, state, dt=1e-5, gravity=gravity)

    assert not solver((4.1, 0.0, -8.9), (True, True, False)).energy_guard
    assert solver((0.0, 0.0, -9.81), (True, True, False)).energy_guard
    assert solver((4.1, 0.0, -8.9), (False, False, False)).energy_guard
