"""Sleeping particles (``kernels/sleep.py``): a sleeper wakes when a ball hits it and stays asleep
otherwise; a law with sleep gives the bits of one without it where nothing comes to rest; every way of
stepping gives the same bits with sleepers; a resumed run with sleepers is bitwise the uninterrupted one."""

import json

import numpy as np
import pytest

import rollsim as rs
from rollsim.io.checkpoint import state_arrays
from rollsim.kernels.primitives import FLAG_ASLEEP
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp
from rollsim.engine.solver import Solver

FIELDS = ("particle_flags", "particle_x", "particle_v", "particle_omega", "particle_f", "particle_t", "particle_e",
          "contact_count", "removed", "step", "rebuild", "contact_id", "contact_shear", "contact_roll",
          "contact_touch")

R = 1e-3
DT = 1e-5


def asleep(state) -> np.ndarray:
    return (state.particle_flags.numpy() & FLAG_ASLEEP) != 0


def three_grains_and_a_ball(sleep=(1e-3, 2e-3)):
    """Two touching grains and a lone one resting on a floor, and a ball falling onto the first grain."""
    b = rs.ModelBuilder(sleep=sleep)
    m = b.add_material(rs.Material("glass", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=1e4, kt=3e3, cn=0.1, ct=0.02, mu=0.5,
                                         rolling=rs.Rolling(rs.RollingModel.EPSD, mu_r=0.1)))
    b.add_plane((0, 0, 0), (0, 0, 1), m)
    b.add_spheres([(0, 0, R), (2 * R, 0, R), (12 * R, 0, R)], R, m)
    b.add_sphere((0.3 * R, 0, 60 * R), R, m, v=(0, 0, -0.1))
    return b.finalize()


def test_a_resting_grain_sleeps_and_a_falling_ball_wakes_it():
    model, state = three_grains_and_a_ball()
    assert model.law.sleep
    solver = Solver(model, state, dt=DT)
    solver.run(steps=6000)  # 60 ms: the grains have come to rest, the ball is still falling
    assert asleep(state).tolist() == [True, True, True, False]
    x_asleep = state.particle_x.numpy()[:3].copy()
    assert np.all(state.particle_v.numpy()[:3] == 0) and np.all(state.particle_omega.numpy()[:3] == 0)
    solver.run(steps=1000)  # still asleep: held exactly where they fell asleep
    assert asleep(state)[:3].all()
    np.testing.assert_array_equal(state.particle_x.numpy()[:3], x_asleep)
    z_ball = state.particle_x.numpy()[3, 2]
    hit_in = (z_ball - 2 * R) / 0.8  # the ball falls at 0.8 m/s or faster from here
    solver.run(steps=int(hit_in / DT) + 2000)  # past the impact
    x = state.particle_x.numpy()
    assert not asleep(state)[0], "the grain the ball hit must wake"
    assert np.linalg.norm(x[0] - x_asleep[0]) > 1e-7, "and be pushed"
    assert asleep(state)[2], "the lone grain is not touched: it sleeps on"
    np.testing.assert_array_equal(x[2], x_asleep[2])


def test_a_sleeper_holds_up_the_ball_on_it_as_a_fixed_grain_at_rest_would():
    """A ball dropped onto a grain on the floor: both come to rest and sleep, the ball on the grain at
    the static overlaps, z = 3 R - W / k_n (ball on grain) - 2 W / k_n (grain on floor), W = m g."""
    b = rs.ModelBuilder(sleep=(1e-5, 2e-3))
    m = b.add_material(rs.Material("glass", 2500.0))
    b.set_contact(m, m, rs.ContactParams(kn=1e4, kt=3e3, cn=0.1, ct=0.02, mu=0.5,
                                         rolling=rs.Rolling(rs.RollingModel.EPSD, mu_r=0.1)))
    b.add_plane((0, 0, 0), (0, 0, 1), m)
    b.add_sphere((0, 0, R), R, m)
    b.add_sphere((0, 0, 3.0 * R + 2e-4), R, m)
    model, state = b.finalize()
    solver = Solver(model, state, dt=DT)
    solver.run(steps=20000)
    assert asleep(state).all()
    w_over_k = model.mass_np[0] * 9.81 / 1e4
    z = state.particle_x.numpy()[:, 2]
    assert z[1] == pytest.approx(3 * R - 3 * w_over_k, abs=1e-9)
    solver.run(steps=5000)  # held there
    assert asleep(state).all() and state.particle_x.numpy()[1, 2] == z[1]


def pour_cfg(*sets):
    return resolve(pp.PARAMS, pp.CASES, "small", sets=["pour.count=120", "base.radius=0.02",
                                                      "output.frame_interval=0", *sets])


def test_sleep_changes_no_bit_where_nothing_comes_to_rest():
    """A pour and 0.1 s of settling with sleep.time 1 s: grains are calm for a while, none for 1 s, so
    none sleeps, and the law with sleep compiled in gives exactly the bits of the law without it."""
    out = []
    for sets in ([], ["sleep.speed=1e-3", "sleep.time=1"]):
        # unsorted: this trajectory ends with grains calm for 19 steps (the check below that calm steps
        # were counted); the sorted one (the same physics, other round-off) ends with none calm
        cfg = pour_cfg("settle.max_time=0.1", "settle.ke=1e-30", "neighbours.sort_every=0", *sets)
        summary, _, solver = pp.simulate(cfg)
        assert solver.law.sleep == bool(sets)
        out.append(solver.state)
    assert not asleep(out[1]).any() and int(out[1].particle_calm.numpy().max()) > 0
    a, b = out[0].numpy(), out[1].numpy()
    for f in FIELDS:
        np.testing.assert_array_equal(a[f], b[f], err_msg=f)


@pytest.mark.parametrize("threads,two_pass", [(2, False), (1, True)])
def test_every_way_of_stepping_gives_the_same_bits_with_sleepers(monkeypatch, threads, two_pass):
    monkeypatch.setattr(Solver, "MIN_PARTICLES_PER_THREAD", 1)
    cfg = pour_cfg("sleep.speed=5e-3", "sleep.time=0.005", "settle.max_time=0.4", "settle.ke=1e-30")
    out = []
    for t, tp in ((1, False), (threads, two_pass)):
        monkeypatch.setattr(pp, "build", _build_with(t, tp))
        summary, _, solver = pp.simulate(cfg)
        assert solver.threads == t and solver.way.owner_rows == (not tp)
        out.append((summary, solver.state))
    assert asleep(out[0][1]).sum() > 40  # the pile sleeps: the sleeper paths ran
    from test_threads import owned_entries

    a, b = out[0][1].numpy(), out[1][1].numpy()
    for f in ("particle_flags", "particle_x", "particle_v", "particle_omega", "particle_calm", "removed", "step"):
        np.testing.assert_array_equal(a[f], b[f], err_msg=f)
    assert owned_entries(a) == owned_entries(b)
    assert out[0][0]["angle_of_repose_deg"] == out[1][0]["angle_of_repose_deg"]


def _build_with(threads, two_pass):
    """``scenes.pile.setup.build`` whose solver runs on ``threads`` or the two passes."""
    from rollsim.scenes.pile import setup

    def build(cfg, _threads=1):
        solver, *rest = setup.build(cfg, 1)
        s = Solver(solver.model, solver.state, dt=solver.dt, threads=threads, two_pass=two_pass)
        return (s, *rest)

    return build


class Capture:
    """A checkpointer that keeps one checkpoint: the first due once ``after`` steps are done."""

    def __init__(self, after):
        self.after, self.saved = after, None

    def start(self, steps):
        pass

    def due(self, steps, dt):
        return self.saved is None and steps >= self.after

    def write(self, steps, arrays, info):
        self.saved = ({k: v.copy() for k, v in arrays.items()}, json.loads(json.dumps(info)))

    def report(self, wall):
        return {}


def test_a_resumed_run_with_sleepers_is_bitwise_the_uninterrupted_one():
    cfg = pour_cfg("sleep.speed=5e-3", "sleep.time=0.005", "settle.max_time=0.4", "settle.ke=1e-30")
    ref = pp.simulate_run(cfg)
    steps = ref[0]["steps"]
    cap = Capture(after=int(steps * 0.7))
    pp.simulate_run(cfg, checkpoint=cap)
    arrays, meta = cap.saved
    assert ((arrays["state/particle_flags"] & FLAG_ASLEEP) != 0).sum() > 20  # sleepers in the checkpoint
    assert "state/particle_calm" in arrays and "state/wake" in arrays
    assert_resumed_run_is_the_same(ref, pp.simulate_run(cfg, resume=(arrays, meta)))


def assert_resumed_run_is_the_same(ref, res):
    """Two ``simulate_run`` results, uninterrupted and resumed: every state array bitwise equal but the rows
    (a resumed run's list rebuild may keep entries out of contact that the other's dropped, with or without
    sleep), whose contacts and springs are compared, and the same angle."""
    a, b = state_arrays(ref[2].state), state_arrays(res[2].state)
    assert a.keys() == b.keys()
    rows = ("state/contact_id", "state/contact_shear", "state/contact_roll", "state/contact_touch",
            "state/contact_mirror")
    for k in a.keys() - set(rows):
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert touching(a) == touching(b)
    assert res[0]["angle_of_repose_deg"] == ref[0]["angle_of_repose_deg"]


def touching(s: dict) -> list:
    """Each row's entries in contact, with their springs, in row order (the row ends at its first free
    entry: what lies beyond is not read)."""
    ids = s["state/contact_id"]
    t = (s["state/contact_touch"] != 0) & np.cumprod(ids != -1, axis=1).astype(bool)
    return [(ids[i, t[i]].tolist(), s["state/contact_shear"][i, t[i]].tobytes(),
             s["state/contact_roll"][i, t[i]].tobytes()) for i in range(len(ids))]


def test_bad_sleep_settings_are_refused():
    from rollsim.errors import ConfigError

    with pytest.raises(ConfigError, match="sleep.speed"):
        rs.ModelBuilder(sleep=(0.0, 0.01))
    with pytest.raises(ConfigError, match="sleep.time"):
        rs.ModelBuilder(sleep=(1e-3, -1.0))
