"""Captured graphs replay the launches of ``Solver.step`` unchanged: any ``GRAPH_STEPS`` (and no graph at
all) gives the same bits, list rebuilds included (``bench/graph_steps.py`` measures what each costs)."""

import numpy as np
import pytest

import rollsim.engine.builder as rm
from rollsim.engine.solver import Solver
from rollsim.scenes import speed_pack as bs

BUILDER_INIT = rm.ModelBuilder.__init__
FIELDS = ("particle_x", "particle_v", "particle_omega", "contact_id", "contact_shear", "contact_roll")


def _run(monkeypatch, graph_steps, graph=True):
    """One tile of the speed pack, thrown upwards so that it rebuilds its lists; 3 run() calls of uneven
    lengths in chunks that are no multiple of the graph's steps."""

    def init(self, *a, **kw):
        BUILDER_INIT(self, *a, **(kw | {"skin": 0.02 * bs.R}))

    monkeypatch.setattr(rm.ModelBuilder, "__init__", init)
    monkeypatch.setattr(Solver, "GRAPH_STEPS", graph_steps)
    model, state = bs.build(bs.settled_tile(), (1, 1))
    v = np.zeros((model.particle_count, 3))
    v[:, 2] = 0.5
    v[:, 0] = np.linspace(-0.2, 0.2, model.particle_count)
    state.particle_v.assign(v.astype(state.particle_v.numpy().dtype))
    s = Solver(model, state, dt=bs.DT, graph=graph)
    for steps in (37, 1, 64):
        s.run(steps=steps, chunk=23)
    assert s.rebuilds > 10  # the lists were rebuilt inside the replayed graphs
    monkeypatch.undo()
    return {f: getattr(state, f).numpy() for f in FIELDS}


def test_every_graph_length_and_no_graph_give_the_same_bits(monkeypatch):
    ref = _run(monkeypatch, 1, graph=False)
    for g in (1, 5, 25):
        got = _run(monkeypatch, g)
        for f in FIELDS:
            np.testing.assert_array_equal(got[f], ref[f], err_msg=f"GRAPH_STEPS {g}: {f}")


def test_the_default_graph_is_short():
    """Capturing costs per step what launching does, and a growing pile captures again at each widening:
    the default keeps the captured steps few (docs/bench/graph-steps.md)."""
    assert 1 <= Solver.GRAPH_STEPS <= 10
