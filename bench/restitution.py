"""The restitution a normal impact returns against the one asked for, for both ways of setting the damping
(``contact.restitution_mode``: ``tsuji``, ``exact``) and both normal laws, with the force clipped at zero.

    python bench/restitution.py [--doc docs/restitution.md]

Each impact: a glass sphere (r = 2 mm or 3 mm, 2500 kg/m^3) hits a fixed plane (or a free sphere like it)
head on, no gravity, the linear law (k_n = 1e4 N/m, the pile's; k_t = 2/7 k_n) or Hertz (E = 1e7 Pa, nu =
0.3); the measured restitution is the normal speed after the contact over the one before it.  Table 1: at
1 m/s and dt = 0.003 of the stability limit, tsuji against exact.  Table 2: ``exact`` at 0.5 m/s and the
solver's default step (1/20 of the limit), against a wall and against a sphere: the mean over 16 impacts
whose contacts begin at evenly spread places in a step, and the range of the 16 (``tests/test_restitution.py``
checks cells of both).
"""

from __future__ import annotations

import argparse
import math
import sys

import rollsim as rs
from rollsim.engine.materials import damping_from_restitution

R, RHO, KN, E, NU, V = 2e-3, 2500.0, 1e4, 1e7, 0.3, 1.0
DT_FRACTION = 0.003  # of the stability limit: the contact's end is found to a step, an O(dt) error (0.7 % at 0.01)
INPUTS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)
PHASES = 16  # impacts per cell of table 2, their contacts beginning at (k + 1/2) / 16 of a step


def impact(law: str, mode: str, e: float, *, radius: float = R, speed: float = V, dt_fraction: float = DT_FRACTION,
           wall: bool = True, phase: float | None = None, design_speed: float | None = None) -> float:
    """The restitution one impact returns (see the module docstring); ``phase``: where in a step the contact
    begins (a fraction of the step the sphere then travels), None: a gap of 1e-6 m; ``design_speed``: the
    impact speed the solver sets its step and a Hertz pair's exact damping for (default ``speed``)."""
    def build(gap):
        b = rs.ModelBuilder()
        m = b.add_material(rs.Material("glass", RHO, youngs_modulus=E, poisson_ratio=NU))
        mass = RHO * 4 / 3 * math.pi * radius**3
        mstar = mass if wall else mass / 2
        if law == "linear":
            b.set_contact(m, m, rs.ContactParams(kn=KN, kt=2 / 7 * KN, cn=damping_from_restitution(e, KN, mstar, mode),
                                                 restitution=rs.Restitution(e, mode, mstar)))
        else:
            b.set_contact(m, m, rs.HertzMindlin(restitution=e, restitution_mode=mode))
        if wall:
            b.add_plane((0, 0, 0), (0, 0, 1), m)
        else:
            b.add_sphere((0, 0, -radius), radius, m)
        b.add_sphere((0, 0, radius + gap), radius, m, v=(0, 0, -speed))
        model, state = b.finalize()
        return state, rs.Solver(model, state, dt_fraction=dt_fraction, gravity=(0, 0, 0),
                                impact_speed=design_speed or speed)

    gap = 1e-6
    state, solver = build(gap)
    if phase is not None:  # the same step, the contact beginning where asked in it
        gap = speed * solver.dt * phase
        state, solver = build(gap)
    while True:
        solver.run(steps=20)
        x, v = state.particle_x.numpy(), state.particle_v.numpy()
        sep = x[-1, 2] - (0.0 if wall else x[0, 2])
        rel = v[-1, 2] - (0.0 if wall else v[0, 2])
        if sep > (radius if wall else 2 * radius) + gap and rel > 0:
            return float(rel) / speed
        if solver.time > 1.0:
            raise RuntimeError("the sphere did not leave")


def at_default_step(law: str, e: float, wall: bool, speed: float = 0.5) -> tuple[float, float, float]:
    """(mean, min, max) of ``PHASES`` exact impacts at ``speed``, r = 3 mm, the solver's default step for an impact
    at 0.5 m/s (the speed a Hertz pair's damping is set for)."""
    vals = [impact(law, "exact", e, radius=3e-3, speed=speed, dt_fraction=rs.engine.solver.DEFAULT_DT_FRACTION, wall=wall,
                   phase=(k + 0.5) / PHASES, design_speed=0.5) for k in range(PHASES)]
    return sum(vals) / len(vals), min(vals), max(vals)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--doc")
    a = ap.parse_args(argv)
    rows, worst = [], 0.0
    for e in INPUTS:
        cells = []
        for law in ("linear", "hertz"):
            for mode in ("tsuji", "exact"):
                got = impact(law, mode, e)
                cells.append(f"{got:.4f} ({100 * (got / e - 1):+.2f} %)")
                if mode == "exact":
                    worst = max(worst, abs(got / e - 1))
        rows.append(f"| {e:g} | " + " | ".join(cells) + " |")
        print(rows[-1], flush=True)
    rows2, worst2, spread = [], 0.0, {}
    for e in INPUTS:
        cells = []
        for law in ("linear", "hertz"):
            for wall in (True, False):
                m, lo, hi = at_default_step(law, e, wall)
                worst2 = max(worst2, abs(m / e - 1))
                spread[law] = max(spread.get(law, 0.0), (hi - lo) / (2 * e))
                cells.append(f"{m:.5f} ({100 * (m / e - 1):+.3f} %), {lo:.4f} - {hi:.4f}")
        rows2.append(f"| {e:g} | " + " | ".join(cells) + " |")
        print(rows2[-1], flush=True)
    off = {(e, v): at_default_step("hertz", e, True, v)[0] for e in (0.2, 0.7) for v in (0.25, 1.0)}
    worst_off = max(abs(m / e - 1) for (e, _), m in off.items())
    cmd = "python bench/restitution.py " + " ".join(sys.argv[1:] if argv is None else argv)
    md = [f"# Restitution asked for against returned (`{cmd.strip()}`)", "",
          "## At a small step, tsuji against exact", "",
          "A sphere (r = 2 mm, 2500 kg/m^3) hits a plane head on at 1 m/s, no gravity, the normal force clipped at "
          f"zero (rollsim's default, LIGGGHTS' `limitForce on`), dt = {DT_FRACTION:g} of the stability limit; the restitution "
          "returned is the normal speed after the contact over the one before. `tsuji`: the usual damping for e "
          "(the linear law's zeta = -ln e / sqrt(pi^2 + ln^2 e), the Hertz law's Tsuji beta), derived for a contact "
          "that lasts to zero overlap, so a clipped one returns more; `exact`: the damping whose clipped impact "
          "under rollsim's own step at the run's dt returns e (rollsim/engine/restitution.py: the integrator's discrete "
          "map, in the contact's own units, tabulated and inverted when the solver has its step).", "",
          "| e asked | linear, tsuji | linear, exact | Hertz, tsuji | Hertz, exact |", "|---|---|---|---|---|", *rows, "",
          f"The largest deviation of `exact` from the input: {100 * worst:.2f} %.", "",
          "## exact at the solver's default step", "",
          f"The sphere of r = 3 mm at 0.5 m/s against a plane and against a free sphere like it, dt = "
          f"{rs.engine.solver.DEFAULT_DT_FRACTION:g} of the stability limit (the solver's default): each cell the mean "
          f"over {PHASES} impacts whose contacts begin at (k + 1/2) / {PHASES} of a step, and their range.", "",
          "| e asked | linear, wall | linear, sphere | Hertz, wall | Hertz, sphere |", "|---|---|---|---|---|", *rows2, "",
          f"The largest deviation of a mean from the input: {100 * worst2:.3f} %.  One impact scatters about its "
          f"mean by up to {100 * spread['linear']:.1f} % (linear) and {100 * spread['hertz']:.1f} % (Hertz) of e: "
          "where in a step the contact begins decides the first step's impulse, and the linear dashpot's force "
          "jumps to c_n v at contact, while Hertz's damping, as d^(1/4), starts from zero.  No step-size-blind "
          "damping removes that; the mean over impacts, which a pile's thousands of contacts see, is what `exact` "
          "makes exact.  For Hertz the step in the contact's units depends on the impact speed as V^(1/5) (the "
          "damping is set for the stability limit's impact speed, 0.5 m/s here): impacts at half and at twice it "
          "return, on the mean over the 16 places, " + ", ".join(f"{m:.4f} for e = {e:g} at {v:g} m/s"
                                                             for (e, v), m in off.items())
          + f" (at most {100 * worst_off:.2f} % off: the bound for a Hertz pile whose impacts span a factor 2 of "
          "speed either side of the limit's).", "",
          "The default stays `tsuji`: every measured pile result (the converged pile's ensembles, the agreement "
          "with LIGGGHTS, whose decks use it, the calibrations) was made with it, and it is what a LIGGGHTS or EDEM "
          "user's restitution means; `exact` is the choice for an e measured in a drop test "
          "(`--set contact.restitution_mode=exact`).", ""]
    text = "\n".join(md)
    print(text)
    if a.doc:
        from rollsim.io.output import write_text

        write_text(a.doc, text)


if __name__ == "__main__":
    main()
