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
