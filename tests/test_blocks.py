"""The scene blocks (scenes/blocks.py) against what they promise: the lattice fill's sites, the kinetic
energy per grain against its formula, a wall moved by move_wall and replayed from the loop."""

import math

import numpy as np
import pytest

import rollsim as rs
from rollsim.scenes.blocks import (STAGE_PARAMS, frame_if_due, kinetic_energy_per_grain, lattice_fill, move_wall,
                                   replay_wall_motions, restore_run, steps_of)
from rollsim.engine.walls import mesh


def test_the_lattice_fill_keeps_every_sphere_inside_and_apart():
    rng = np.random.default_rng(3)
    x = lattice_fill((0, 0, 0), (0.02, 0.03, 0.01), 0.001, rng=rng)
    assert len(x) == 9 * 14 * 4  # floor((L - 2.04 r) / 2.1 r) + 1 sites along each side
    assert np.all(x - 0.001 >= 0) and np.all(x + 0.001 <= np.array([0.02, 0.03, 0.01]))
    d = np.linalg.norm(x[:, None] - x[None], axis=2) + np.eye(len(x))
    assert d.min() >= 2 * 0.001  # pitch 2.1 r, jitter 0.02 r each way: no overlap
    assert np.all(np.diff(x[:, 2]) >= -0.05 * 0.001)  # lowest first (up to the jitter)
    assert len(lattice_fill((0, 0, 0), (0.02, 0.03, 0.01), 0.001, count=10)) == 10
    with pytest.raises(ValueError, match="holds 504"):
        lattice_fill((0, 0, 0), (0.02, 0.03, 0.01), 0.001, count=505)


def _two_grains():
    b = rs.ModelBuilder(precision="float64")
    g = b.add_material(rs.Material("g", 2000.0))
    w = b.add_material(rs.Material("w", 2000.0))
    b.set_contact(g, g, rs.ContactParams(kn=1e4, kt=1e4, cn=0.1, ct=0.1, mu=0.5))
    b.set_contact(g, w, rs.ContactParams(kn=1e4, kt=1e4, cn=0.1, ct=0.1, mu=0.5))
    b.add_plane((0, 0, -0.1), (0, 0, 1), w, moving=True)
    b.add_sphere((0, 0, 0), 0.001, g, v=(1.0, 0, 0), omega=(0, 0, 10.0))
    b.add_sphere((0.01, 0, 0), 0.002, g, v=(0, 2.0, 0))
    model, state = b.finalize()
    return rs.Solver(model, state, dt=1e-6, gravity=(0.0, 0.0, 0.0))


def test_the_kinetic_energy_per_grain_is_the_formula():
    s = _two_grains()
    m = 2000.0 * 4 / 3 * math.pi * np.array([0.001, 0.002]) ** 3
    trans = 0.5 * m * np.array([1.0, 4.0])
    rot = 0.5 * 0.4 * m[0] * 0.001**2 * 100.0
    assert kinetic_energy_per_grain(s, rotation=False) == pytest.approx(trans.mean(), rel=1e-12)
    assert kinetic_energy_per_grain(s) == pytest.approx((trans.sum() + rot) / 2, rel=1e-12)


def test_move_wall_is_kept_in_the_loop_and_replayed():
    s = _two_grains()
    loop = {}
    move_wall(s, loop, 0, velocity=(0.0, 0.0, 0.5), window=(0.0, 0.002))
    assert loop["wall_motions"] == [[0, [0.0, 0.0, 0.5], 0.0, [0.0, 0.002]]]
    s.run(steps=3000)  # 3 ms: the plane rose 0.5 m/s x 2 ms = 1 mm, then stopped
    pts, _ = mesh(s.model.walls, s.time, 0.01, s.model.origin)
    assert pts[:, 2] == pytest.approx(-0.099, abs=1e-12)
    fresh = _two_grains()
    replay_wall_motions(fresh, loop)
    fresh.run(steps=3000)
    assert mesh(fresh.model.walls, fresh.time, 0.01, fresh.model.origin)[0][:, 2] == pytest.approx(-0.099, abs=1e-12)
    assert np.array_equal(s.state.particle_x.numpy(), fresh.state.particle_x.numpy())
    assert {p.key for p in STAGE_PARAMS} == {"time.t_end", "output.check_interval", "output.frame_interval",
                                             "output.render"}


def test_a_hand_written_loop_resumes_and_writes_its_frames_with_the_blocks():
    """``restore_run`` puts a checkpoint's arrays, step count and loop back (entries as tuples again);
    ``frame_if_due`` writes a frame every ``steps_of(interval, dt)`` steps and none with 0."""
    from rollsim.io.checkpoint import state_arrays

    assert steps_of(0.002, 1e-4) == 20 and steps_of(0.0, 1e-4) == 0 and steps_of(-1.0, 1e-4) == 0
    s = _two_grains()
    loop = {"next_frame": 0, "entries": [], "phase": "pour"}
    every = steps_of(0.002, s.dt)

    def frame(solver, entries):
        return (solver.time, f"frame_{len(entries)}.vtu")

    for _ in range(5):
        s.run(steps=every // 2)
        frame_if_due(s, loop, frame, every)
    assert [name for _, name in loop["entries"]] == ["frame_0.vtu", "frame_1.vtu", "frame_2.vtu"]
    frame_if_due(s, loop, frame, 0)
    frame_if_due(s, loop, None, every)
    assert len(loop["entries"]) == 3
    meta = {"steps_done": s.steps_done, "loop": {**loop, "entries": [list(e) for e in loop["entries"]]}, "extra": 1}
    fresh = _two_grains()
    again = {"next_frame": 0, "entries": [], "phase": "start"}
    assert restore_run(fresh, None, again) is None and again["phase"] == "start"
    got = restore_run(fresh, (state_arrays(s.state), meta), again)
    assert got["extra"] == 1 and fresh.steps_done == s.steps_done and again == loop
    assert np.array_equal(fresh.state.particle_x.numpy(), s.state.particle_x.numpy())
