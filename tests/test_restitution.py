"""``contact.restitution_mode`` (``rollsim/restitution.py``): the tabulated damping returns the restitution
asked for on the scaled impact it was solved from, and a DEM impact with the force clipped at zero returns
it within 0.5 % in ``exact`` mode, for the linear and the Hertz law, where ``tsuji`` returns more."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rollsim import restitution as rst
from rollsim.errors import ConfigError
from rollsim.materials import HertzMindlin, damping_from_restitution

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


def test_bad_modes_and_unreachable_restitutions_are_refused():
    with pytest.raises(ConfigError, match="contact.restitution_mode"):
        damping_from_restitution(0.5, 1e4, 1e-5, "exactly")
    with pytest.raises(ConfigError, match="contact.restitution_mode"):
        HertzMindlin(restitution=0.5, restitution_mode="nope")
    with pytest.raises(ConfigError, match="contact.restitution"):
        damping_from_restitution(0.01, 1e4, 1e-5, "exact")
    assert damping_from_restitution(1.0, 1e4, 1e-5, "exact") == 0.0
