"""The Hertz-Mindlin law against Hertz theory: elastic impacts on a wall and between equal spheres (contact
time and largest overlap within 1 % at the default dt), the damped impact's restitution (Tsuji's damping:
independent of the impact speed, and its known offset from the input e), gross sliding of an oblique
impact (exact impulse ratios), the time step at the largest overlap, and compile-time selection: a linear
scene compiles no Hertz code, and the reverse."""

import glob
import json
import math
import os

import numpy as np
import pytest
import warp as wp

import rollsim as rs
from rollsim.app.cli import main
from rollsim.engine.materials import hertz_contact_time

R, RHO, E, NU = 0.01, 2500.0, 1e7, 0.3
E_STAR_WALL = E / (2 * (1 - NU**2))  # two equal materials: 1/E* = 2 (1 - nu^2) / E
MASS = RHO * 4 / 3 * math.pi * R**3


def _hertz_delta_max(mstar, rstar, e_star, v):
    return (15 * mstar * v**2 / (16 * e_star * math.sqrt(rstar))) ** 0.4


def test_the_hertz_impact_preset_matches_hertz_theory(tmp_path):
    d = tmp_path / "run"
    assert main(["run", "ball-on-plate", "--case", "hertz-impact", "--set", "output.render=false", "--quiet",
                 "--out", str(d)]) == 0
    s = json.loads((d / "summary.json").read_text())
    t_c = hertz_contact_time(E_STAR_WALL, R, MASS, 1.0)
    assert abs(t_c - 2.342e-3) < 1e-6  # the value the preset's description quotes
    assert abs(s["contact_time"] - t_c) < 0.01 * t_c, (s["contact_time"], t_c)
    dm = _hertz_delta_max(MASS, R, E_STAR_WALL, 1.0)
    assert abs(s["max_overlap"] - dm) < 0.01 * dm, (s["max_overlap"], dm)
    assert abs(s["restitution"] - 1.0) < 1e-3  # elastic: the energy comes back
    assert s["rayleigh_time"] == pytest.approx(math.pi * R * math.sqrt(RHO / (E / (2 * (1 + NU)))) /
                                               (0.1631 * NU + 0.8766))


def _two_spheres(v, e=1.0, mu=0.0, angle_deg=0.0, wall=False, dt_fraction=None):
    """A sphere onto a wall or onto an equal sphere (each moving at v/2 towards the other), from just apart,
    without gravity; ``angle_deg`` from the normal (the tangential part along +x).  Returns the
    solver, the state and the time series of (t, gap, v of sphere 0, omega of sphere 0)."""
    b = rs.ModelBuilder(orientation=False)
    m = b.add_material(rs.Material("m", RHO, youngs_modulus=E, poisson_ratio=NU))
    b.set_contact(m, m, rs.HertzMindlin(restitution=e, mu=mu))
    a = math.radians(angle_deg)
    if wall:
        b.add_plane((0, 0, 0), (0, 0, 1), m)
        b.add_sphere((0, 0, R + 1e-3), R, m, v=(v * math.sin(a), 0, -v * math.cos(a)))
    else:
        b.add_sphere((0, 0, R + 5e-4), R, m, v=(0.5 * v * math.sin(a), 0, -0.5 * v * math.cos(a)))
        b.add_sphere((0, 0, -R - 5e-4), R, m, v=(-0.5 * v * math.sin(a), 0, 0.5 * v * math.cos(a)))
    model, state = b.finalize()
    solver = rs.Solver(model, state, gravity=(0, 0, 0), **({"dt_fraction": dt_fraction} if dt_fraction else {}))
    rows = []
    for _ in range(20000):
        solver.run(steps=1)
        x = state.particle_x.numpy().astype(float)
        gap = x[0, 2] - R if wall else x[0, 2] - x[1, 2] - 2 * R
        w = state.particle_omega.numpy()[0].astype(float) if state.particle_omega is not None else np.zeros(3)
        rows.append((solver.time, gap, *state.particle_v.numpy()[0].astype(float), *w))
        if len(rows) > 2 and gap > 0 and rows[-2][1] <= 0:
            break
    return solver, np.array(rows)


def _impact(ts):
    """(contact time, largest overlap) of the first contact in the series (ends interpolated)."""
    t, gap = ts[:, 0], ts[:, 1]
    inside = np.flatnonzero(gap < 0)
    a, b = inside[0], inside[-1] + 1

    def cross(k):
        return t[k - 1] + (t[k] - t[k - 1]) * gap[k - 1] / (gap[k - 1] - gap[k])

    return cross(b) - cross(a), -gap[a:b].min()


def test_an_elastic_impact_of_two_equal_spheres_matches_hertz_theory():
    _, ts = _two_spheres(1.0)
    e_star = 1 / (2 * (1 - NU**2) / E)  # 1/E* = (1 - nu^2)/E twice
    mstar, rstar = MASS / 2, R / 2
    t_c, dm = _impact(ts)
    assert abs(t_c - hertz_contact_time(e_star, rstar, mstar, 1.0)) < 0.01 * t_c
    assert abs(dm - _hertz_delta_max(mstar, rstar, e_star, 1.0)) < 0.01 * dm
    assert abs(ts[-1, 4] - 0.5) < 1e-3  # sphere 0 came down at v/2 and leaves upwards at v/2: elastic


@pytest.mark.parametrize("e", [0.3, 0.6, 0.9])
def test_the_damped_restitution_does_not_depend_on_the_impact_speed(e):
    """Tsuji's damping, c_n proportional to sqrt(S_n m*) ~ d^(1/4), makes the restitution independent of
    the impact speed (Tsuji et al. 1992), but not equal to the input e: the beta(e) of the linear
    spring-dashpot applied to Hertz's spring returns more than e at low e (0.3 -> 0.40; e -> 1 agrees)."""
    out = []
    for v in (0.3, 3.0):
        _, ts = _two_spheres(v, e=e, wall=True, dt_fraction=0.01)  # (1/100 of the limit: the rebound converged)
        out.append(ts[-1, 4] / v)
    assert abs(out[0] - out[1]) < 2e-3 * out[0], out
    assert e <= out[0] < e + 0.11 and (e < 0.85 or abs(out[0] - e) < 0.01), out


def test_gross_sliding_of_an_oblique_impact_gives_the_coulomb_impulses():
    """At a large angle the contact slides throughout, so the tangential impulse is mu times the normal
    one: Delta v_t = -mu (1 + e_n) v_n and omega = (5 / (2 R)) mu (1 + e_n) v_n for a rigid solid sphere on
    a wall (e_n the measured normal restitution; the lever arm R - d/2 lowers the spin by up to d_max/2R)."""
    v, angle, mu = 1.0, 70.0, 0.1
    _, ts = _two_spheres(v, e=0.8, mu=mu, angle_deg=angle, wall=True)
    vn, vt = v * math.cos(math.radians(angle)), v * math.sin(math.radians(angle))
    e_n = ts[-1, 4] / vn
    impulse = mu * (1 + e_n) * vn
    assert ts[-1, 2] == pytest.approx(vt - impulse, rel=1e-3)
    # the friction acts at the lever arm R - d/2 (the middle of the overlap): the spin lies between the
    # rigid sphere's 2.5 J / R and that at the largest overlap's arm
    d_max = -ts[:, 1].min()
    assert 2.5 * impulse * (R - d_max / 2) / R**2 * (1 - 1e-3) <= abs(ts[-1, 6]) <= 2.5 * impulse / R


def test_the_time_step_is_sized_at_the_largest_overlap_and_refused_above_it(capsys):
    slow, _ = _two_spheres(0.3, wall=True)
    fast, _ = _two_spheres(3.0, wall=True)
    assert fast.limit.dt < slow.limit.dt  # Hertz stiffens as it loads: a faster impact needs a smaller step
    assert fast.limit.hertz_overlap["m-m"][1] == pytest.approx(3.0)
    assert main(["run", "ball-on-plate", "--case", "hertz-impact", "--set", "time.dt=0.002", "--out", "never"]) == 2
    err = capsys.readouterr().err
    assert "stability limit" in err and "ball-plate/normal" in err and "time.force_dt" in err


def _generated_source(law, way) -> str:
    """The C++ Warp generated for the step kernels of ``law`` (from the kernel cache, once loaded)."""
    from rollsim.kernels.step import step_kernels

    text = ""
    for k in step_kernels(law, way):
        wp.load_module(k.module, device="cpu")  # (a "unique" module's name carries the hash of its kernels)
        for path in glob.glob(os.path.join(wp.config.kernel_cache_dir, f"wp_{k.module.name}_*", "*.cpp")):
            with open(path) as fh:
                text += fh.read()
    return text


def test_a_linear_scene_compiles_no_hertz_code_and_the_reverse():
    def solver(hertz):
        b = rs.ModelBuilder()
        m = b.add_material(rs.Material("m", RHO, youngs_modulus=E, poisson_ratio=NU))
        b.set_contact(m, m, rs.HertzMindlin(restitution=0.5, mu=0.3) if hertz else
                      rs.ContactParams(kn=1e4, kt=3e3, cn=1.0, mu=0.3))
        b.add_spheres(np.array([[0.0, 0.0, 0.0], [0.0199, 0.0, 0.0]]), R, m)
        model, state = b.finalize()
        return rs.Solver(model, state, gravity=(0, 0, 0), dt=1e-6, force_dt=True)

    lin, hz = solver(False), solver(True)
    assert lin.law.normal == ("linear",) and hz.law.normal == ("hertz",)
    lin_src, hz_src = _generated_source(lin.law, lin.way), _generated_source(hz.law, hz.way)
    assert lin_src and hz_src
    assert "normal_hertz" not in lin_src and "pair_mass" not in lin_src
    assert "normal_hertz" in hz_src and "normal_linear" not in hz_src
