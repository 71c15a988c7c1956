"""``contact.restitution_mode`` (``rollsim/engine/restitution.py``): the tabulated damping returns the restitution
asked for on the scaled impact it was solved from, and a DEM impact with the force clipped at zero returns
it within 0.5 % in ``exact`` mode, for the linear and the Hertz law, where ``tsuji`` returns more."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rollsim.engine import restitution as rst
from rollsim.errors import ConfigError
from rollsim.engine.materials import HertzMindlin, damping_from_restitution

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import restitution as bench  # noqa: E402


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_the_table_inverts_the_clipped_impact(law):
    es = np.array([0.06, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99])
    back = rst._clipped(law, np.array([rst.damping_for(law, e) for e in es]))
    np.testing.assert_allclose(back, es, rtol=2e-4)
    # the Tsuji damping, solved for a contact that lasts to zero overlap, returns more when clipped
    tsuji = rst.tsuji_zeta(0.5) if law == "linear" else -rst.beta(0.5)
    assert rst._clipped(law, np.array([tsuji]))[0] == pytest.approx(0.5503, abs=5e-4)


def test_the_linear_law_without_a_clip_is_tsujis():
    """Unclipped, zeta = -ln e / sqrt(pi^2 + ln^2 e) is exact: e = exp(-zeta pi / sqrt(1 - zeta^2))."""
    for e in (0.1, 0.5, 0.9):
        z = rst.tsuji_zeta(e)
        assert math.exp(-z * math.pi / math.sqrt(1 - z * z)) == pytest.approx(e, rel=1e-12)


@pytest.mark.parametrize("law", ["linear", "hertz"])
@pytest.mark.parametrize("e", [0.2, 0.5, 0.9])
def test_a_clipped_dem_impact_returns_e_in_exact_mode(law, e):
    got = bench.impact(law, "exact", e)
    assert got == pytest.approx(e, rel=5e-3)
    assert bench.impact(law, "tsuji", e) > got  # what the exact mode corrects


@pytest.mark.parametrize("law", ["linear", "hertz"])
@pytest.mark.parametrize("wall", [True, False], ids=["wall", "sphere"])
@pytest.mark.parametrize("e", [pytest.param(0.05, marks=pytest.mark.slow), 0.2, 0.7,
                               pytest.param(0.99, marks=pytest.mark.slow)])  # the ends: in the full suite
def test_exact_is_exact_at_the_solver_s_default_step(law, wall, e):
    """At the default step (1/20 of the limit) the damping inverts rollsim's own discrete step: the mean over
    impacts beginning anywhere in a step returns e within 0.1 % (the continuous solution missed by up to
    0.98 %), against a wall and a sphere, for both laws."""
    mean, lo, hi = bench.at_default_step(law, e, wall)
    assert mean == pytest.approx(e, rel=1e-3)
    assert lo < e < hi  # one impact scatters about it (where in a step it begins)


def test_the_discrete_table_is_the_integrator_s_map():
    """The scaled discrete impact (``_discrete``: the mean over 32 places in a step where the contact begins)
    is the solver's own: 32 DEM impacts beginning at those places give the same mean to 1e-6."""
    import rollsim as rs

    e, r, v = 0.3, 3e-3, 0.5
    mass = bench.RHO * 4 / 3 * math.pi * r**3
    state, solver = None, None
    vals = [bench.impact("linear", "tsuji", e, radius=r, speed=v, dt_fraction=rs.engine.solver.DEFAULT_DT_FRACTION,
                         phase=(k + 0.5) / rst.PHASES) for k in range(rst.PHASES)]
    b = rs.ModelBuilder()
    m = b.add_material(rs.Material("glass", bench.RHO))
    b.set_contact(m, m, rs.ContactParams(kn=bench.KN, kt=2 / 7 * bench.KN, cn=damping_from_restitution(e, bench.KN, mass)))
    b.add_plane((0, 0, 0), (0, 0, 1), m)
    b.add_sphere((0, 0, r + 1e-6), r, m, v=(0, 0, -v))
    model, state = b.finalize()
    dt = rs.Solver(model, state, dt_fraction=rs.engine.solver.DEFAULT_DT_FRACTION, gravity=(0, 0, 0), impact_speed=v).dt
    h = math.sqrt(bench.KN / mass) * dt
    scaled = rst._discrete("linear", np.array([rst.tsuji_zeta(e)]), h)[0]
    assert np.mean(vals) == pytest.approx(scaled, rel=1e-6, abs=1e-7)
