"""Several CPU threads give bitwise the one-thread result (``step_threads.pair_threads`` against ``step_one_kernel.pair_step``:
the same owner evaluates each contact from the same state, every sum in the same order), and so does the
two-pass step (CUDA's, ``two_pass=True`` on the CPU)."""

import numpy as np
import pytest

from rollsim.scenes.speed_pack import DT, build, settled_tile, tiled
from rollsim.engine.flags import is_fixed
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp
from rollsim.engine.solver import Solver

@pytest.fixture(autouse=True)
def small_systems_on_threads(monkeypatch):
    """These systems are below the size at which the solver starts using threads: use them anyway."""
    monkeypatch.setattr(Solver, "MIN_PARTICLES_PER_THREAD", 1)


FIELDS = ("particle_x", "particle_v", "particle_omega", "particle_f", "particle_t", "particle_e", "contact_count",
          "removed", "step", "rebuild")


def owned_entries(s):
    """Per row, the entries it evaluates (walls, partners of higher index, fixed partners), in order, with
    their history and touch flag: the one-kernel step keeps owner rows, the two-pass step full rows (the
    mirror entries hold no history)."""
    ids = s["contact_id"]
    live = np.cumprod(ids != -1, axis=1).astype(bool)
    own = live & ((ids < 0) | (ids > np.arange(len(ids))[:, None])
                  | is_fixed(s["particle_flags"])[np.maximum(ids, 0)])
    out = []
    for i in range(len(ids)):
        k = np.flatnonzero(own[i])
        out.append((ids[i, k].tolist(), s["contact_shear"][i, k].tobytes(), s["contact_roll"][i, k].tobytes(),
                    s["contact_touch"][i, k].tolist()))
    return out


@pytest.mark.parametrize("threads,two_pass", [(2, False), (3, False), (1, True)])
def test_threads_are_bitwise_one_thread_on_the_settled_pack(threads, two_pass):
    x = tiled(settled_tile(), (2, 1))
    states = []
    for t, tp in ((1, False), (threads, two_pass)):
        model, state = build(x, (2, 1))
        solver = Solver(model, state, dt=DT, threads=t, two_pass=tp)
        assert solver.threads == t and solver.way.owner_rows == (not tp)
        solver.run(steps=300)
        if t > 1:
            assert state.defer.numpy().any()  # particles were deferred: the threaded path was exercised
        states.append(state.numpy())
    for f in FIELDS:
        np.testing.assert_array_equal(states[0][f], states[1][f], err_msg=f)
    assert owned_entries(states[0]) == owned_entries(states[1])


@pytest.mark.parametrize("base,settle", [(0.02, 0.02), pytest.param(0.006, 0.15, marks=pytest.mark.slow)])
# the second: most fall off the base
def test_threads_are_bitwise_one_thread_while_pouring_a_pile(monkeypatch, base, settle):
    cfg = resolve(pp.PARAMS, pp.CASES, "small", sets=["pour.count=80", f"base.radius={base}",
                                                      f"settle.max_time={settle}", "output.frame_interval=0"])
    out = []
    for t in (1, 2):
        summary, _, solver = pp.simulate(cfg, threads=t)
        assert solver.threads == t
        out.append((summary, solver.state.numpy()))
    for f in FIELDS:
        np.testing.assert_array_equal(out[0][1][f], out[1][1][f], err_msg=f)
    assert owned_entries(out[0][1]) == owned_entries(out[1][1])
    np.testing.assert_equal(out[0][0]["angle_of_repose_deg"], out[1][0]["angle_of_repose_deg"])  # nan: no pile
    assert (out[1][1]["removed"][0] > 40) == (base < 0.01)  # removals counted per thread, then added
    # the summary says how many threads ran for how many steps
    assert out[0][0]["thread_steps"] == {"1": out[0][0]["steps"]} and out[1][0]["thread_steps"] == {"2": out[1][0]["steps"]}


def test_bad_thread_counts_are_refused(monkeypatch):
    from rollsim.errors import ConfigError

    model, state = build(tiled(settled_tile(), 1), 1)
    with pytest.raises(ConfigError, match="threads"):
        Solver(model, state, dt=DT, threads=0)
    with pytest.raises(ConfigError, match="threads"):
        Solver(model, state, dt=DT, threads="many")


def test_small_systems_run_on_fewer_threads(monkeypatch):
    monkeypatch.setattr(Solver, "MIN_PARTICLES_PER_THREAD", 1500)
    model, state = build(tiled(settled_tile(), (2, 2)), (2, 2))
    assert Solver(model, state, dt=DT, threads=3).threads == 2  # 4000 particles: two threads of 1500 or more
    model, state = build(tiled(settled_tile(), 1), 1)
    assert Solver(model, state, dt=DT, threads=2).threads == 1
