"""The settling criterion (``rollsim/measure/settling.py``) on a known decay: a sphere dropped onto a plane bounces
with impact speeds u_k = e^k u_0 (a linear spring-dashpot with tension: restitution exactly e, contact
time pi / omega_d), so the moment from which its speed stays below v* (its kinetic energy below
m v*^2 / 2) is known in closed form, and the criterion must stop one hold window after it.  (A check
samples the energy: a fast spell shorter than the checks' spacing can pass unseen, so the checks here
are 0.2 ms apart, shorter than the 0.6 ms spells around the last bounces.)"""

import math

import pytest

import rollsim as rs
from rollsim.engine.materials import damping_from_restitution
from rollsim.measure.settling import settle
from rollsim.engine.solver import Solver

R, RHO, KN, E, G = 1e-3, 2500.0, 1e4, 0.8, 9.81
DROP = 0.02  # [m] fall before the first impact
V_STAR = 0.048  # [m/s] the threshold speed: between two rebounds (0.0538, 0.0430), 11 % from either
DT = 1e-6
CHECK = 200  # steps between checks (0.2 ms: shorter than the fast spells around the last bounces)


def dropped_sphere():
    b = rs.ModelBuilder(normal_tension=True)
    m = b.add_material(rs.Material("glass", RHO))
    mass = RHO * 4 / 3 * math.pi * R**3
    b.set_contact(m, m, rs.ContactParams(kn=KN, cn=damping_from_restitution(E, KN, mass)))
    b.add_plane((0, 0, 0), (0, 0, 1), m)
    b.add_sphere((0, 0, R + DROP), R, m)
    model, state = b.finalize()
    return Solver(model, state, dt=DT, gravity=(0, 0, -G)), mass


def calm_from() -> float:
    """The time from which the speed stays below V_STAR: the impact whose rebound, e u_k, is the first
    below V_STAR (its speed falls below V_STAR during that contact, a contact time ~1e-4 s, and never
    rises above it again).  Impacts: t_0 = u_0 / g, t_(k+1) = t_k + t_c + 2 e u_k / g."""
    mass = RHO * 4 / 3 * math.pi * R**3
    zeta = -math.log(E) / math.sqrt(math.pi**2 + math.log(E) ** 2)
    t_c = math.pi / (math.sqrt(KN / mass) * math.sqrt(1 - zeta**2))
    u = math.sqrt(2 * G * DROP)
    t = u / G
    while E * u >= V_STAR:
        t += t_c + 2 * E * u / G
        u *= E
    return t


@pytest.mark.parametrize("hold", [0.05, 0.002])
def test_settling_stops_one_hold_window_after_the_speed_stays_low(hold):
    solver, mass = dropped_sphere()
    loop = {"calm_for": 0, "ke_per": math.nan, "settled": False}
    hold_steps = int(round(hold / DT))
    ok = settle(solver, loop, lambda n: solver.run(steps=n), start=0.0, ke=0.5 * mass * V_STAR**2,
                hold_steps=hold_steps, check=CHECK, max_time=2.0)
    assert ok and loop["settled"]
    if hold > 2 * V_STAR / G:  # longer than the slow spell at a bounce's apex: rest, one window after calm_from
        checks = math.ceil(hold_steps / CHECK)  # checks in a row below the threshold
        expect = math.ceil(calm_from() / (CHECK * DT)) * CHECK * DT + (checks - 1) * CHECK * DT
        # within 2 ms: a check, and the integrator's onset (its restitution differs from e by O(omega dt))
        assert solver.time == pytest.approx(expect, abs=2e-3)
    else:  # shorter: the apex of an early bounce passes for rest (why the scenes hold for 0.05 s)
        assert solver.time < 0.5 * calm_from()


def test_settling_gives_up_after_max_time():
    solver, mass = dropped_sphere()
    loop = {"calm_for": 0, "ke_per": math.nan, "settled": False}
    assert not settle(solver, loop, lambda n: solver.run(steps=n), start=0.0, ke=0.5 * mass * V_STAR**2,
                      hold_steps=25000, check=CHECK, max_time=0.1)
    assert solver.time == pytest.approx(0.1, abs=CHECK * DT) and not loop["settled"]
