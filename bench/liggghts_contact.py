"""The pile's contact law on single contacts, rollsim against LIGGGHTS 3.8, trajectory by trajectory.

    python bench/liggghts_contact.py [--out out/liggghts-contact] [--doc docs/liggghts-contact.md]

The poured pile's law (case ``compare-4000``: linear spring-dashpot, tangential history, Coulomb
slider, epsd rolling resistance; LIGGGHTS ``hooke/stiffness tangential history rolling_friction epsd
absolute_damping on limitForce on``) on a few particles whose motion exercises one term each, run in
both codes from the same start with the same dt, the free particles' positions and angular
velocities sampled every few steps:

* ``pair``: two free grains meet obliquely, spinning, without gravity: one impact, normal, tangential
  and rolling terms together, both inertias finite;
* ``pocket``: a grain spun in the pocket of three fixed base spheres comes to rest: the rolling spring
  and its damping below the cap, against fixed partners (rollsim: I_r = I + m R^2 of the grain alone,
  a fixed sphere adds nothing; LIGGGHTS takes the frozen base sphere's mass, I_r = 0.7 m R^2: its
  rolling dashpot is 1/sqrt(2) of ours on these contacts, unless the frozen spheres are made 1e9
  times denser, as bench/liggghts_pile.py does; both are run);
* ``roll-off``: a grain set 10 degrees off the top of one fixed sphere rolls over it and falls where the
  rolling resistance cannot hold it (mu_r = 0.1; at 0.4 it holds): the contact normal turns while the
  springs are loaded (rollsim rotates both springs onto the new tangent
  plane keeping their length; LIGGGHTS projects the shear spring after the increment, shortening it,
  and keeps the rolling torque as it was, normal component included).

Per case the page gives the largest deviation over the run of the position (in radii), the final
angular velocities, and when the grain comes to rest (its |omega| below 1 % of its largest value from
then on) in each.  Angular velocities are compared at the end, not along the way: rollsim's
semi-implicit Euler step reports the velocity half a step behind LIGGGHTS' velocity Verlet (the
positions are the same leapfrog sequence), which inside a 20-step impact is a few per cent.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

import rollsim as rs
from rollsim.io.output import write_text
from rollsim.engine.materials import damping_from_restitution
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp
from rollsim.studies.liggghts import BASE_DENSITY_FACTOR, material_fixes, run_deck

SPIN = 5.0  # [rad/s] the pocket grain's start: its rolling springs stay below the cap for a while


def scenarios(r: float) -> dict:
    """name -> (particles: list of (x, v, omega, fixed), gravity on, steps, sample every)."""
    z = 0.0
    # three fixed spheres touching in a triangle, the grain touching all three (a tetrahedron)
    tri = [(2 * r / math.sqrt(3) * math.cos(a), 2 * r / math.sqrt(3) * math.sin(a), z)
           for a in (math.pi / 2, math.pi / 2 + 2 * math.pi / 3, math.pi / 2 + 4 * math.pi / 3)]
    top = z + 2 * r * math.sqrt(2.0 / 3.0)
    tilt = math.radians(10.0)
    return {
        "pair": ([((0.0, 0.0, 0.0), (0.15, 0.0, 0.0), (0.0, 40.0, -25.0), False),
                  ((2 * r * math.cos(0.35) + 5e-6, 2 * r * math.sin(0.35), 0.0), (-0.15, 0.02, 0.0), (10.0, 0.0, 30.0),
                   False)], False, 100, 1),
        "pocket": ([(p, (0, 0, 0), (0, 0, 0), True) for p in tri]
                   + [((0.0, 0.0, top), (0.0, 0.0, 0.0), (SPIN, 0.0, 0.0), False)], True, 1500, 5),
        "roll-off": ([((0.0, 0.0, z), (0, 0, 0), (0, 0, 0), True),
                      ((2 * r * math.sin(tilt), 0.0, z + 2 * r * math.cos(tilt)), (0, 0, 0), (0, 0, 0), False)],
                     True, 4000, 50),
    }


def law(cfg: dict):
    """kn, kt, cn, ct, mu, mu_r, eta_r of the pile's grain pairs (base spheres are grains too)."""
    r0, rho = cfg["particles.radius"], cfg["particles.density"]
    m0 = rho * 4 / 3 * math.pi * r0**3
    kn = cfg["contact.kn"]
    cn = damping_from_restitution(cfg["contact.restitution"], kn, m0 / 2)
    return (kn, cfg["contact.kt_over_kn"] * kn, cn, cfg["contact.ct_over_cn"] * cn, cfg["contact.mu"],
            cfg["rolling.mu_r"], cfg["rolling.eta_r"])


def ours(cfg: dict, parts, gravity: bool, steps: int, every: int):
    """Positions and angular velocities of the free particles, (samples, free, 3) each."""
    kn, kt, cn, ct, mu, mu_r, eta_r = law(cfg)
    b = rs.ModelBuilder(precision="float64", orientation=False)
    g = b.add_material(rs.Material("grain", cfg["particles.density"]))
    b.set_contact(g, g, rs.ContactParams(kn=kn, kt=kt, cn=cn, ct=ct, mu=mu,
                                         rolling=rs.Rolling("epsd", mu_r=mu_r, eta_r=eta_r)))
    b.set_domain((-0.02, -0.02, -0.02), (0.02, 0.02, 0.02))
    for x, v, w, fixed in parts:
        b.add_sphere(x, cfg["particles.radius"], g, v=v, omega=w, fixed=fixed)
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=cfg["time.dt"], gravity=(0, 0, -9.81) if gravity else (0, 0, 0),
                       max_initial_overlap=0.5)
    free = [k for k, p in enumerate(parts) if not p[3]]
    xs, ws = [], []
    for _ in range(steps // every):
        solver.run(steps=every)
        xs.append(state.particle_x.numpy()[free].astype(float))
        ws.append(state.particle_omega.numpy()[free].astype(float))
    return np.array(xs), np.array(ws)


def theirs(cfg: dict, parts, gravity: bool, steps: int, every: int, workdir: Path, heavy_base: bool = False):
    """The same in LIGGGHTS (the base spheres frozen, atom type 2 with the grains' properties; heavy_base: of
    BASE_DENSITY_FACTOR x the grains' density, which only the epsd rolling inertia sees)."""
    kn, kt, cn, ct, mu, mu_r, eta_r = law(cfg)
    workdir.mkdir(parents=True, exist_ok=True)
    lo, hi = -0.02, 0.02
    data = ["LIGGGHTS data file: single contacts", "", f"{len(parts)} atoms", "2 atom types", "",
            f"{lo} {hi} xlo xhi", f"{lo} {hi} ylo yhi", f"{lo} {hi} zlo zhi", "", "Atoms", ""]
    rho = cfg["particles.density"]
    data += [f"{k + 1} {2 if p[3] else 1} {2 * cfg['particles.radius']!r} "
             f"{rho * (BASE_DENSITY_FACTOR if p[3] and heavy_base else 1)!r} {p[0][0]!r} {p[0][1]!r} {p[0][2]!r}"
             for k, p in enumerate(parts)]
    data += ["", "Velocities", ""]
    data += [f"{k + 1} {p[1][0]!r} {p[1][1]!r} {p[1][2]!r} {p[2][0]!r} {p[2][1]!r} {p[2][2]!r}"
             for k, p in enumerate(parts)]
    (workdir / "particles.data").write_text("\n".join(data) + "\n")
    deck = ["# generated by bench/liggghts_contact.py", "atom_style granular", "atom_modify map array",
            "boundary f f f", "newton off", "communicate single vel yes", "units si", "read_data particles.data",
            f"neighbor {0.2 * cfg['particles.radius']!r} bin", "neigh_modify delay 0 every 1 check yes",
            *material_fixes(kn, kt, (cn, cn, cn), (ct, ct, ct), mu, mu_r, eta_r),
            "pair_style gran model hooke/stiffness tangential history rolling_friction epsd absolute_damping on "
            "limitForce on", "pair_coeff * *", f"timestep {cfg['time.dt']!r}"]
    if gravity:
        deck.append("fix gravi all gravity 9.81 vector 0.0 0.0 -1.0")
    deck += ["group base type 2", "fix freeze base freeze", "fix integr all nve/sphere",
             f"dump d all custom {every} traj.dump id type x y z omegax omegay omegaz", "dump_modify d sort id",
             f"run {steps}"]
    (workdir / "in.contact").write_text("\n".join(deck) + "\n")
    run_deck(workdir, "in.contact")
    lines = (workdir / "traj.dump").read_text().splitlines()
    frames, k = [], 0
    while k < len(lines):
        if lines[k].startswith("ITEM: NUMBER OF ATOMS"):
            n = int(lines[k + 1])
            head = next(j for j in range(k, len(lines)) if lines[j].startswith("ITEM: ATOMS"))
            cols = lines[head].split()[2:]
            rows = np.array([[float(v) for v in lines[head + 1 + a].split()] for a in range(n)])
            frames.append({c: rows[:, j] for j, c in enumerate(cols)})
            k = head + 1 + n
        else:
            k += 1
    frames = frames[1:]  # the dump at step 0 is the start
    free = [k for k, p in enumerate(parts) if not p[3]]
    xs = np.array([np.column_stack([f["x"], f["y"], f["z"]])[free] for f in frames])
    ws = np.array([np.column_stack([f["omegax"], f["omegay"], f["omegaz"]])[free] for f in frames])
    return xs, ws


def rest_time(w: np.ndarray, t: np.ndarray, fraction: float = 0.01) -> float:
    """The first sample time from which the last free particle's |omega| stays below ``fraction`` of its
    largest value (nan where it never does before the end)."""
    mag = np.linalg.norm(w[:, -1], axis=1)
    above = np.nonzero(mag >= fraction * mag.max())[0]
    k = int(above[-1]) + 1 if len(above) else 0
    return float(t[k]) if k < len(t) - 1 else math.nan


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/liggghts-contact", help="LIGGGHTS working folders")
    ap.add_argument("--doc", help="also write the page (docs/liggghts-contact.md)")
    ap.add_argument("--mu-r", type=float, nargs="+", default=[0.1, 0.4])
    a = ap.parse_args(argv)
    out = Path(a.out)
    md = ["| case | mu_r | LIGGGHTS' frozen spheres | samples | largest position difference [radii] | at t [ms] | "
          "final omega rollsim / LIGGGHTS [rad/s] | relative difference | at rest from t [ms] rollsim / LIGGGHTS |",
          "|---|---|---|---|---|---|---|---|---|"]
    worst = {True: 0.0, False: 0.0}  # the largest position difference: as the pile deck is written / not
    for mu_r in a.mu_r:
        cfg = resolve(pp.PARAMS, pp.CASES, "compare-4000", sets=[f"rolling.mu_r={mu_r}"])
        for name, (parts, gravity, steps, every) in scenarios(cfg["particles.radius"]).items():
            xo, wo = ours(cfg, parts, gravity, steps, every)
            t = (np.arange(len(xo)) + 1) * every * cfg["time.dt"] * 1e3
            for heavy in ((False, True) if any(p[3] for p in parts) else (False,)):
                xl, wl = theirs(cfg, parts, gravity, steps, every,
                                out / f"{name}-mu_r={mu_r:g}{'-heavy' if heavy else ''}", heavy)
                dx = np.linalg.norm(xo - xl, axis=2).max(axis=1) / cfg["particles.radius"]
                kx = int(dx.argmax())
                rest = [rest_time(w, t) for w in (wo, wl)]
                fo, fl = np.linalg.norm(wo[-1, -1]), np.linalg.norm(wl[-1, -1])
                moving = max(fo, fl) > 1e-3 * np.linalg.norm(wl[:, -1], axis=1).max()  # else both at rest: no ratio
                base = ("1e9 x denser" if heavy else "grain density") if any(p[3] for p in parts) else "–"
                md.append(f"| {name} | {mu_r:g} | {base} | {len(dx)} | {dx[kx]:.2e} | {t[kx]:.2f} | {fo:.6g} / {fl:.6g} | "
                          + (f"{(fo - fl) / fl:+.1e}" if moving else "– (at rest)") + " | "
                          + (" / ".join(f"{x:.2f}" for x in rest) if all(math.isfinite(x) for x in rest) else "–")
                          + " |")
                print(md[-1], flush=True)
                worst[heavy or not any(p[3] for p in parts)] = max(worst[heavy or not any(p[3] for p in parts)], dx[kx])
    cmd = " ".join(["python bench/liggghts_contact.py"] + sys.argv[1:])
    text = (f"# The pile's contact law on single contacts: rollsim against LIGGGHTS 3.8 (`{cmd}`)\n\n"
            + __doc__.split("\n\n", 2)[2] + "\n" + "\n".join(md) + "\n\n"
            + f"The largest position difference of any case: {worst[True]:.1e} radii with the frozen spheres as the "
            f"pile deck writes them (1e9 x denser) or none, {worst[False]:.1e} radii with frozen spheres of the grains' "
            "density.\n")
    write_text(out / "contact.md", text)
    if a.doc:
        write_text(a.doc, text)
    print(text)


if __name__ == "__main__":
    main()
