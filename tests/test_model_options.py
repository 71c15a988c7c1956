"""ModelBuilder options that change storage, not physics: spatial order (sort) and no orientation."""

import numpy as np
import pytest

import rollsim.engine.builder as rm
from rollsim.scenes import speed_pack as bs
from rollsim.engine.model import SCRATCH_STRIDE
from rollsim.engine.solver import Solver

BUILDER_INIT = rm.ModelBuilder.__init__


def _pack(monkeypatch, **options):
    """The speed benchmark's pack (two tiles) built with these ModelBuilder options."""

    def init(self, *a, **kw):
        BUILDER_INIT(self, *a, **(kw | options))

    monkeypatch.setattr(rm.ModelBuilder, "__init__", init)
    x = bs.tiled(bs.settled_tile(), (2, 1))
    model, state = bs.build(x, (2, 1))
    return x, model, state


def test_spatial_order_is_a_permutation_with_the_same_trajectory(monkeypatch):
    x, m0, s0 = _pack(monkeypatch, sort=False)
    _, m1, s1 = _pack(monkeypatch, sort=True)
    assert m0.builder_index is None
    bi = m1.builder_index
    assert sorted(bi.tolist()) == list(range(len(x)))
    assert not np.array_equal(bi, np.arange(len(x)))  # the pack is not stored in cell order already
    np.testing.assert_array_equal(s1.particle_x.numpy(), s0.particle_x.numpy()[bi])
    for s in (s0, s1):
        Solver(m0 if s is s0 else m1, s, dt=bs.DT).run(steps=300)
    # the same contacts summed in another order: equal to rounding, not bit for bit
    assert np.abs(s1.particle_x.numpy() - s0.particle_x.numpy()[bi]).max() < 1e-12


def test_spatial_order_puts_inactive_particles_last_in_their_order():
    b = rm.ModelBuilder(sort=True)
    from rollsim.engine.materials import ContactParams, Material

    g = b.add_material(Material("g", 2500.0))
    b.set_contact(g, g, ContactParams(kn=1e4, kt=1e4, cn=0.1, ct=0.1, mu=0.5))
    b.set_domain((-1, -1, -1), (1, 1, 1))
    b.add_spheres([[0.5, 0, 0], [0.1, 0, 0]], 0.01, g)
    b.add_spheres([[0, 0, 0], [0, 0, 0.5]], 0.01, g, active=False)
    b.add_spheres([[-0.5, 0, 0]], 0.01, g)
    model, state = b.finalize()
    assert model.builder_index.tolist() == [4, 1, 0, 2, 3]
    assert state.particle_flags.numpy().tolist()[3:] == [0, 0]


def _interleaved(c, bits):
    """The Morton index by its definition, one cell at a time: bit b of axis d is bit 3 b + d."""
    return [sum(((int(v) >> b) & 1) << (3 * b + d) for b in range(bits) for d, v in enumerate(cell)) for cell in c]


@pytest.mark.parametrize("bits", [1, 2, 3, 4])
def test_curve_keys_number_every_cell_once_and_hilbert_steps_to_a_face_neighbour(bits):
    n = 1 << bits
    c = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    m = rm.morton_key(c, bits)
    assert m.tolist() == _interleaved(c, bits)
    h = rm.hilbert_key(c, bits)
    assert sorted(h.tolist()) == list(range(n**3))  # a bijection of the cube's cells onto 0 .. n^3 - 1
    walk = c[np.argsort(h)]
    assert (np.abs(np.diff(walk, axis=0)).sum(axis=1) == 1).all()  # the curve moves one face at a time
    assert walk[0].tolist() == [0, 0, 0]
    mw = c[np.argsort(m)]
    assert (np.abs(np.diff(mw, axis=0)).sum(axis=1) > 1).any() or bits == 1  # Z-order jumps: not a Hilbert walk


@pytest.mark.parametrize("curve", rm.SORT_CURVES)
def test_each_curve_sorts_a_permutation_with_the_inactive_last(curve):
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, (500, 3))
    r = np.full(500, 0.02)
    active = rng.uniform(size=500) > 0.2
    o = rm.spatial_order(x, r, active, curve)
    assert sorted(o.tolist()) == list(range(500))
    na = int(active.sum())
    assert active[o[:na]].all() and o[na:].tolist() == np.flatnonzero(~active).tolist()
    c = np.floor((x[o[:na]] - x[active].min(0)) / 0.04).astype(int)
    bits = int(c.max()).bit_length()
    key = {"zyx": lambda c: (c[:, 2] * 64 + c[:, 1]) * 64 + c[:, 0], "morton": lambda c: rm.morton_key(c, bits),
           "hilbert": lambda c: rm.hilbert_key(c, bits)}[curve](c)
    assert (np.diff(key) >= 0).all()  # stored along the curve's cells


def test_an_unknown_curve_is_refused_naming_the_choices():
    with pytest.raises(rm.ConfigError, match="zyx, morton, hilbert"):
        rm.ModelBuilder(sort="peano")
    with pytest.raises(rm.ConfigError, match="curve"):
        rm.spatial_order(np.zeros((2, 3)), np.ones(2), np.ones(2, bool), "peano")


@pytest.mark.parametrize("orientation", [False])
def test_no_orientation_changes_nothing_else(monkeypatch, orientation):
    _, m0, s0 = _pack(monkeypatch, orientation=True)
    _, m1, s1 = _pack(monkeypatch, orientation=orientation)
    assert s0.particle_q is not None and s1.particle_q is None
    assert m1.law.quaternion is False and m0.law.quaternion is True
    Solver(m0, s0, dt=bs.DT).run(steps=200)
    Solver(m1, s1, dt=bs.DT).run(steps=200)
    for f in ("particle_x", "particle_v", "particle_omega", "contact_shear", "contact_roll"):
        np.testing.assert_array_equal(getattr(s0, f).numpy(), getattr(s1, f).numpy(), err_msg=f)


@pytest.mark.parametrize("threads,two_pass", [(1, False), (2, False), (1, True)])
def test_a_step_allocates_only_the_rows_it_uses(monkeypatch, threads, two_pass):
    """The one-kernel step's owner rows need no mirror links, and a CPU launch rebuilds its rows one after
    the other: one scratch row per thread, not per particle (the two-pass step, CUDA's, keeps its mirrors).
    The trajectory is the same bits whatever the scratch (``tests/test_threads.py``); here the storage."""
    monkeypatch.setattr(Solver, "MIN_PARTICLES_PER_THREAD", 1)
    x = bs.tiled(bs.settled_tile(), (2, 1))
    model, state = bs.build(x, (2, 1))
    solver = Solver(model, state, dt=bs.DT, threads=threads, two_pass=two_pass)
    solver.run(steps=50)
    n, k = state.contact_id.shape
    rows = 1 if threads == 1 else threads * SCRATCH_STRIDE  # threads a cache line apart
    assert state.scratch_id.shape == (rows, k) and state.scratch_shear.shape == (rows, k)
    assert (state.contact_mirror is None) == (not two_pass)
    if two_pass:
        assert state.contact_mirror.shape == (n, k) and state.contact_mirror.numpy().any()
