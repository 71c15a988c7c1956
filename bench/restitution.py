"""The restitution a normal impact returns against the one asked for, for both ways of setting the damping
(``contact.restitution_mode``: ``tsuji``, ``exact``) and both normal laws, with the force clipped at zero.

    python bench/restitution.py [--doc docs/restitution.md]

Each impact: a glass sphere (r = 2 mm, 2500 kg/m^3) hits a fixed plane at 1 m/s head on, no gravity, the
linear law (k_n = 1e4 N/m, the pile's) or Hertz (E = 1e7 Pa, nu = 0.3), dt = 0.003 of the stability
limit; the measured restitution is the normal speed after the contact over the one before it.  The
``exact`` column must be within 0.5 % of the input (``tests/test_restitution.py`` checks three values).
"""

from __future__ import annotations

import argparse
import math
import sys

import rollsim as rs
from rollsim.materials import damping_from_restitution

R, RHO, KN, E, NU, V = 2e-3, 2500.0, 1e4, 1e7, 0.3, 1.0
DT_FRACTION = 0.003  # of the stability limit: the contact's end is found to a step, an O(dt) error (0.7 % at 0.01)
INPUTS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)


def impact(law: str, mode: str, e: float) -> float:
    """The restitution one impact returns (see the module docstring)."""
    b = rs.ModelBuilder()
    m = b.add_material(rs.Material("glass", RHO, youngs_modulus=E, poisson_ratio=NU))
    mass = RHO * 4 / 3 * math.pi * R**3
    if law == "linear":
        b.set_contact(m, m, rs.ContactParams(kn=KN, cn=damping_from_restitution(e, KN, mass, mode)))
    else:
        b.set_contact(m, m, rs.HertzMindlin(restitution=e, restitution_mode=mode))
    b.add_plane((0, 0, 0), (0, 0, 1), m)
    b.add_sphere((0, 0, R + 1e-6), R, m, v=(0, 0, -V))
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt_fraction=DT_FRACTION, gravity=(0, 0, 0), impact_speed=V)
    while True:
        solver.run(steps=200)
        z, vz = state.particle_x.numpy()[0, 2], state.particle_v.numpy()[0, 2]
        if z > R + 1e-6 and vz > 0:
            return float(vz) / V
        if solver.time > 1.0:
            raise RuntimeError("the sphere did not leave the plane")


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
    cmd = "python bench/restitution.py " + " ".join(sys.argv[1:] if argv is None else argv)
    md = [f"# Restitution asked for against returned (`{cmd.strip()}`)", "",
          "A sphere (r = 2 mm, 2500 kg/m^3) hits a plane head on at 1 m/s, no gravity, the normal force clipped at "
          f"zero (rollsim's default, LIGGGHTS' `limitForce on`), dt = {DT_FRACTION:g} of the stability limit; the restitution "
          "returned is the normal speed after the contact over the one before. `tsuji`: the usual damping for e "
          "(the linear law's zeta = -ln e / sqrt(pi^2 + ln^2 e), the Hertz law's Tsuji beta), derived for a contact "
          "that lasts to zero overlap, so a clipped one returns more; `exact`: the damping whose clipped impact "
          "returns e (rollsim/restitution.py: the scaled impact solved once and inverted).", "",
          "| e asked | linear, tsuji | linear, exact | Hertz, tsuji | Hertz, exact |", "|---|---|---|---|---|", *rows, "",
          f"The largest deviation of `exact` from the input: {100 * worst:.2f} %.", "",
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
