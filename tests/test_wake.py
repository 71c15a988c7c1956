"""The wake rule (``kernels/sleep.py``): a sleeper whose support is taken away, or whose force balance
changes without a touch, must move as it would with sleep off.

Each case here failed on the rule that woke a sleeper only on a new contact, a fast neighbour or a fast
wall: a lifted column stood (7 of 8 seeds of the column below, 38.5-40.7 mm tall against 18.0-21.1 mm
with sleep off), a layer hung above a floor lowered below the sleep speed, a bed hung over a trapdoor
drawn away slowly, and a piston lowered slowly onto a sleeping stack went into its top grain."""

import numpy as np
import pytest

import rollsim as rs
from rollsim.kernels.integrate import sleep_rule
from rollsim.kernels.primitives import FLAG_ASLEEP
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp
from rollsim.engine.solver import Solver

R = 1e-3
KN = 1e4
DT = 1e-5


def asleep(state) -> np.ndarray:
    return (state.particle_flags.numpy() & FLAG_ASLEEP) != 0


def column(seed: int, sleep: bool) -> dict:
    """400 grains (r 2 mm) settled in a tube of 30 mm on the rough base, mu_r 0.4, the tube lifted at 50 mm/s:
    the lifting-cylinder case at a tenth of its size."""
    cfg = resolve(pp.PARAMS, pp.CASES, "lifting-cylinder", sets=[
        "cylinder.diameter=0.03", "pour.count=400", "pour.radius=0.012", "pour.rate=3000", "base.radius=0.04",
        "rolling.mu_r=0.4", f"seed={seed}", "output.frame_interval=0", f"sleep.speed={3e-3 if sleep else 0}"])
    return pp.simulate(cfg)[0]


@pytest.mark.parametrize("seed", [1, 2])
def test_a_lifted_sleeping_column_slumps_as_it_does_without_sleep(seed):
    """With sleep off the column slumps to 18.9 mm (sd 0.95 mm over seeds 1-8) with its toe at 32.7 mm
    (sd 0.71 mm); with sleep on it must do the same: the same seed's height within 3.5 mm (2.6 sd of the
    difference of two runs) and toe within 3 mm.  The old rule left 39.5 and 40.7 mm standing here."""
    on, off = column(seed, True), column(seed, False)
    assert off["pile_height"] < 0.6 * off["fill_top"]  # the reference slumps
    assert abs(on["pile_height"] - off["pile_height"]) <= 3.5e-3, (on["pile_height"], off["pile_height"])
    assert abs(on["footprint_radius"] - off["footprint_radius"]) <= 3e-3


def sleeping_grains(positions, *, sleep=(1e-3, 2e-3), walls=()):
    """Grains of radius R at ``positions`` among ``walls`` (builder method name, args, kwargs), the epsd
    law; sleep (speed, time)."""
    b = rs.ModelBuilder(sleep=sleep)
    m = b.add_material(rs.Material("glass", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=KN, kt=0.3 * KN, cn=0.1, ct=0.0, mu=0.5,
                                         rolling=rs.Rolling(rs.RollingModel.EPSD, mu_r=0.1)))
    for name, args, kw in walls:
        getattr(b, name)(*args, material=m, **kw)
    b.add_spheres(np.asarray(positions, float), R, m)
    return b.finalize()


def layer(n=6):
    """An n x n square layer of touching grains resting on the floor."""
    g = (np.arange(n) - (n - 1) / 2) * 2 * R
    x, y = np.meshgrid(g, g)
    return np.column_stack([x.ravel(), y.ravel(), np.full(n * n, R)])


@pytest.mark.parametrize("two_pass", [False, True])
def test_a_sleeping_layer_follows_a_floor_lowered_below_the_sleep_speed(two_pass):
    """A floor lowered at half the sleep speed: every grain wakes at once (its floor contact opens, rule
    3) and rides down on it, as without sleep, instead of hanging where it fell asleep."""
    model, state = sleeping_grains(layer(), walls=[("add_plane", ((0, 0, 0), (0, 0, 1)), {"moving": True})])
    solver = Solver(model, state, dt=DT, two_pass=two_pass)
    solver.run(steps=4000)
    assert asleep(state).all()
    z0 = state.particle_x.numpy()[:, 2].copy()
    u = 0.5e-3  # half of v_s
    solver.set_wall_motion(0, velocity=(0, 0, -u), window=(solver.time, solver.time + 0.02))
    solver.run(steps=5)  # the static overlap m g / k_n = 1e-8 m opens in 2 steps
    assert not asleep(state).any(), "the floor's contacts opened: every grain wakes"
    solver.run(steps=2000)  # the floor goes down by u * 0.02 = 10 um = 0.01 R
    drop = z0 - state.particle_x.numpy()[:, 2]
    np.testing.assert_allclose(drop, u * 0.02, rtol=0.02)  # on the floor, not hanging


def test_a_trapdoor_drawn_away_slowly_under_a_sleeping_bed_discharges():
    """A bed in a tube of radius 10 R on an annular floor round an orifice of radius 6 R (6 grain
    diameters across), closed by a flush disc (the door) that is drawn aside at 0.6 v_s: the grains
    over the orifice lose the door one by one (rule 3) and the bed drains through it, as it does with
    sleep off."""
    rng = np.random.default_rng(3)
    g = np.arange(-9 * R, 9.01 * R, 2.05 * R)
    pts = [(x + rng.uniform(-0.02, 0.02) * R, y, z) for z in np.arange(R + 1e-5, 12 * R, 2.05 * R)
           for x in g for y in g if np.hypot(x, y) < 8.9 * R]
    v_s = 0.03
    walls = [("add_disc", ((0, 0, 0), (0, 0, 1), 11 * R), {"inner_radius": 6 * R}),
             ("add_cylinder", ((0, 0, 0), (0, 0, 1), 10 * R), {"length": 40 * R}),
             ("add_disc", ((0, 0, 0), (0, 0, 1), 6 * R), {"moving": True}),
             ("add_plane", ((0, 0, -60 * R), (0, 0, 1)), {})]
    out = {}
    for sleep in (True, False):
        model, state = sleeping_grains(pts, sleep=(v_s, 2e-3) if sleep else None, walls=walls)
        solver = Solver(model, state, dt=DT)
        solver.run(t_end=0.1)  # the bed settles on the floor and the door (and sleeps)
        if sleep:
            assert asleep(state).mean() > 0.9
        solver.set_wall_motion(2, velocity=(0.6 * v_s, 0, 0), window=(solver.time, solver.time + 1.0))
        solver.run(t_end=0.6)  # the door is 10.8 R aside after 0.6 s: most of the orifice is open
        out[sleep] = int((state.particle_x.numpy()[:, 2] < -2 * R).sum())
    assert out[False] > 0.2 * len(pts)  # the reference drains
    assert out[True] >= 0.75 * out[False], out  # 184 and 214 of 348


def test_a_piston_lowered_slowly_onto_a_sleeping_stack_compresses_it():
    """Two grains stacked on the floor, asleep, and a plane (the piston) lowered onto them at 0.3 v_s: the
    force on the top grain grows while its contact holds, so rule 1 wakes it, it presses on the grain
    below, which wakes too, and the compression shares out over the three contacts as it does with sleep
    off (each overlap within 10 % of the reference's).  The old rule left the piston to go into the top
    grain alone."""
    v_s = 1e-3
    pos = [(0, 0, R), (0, 0, 3 * R)]
    over = {}
    for sleep in (True, False):
        model, state = sleeping_grains(pos, sleep=(v_s, 2e-3) if sleep else None,
                                       walls=[("add_plane", ((0, 0, 4 * R + 2e-6), (0, 0, -1)), {"moving": True}),
                                              ("add_plane", ((0, 0, 0), (0, 0, 1)), {})])
        solver = Solver(model, state, dt=DT)
        solver.run(steps=3000)
        if sleep:
            assert asleep(state).all()
        solver.set_wall_motion(0, velocity=(0, 0, -0.3 * v_s), window=(solver.time, solver.time + 0.04))
        solver.run(steps=6000)  # 12 um down: 10 um into the stack, about 4e-3 N per contact
        z = state.particle_x.numpy()[:, 2].astype(float)
        top = 4 * R + 2e-6 - 0.3 * v_s * 0.04
        over[sleep] = np.array([R - z[0], 2 * R - (z[1] - z[0]), z[1] + R - top])
    assert over[False].min() > 2e-7  # every contact carries the load
    np.testing.assert_allclose(over[True], over[False], rtol=0.1)


def test_the_rules_numbers():
    """S = sleep_time / dt, K = S / 4 (at least 1), a_w = |g| (v_s / (K dt) without gravity)."""
    model, _ = sleeping_grains(layer(2), sleep=(3e-3, 5e-3), walls=[("add_plane", ((0, 0, 0), (0, 0, 1)), {})])
    r = sleep_rule(model, 4e-5)
    assert (r.steps, r.check) == (125, 31) and r.wake_accel == pytest.approx(9.81)
    r = sleep_rule(model, 4e-5, (0.0, 0.0, 0.0))
    assert r.wake_accel == pytest.approx(3e-3 / (31 * 4e-5))
    assert sleep_rule(model, 1e-2).check == 1
