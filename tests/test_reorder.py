"""Re-sorting the particles in storage (``rollsim/engine/reorder.py``, ``Solver(sort_every=S)``): every contact keeps
its history through a sort, seen from its new owner; a sorted run follows the unsorted one to round-off; one
thread and many, and the two-pass step, still give the same bits; a checkpoint of a sorting run restores
its model's order; the pile's output names each grain by its index as built."""

import dataclasses

import numpy as np
import pytest
import warp as wp

from rollsim.errors import ConfigError
from rollsim.engine.flags import is_fixed
from rollsim.engine.model import State
from rollsim.engine.reorder import MODEL_FIELDS, MODEL_HOST_FIELDS, PARTICLE_FIELDS, built_index, resort
from rollsim.scenes.speed_pack import DT, build, settled_tile, tiled
from rollsim.engine.solver import Solver

STATE_FIELDS = ("particle_x", "particle_v", "particle_omega", "particle_f", "particle_t", "particle_e",
                "contact_count", "particle_flags")


def shuffled_pack(tiles=(2, 1), seed=0, kick=0.05, precision="float64"):
    """The settled speed pack stored in a random order (no locality: a sort moves nearly every particle),
    each grain given a random velocity of up to ``kick`` m/s so that contacts open, close and slide, and a
    mass of its own (up to 20 % off; the pack is monodisperse) so that a model array left behind by a sort
    shows."""
    x = tiled(settled_tile(), tiles)
    rng = np.random.default_rng(seed)
    model, state = build(x[rng.permutation(len(x))], tiles, True, precision, sort=False)
    state.particle_v.assign(rng.uniform(-kick, kick, (len(x), 3)))
    f = 1.0 + 0.2 * rng.uniform(0.0, 1.0, len(x))
    model.mass_np = model.mass_np * f
    model.particle_inv_mass.assign(model.particle_inv_mass.numpy() / f)
    return model, state


def contacts(state):
    """Every listed contact keyed by the particles' indices as built, (lower, higher) for a pair of moving
    particles and (particle, wall key) for a wall, with its springs seen from the lower index (the
    owner's springs negated where the owner is the higher) and its touch flag: what must survive a sort."""
    ids = state.contact_id.numpy()
    tag = built_index(state)
    fixed = is_fixed(state.particle_flags.numpy())
    own = state.owned_entries()
    shear, roll, touch = (state.contact_shear.numpy(), state.contact_roll.numpy(), state.contact_touch.numpy())
    out = {}
    for i, k in zip(*np.nonzero(own)):
        j = int(ids[i, k])
        if j < 0 or fixed[j]:
            key, sign = (int(tag[i]), ("wall", j) if j < 0 else ("fixed", int(tag[j]))), 1.0
        else:
            a, b = int(tag[i]), int(tag[j])
            key, sign = (min(a, b), max(a, b)), (1.0 if a < b else -1.0)
        out[key] = (tuple(sign * shear[i, k]), tuple(sign * roll[i, k]), int(touch[i, k]))
    return out


def test_every_particle_long_array_is_moved_by_a_sort():
    """A new particle-long field of the state or the model must be named in ``reorder.py`` (moved with its
    particle) or be a row field or transient: otherwise a sort would leave it behind its particle."""
    from rollsim.engine.builder import ModelBuilder
    from rollsim.engine.materials import ContactParams, Material, Rolling

    b = ModelBuilder(precision="float64", sleep=(1e-3, 1e-2))
    g = b.add_material(Material("g", 2500.0))
    b.set_contact(g, g, ContactParams(kn=1e4, kt=3e3, cn=0.1, ct=0.0, mu=0.5, rolling=Rolling("epsd", mu_r=0.1)))
    b.add_spheres(np.array([[0.0041 * k, 0.0, 0.0] for k in range(7)]), 0.002, g)  # N = 7: no other array is 7 long
    model, state = b.finalize()
    Solver(model, state, dt=1e-5, sort_every=10, threads=1)
    n = model.particle_count
    for f in dataclasses.fields(State):
        a = getattr(state, f.name)
        if a is not None and a.shape and a.shape[0] == n:
            assert f.name in PARTICLE_FIELDS + State.ROW_FIELDS + State.TRANSIENT, f.name
    for f in dataclasses.fields(type(model)):
        a = getattr(model, f.name)
        if isinstance(a, (wp.array, np.ndarray)) and a.shape and a.shape[0] == n:
            # builder_index and order are indexed by the built index, not by the slot
            assert f.name in MODEL_FIELDS + MODEL_HOST_FIELDS + ("builder_index", "order"), f.name


def test_a_sort_keeps_every_contact_with_its_history_from_its_new_owner():
    model, state = shuffled_pack()
    solver = Solver(model, state, dt=DT, sort_every=0)
    solver.run(steps=150)
    before = contacts(state)
    assert sum(t for _, _, t in before.values()) > 1000  # contacts with springs in both rows' directions
    x_built = np.empty_like(state.particle_x.numpy())
    x_built[built_index(state)] = state.particle_x.numpy()
    assert resort(model, state)
    tag = built_index(state)
    assert sorted(tag.tolist()) == list(range(model.particle_count)) and not np.array_equal(tag, np.arange(len(tag)))
    assert contacts(state) == before  # history equal bit for bit, the springs negated where the owner changed
    np.testing.assert_array_equal(state.particle_x.numpy(), x_built[tag])
    # rows sorted by key again, each pair in the lower slot's row
    ids = state.contact_id.numpy()
    for i in range(len(ids)):
        row = ids[i][ids[i] != -1]
        assert np.all(np.diff(row) > 0) and np.all((row < 0) | (row > i))
    assert not resort(model, state)  # in cell order now: nothing to move


def test_a_sorted_run_follows_the_unsorted_one_to_round_off():
    runs = []
    for every in (0, 40):
        model, state = shuffled_pack()
        solver = Solver(model, state, dt=DT, sort_every=every)
        solver.run(steps=400, chunk=50)
        x = np.empty_like(state.particle_x.numpy())
        x[built_index(state)] = state.particle_x.numpy()
        runs.append((solver, x, solver.energy()))
    (s0, x0, e0), (s1, x1, e1) = runs
    assert s0.sorts == 0 and s1.sorts >= 1
    moved = np.abs(x0 - tiled(settled_tile(), (2, 1))[np.random.default_rng(0).permutation(len(x0))]).max()
    assert moved > 1e-4  # the grains moved (the kick), well beyond the agreement asked for below
    assert np.abs(x1 - x0).max() < 1e-9  # m: round-off (radius 1 mm)
    assert e1["total"] == pytest.approx(e0["total"], rel=1e-9)


def test_the_sorts_do_not_depend_on_how_the_steps_are_split_into_calls():
    """A sort happens at each multiple of sort_every (a chunk ends there), so one call of 300 steps and
    calls of 1, 37, 100, 62 and 100 steps give the same bits."""
    out = []
    for calls in ([300], [1, 37, 100, 62, 100]):
        model, state = shuffled_pack()
        solver = Solver(model, state, dt=DT, sort_every=60)
        for n in calls:
            solver.run(steps=n, chunk=45)
        assert solver.sorts == 4 and int(state.sorted_at.numpy()[0]) == 240  # steps 60, ..., 240 (300: the next call)
        out.append(state.numpy())
    for f in STATE_FIELDS + ("particle_tag",):
        np.testing.assert_array_equal(out[0][f], out[1][f], err_msg=f)


@pytest.fixture
def small_systems_on_threads(monkeypatch):
    monkeypatch.setattr(Solver, "MIN_PARTICLES_PER_THREAD", 1)


@pytest.mark.parametrize("threads,two_pass", [(2, False), (1, True)])
def test_sorting_keeps_threads_and_the_two_pass_step_bitwise(small_systems_on_threads, threads, two_pass):
    states = []
    for t, tp in ((1, False), (threads, two_pass)):
        model, state = shuffled_pack()
        solver = Solver(model, state, dt=DT, threads=t, two_pass=tp, sort_every=60)
        solver.run(steps=300, chunk=50)
        assert solver.sorts >= 1
        states.append((state.numpy(), contacts(state)))
    for f in STATE_FIELDS + ("particle_tag",):
        np.testing.assert_array_equal(states[0][0][f], states[1][0][f], err_msg=f)
    assert states[0][1] == states[1][1]


def test_a_checkpoint_of_a_sorting_run_restores_the_models_order():
    from rollsim.io.checkpoint import restore_state, state_arrays

    model, state = shuffled_pack()
    solver = Solver(model, state, dt=DT, sort_every=50)
    solver.run(steps=100, chunk=50)
    saved = state_arrays(state)
    steps = solver.steps_done
    solver.run(steps=120, chunk=50)
    ref = state.numpy()
    model2, state2 = shuffled_pack()  # as built: the model's arrays in the built order
    solver2 = Solver(model2, state2, dt=DT, sort_every=50)
    restore_state(state2, saved, model2)
    solver2.steps_done = steps
    assert np.array_equal(model2.order, built_index(state2)) and not np.array_equal(model2.order, np.arange(len(saved["state/particle_tag"])))
    solver2.run(steps=120, chunk=50)
    for f in STATE_FIELDS + ("particle_tag", "sorted_at"):
        np.testing.assert_array_equal(ref[f], state2.numpy()[f], err_msg=f)
    for name in MODEL_FIELDS:
        a, b = getattr(model, name), getattr(model2, name)
        if a is not None:
            np.testing.assert_array_equal(a.numpy(), b.numpy(), err_msg=name)
    np.testing.assert_array_equal(model.mass_np, model2.mass_np)


def test_sorting_refuses_a_particle_monitor_and_a_bad_interval():
    from rollsim.engine.monitor import TrackParticle

    model, state = shuffled_pack()
    with pytest.raises(ConfigError, match="sort_every"):
        Solver(model, state, dt=DT, sort_every=-1)
    solver = Solver(model, state, dt=DT, sort_every=10)
    with pytest.raises(ConfigError, match="sort_every"):
        solver.add_monitor(TrackParticle(model, state, index=0))
