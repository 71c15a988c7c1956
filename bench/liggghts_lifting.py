"""The lifting cylinder side by side in rollsim and LIGGGHTS 3.8: the same tube (in LIGGGHTS a triangle
mesh written from rollsim's cylinder, lifted with ``fix move/mesh``), grains, law and schedule.

    python bench/liggghts_lifting.py --seeds 1 2 3 --mu-r 0.1 0.4 --out out/lifting-liggghts --doc docs/lifting-liggghts.md

The schedule is fixed so that both codes run the same simulated time: 4000 spheres poured at 7084/s
from a fixed cylinder (radius 30 mm, its bottom 75 mm above the floor) into the tube of inner diameter
80 mm on the rough base (the case ``lifting-cylinder``); ``--fill`` seconds of settling after the pour;
the tube lifted ``--lift`` metres at 50 mm/s; ``--slump`` seconds of settling; both final piles measured
by rollsim's estimator (rollsim.measure.repose).  Each code at dt 4e-5 s (rollsim float32, its defaults for this case,
nothing asleep; LIGGGHTS float64, skin 0.2 r).  LIGGGHTS and rollsim run at the same time,
one core each, and a finished seed keeps its result.json.  The linear law as in bench/liggghts_pile.py
(hooke/stiffness, absolute damping, limitForce on, tangential history, epsd rolling); the tube is atom
type 3 with the wall damping rollsim gives a grain-wall pair (c_n at m* = m).  The mesh: 128 facets round,
rings 5 mm tall; its flat facets lie within R (1 - cos(pi/128)) = 0.012 mm of rollsim's cylinder; it starts
0.5 mm above the base spheres' tops (see ``deck``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from liggghts_pile import PRIMES, estimators  # bench/ is the script's folder, so it is on sys.path
from rollsim.engine.flags import is_moving
from rollsim.io.pilefile import read_pile
from rollsim.params import resolve
from rollsim.measure.repose import angle_of_repose
from rollsim.scenes import poured_pile as pp
from rollsim.scenes.pile.setup import hex_layer
from rollsim.measure.stats import mean_ci
from rollsim.studies.liggghts import linear_constants, start_deck, stl_facet, table3
from rollsim.studies.pile_size import welch

SEGMENTS = 128
RING = 0.005  # m, the mesh's ring height


def config(seed: int, mu_r: float, fill: float, lift: float, slump: float) -> dict:
    """rollsim's configuration of one seed: the lifting-cylinder case on a fixed schedule (settle.ke 1e-30:
    each settling lasts settle.max_time; the fill and the slump then last the same, so --fill = --slump)."""
    assert fill == slump
    return resolve(pp.PARAMS, pp.CASES, "lifting-cylinder", sets=[
        f"seed={seed}", f"rolling.mu_r={mu_r}", "pour.follow=false", "pour.z=0.075", f"cylinder.lift={lift}",
        "settle.ke=1e-30", f"settle.hold={fill}", f"settle.max_time={fill}", "output.frame_interval=0",
        "output.render=false"])


def write_stl(path: Path, radius: float, height: float):
    """The tube as an ASCII STL: SEGMENTS facets round, rings of RING height, from z = 0 to ``height``."""
    phi = np.linspace(0.0, 2.0 * math.pi, SEGMENTS, endpoint=False)
    zs = np.linspace(0.0, height, int(round(height / RING)) + 1)
    lines = ["solid tube"]
    for z0, z1 in zip(zs[:-1], zs[1:]):
        for k in range(SEGMENTS):
            a, b = phi[k], phi[(k + 1) % SEGMENTS]
            p = [(radius * math.cos(a), radius * math.sin(a), z0), (radius * math.cos(b), radius * math.sin(b), z0),
                 (radius * math.cos(b), radius * math.sin(b), z1), (radius * math.cos(a), radius * math.sin(a), z1)]
            mid = 0.5 * (a + b)
            n = (-math.cos(mid), -math.sin(mid), 0.0)  # towards the axis
            for tri in ((p[0], p[1], p[2]), (p[0], p[2], p[3])):
                stl_facet(lines, tri, n)
    lines.append("endsolid tube")
    path.write_text("\n".join(lines) + "\n")


def deck(cfg: dict, wd: Path, fill: float, lift: float, slump: float) -> Path:
    """in.lift, base.data and tube.stl for LIGGGHTS from a resolved configuration."""
    wd.mkdir(parents=True, exist_ok=True)
    r0, rho = cfg["particles.radius"], cfg["particles.density"]
    kn, kt, cn_pp, cn_w = linear_constants(cfg)
    mu, mu_r, eta_r = cfg["contact.mu"], cfg["rolling.mu_r"], cfg["rolling.eta_r"]
    rb, dt = cfg["base.radius"], cfg["time.dt"]
    n = cfg["pour.count"]
    every = max(1, int(round(cfg["pour.interval"] / dt)))
    lo = (-rb - 4 * r0, -rb - 4 * r0, -0.02)
    hi = (rb + 4 * r0, rb + 4 * r0, cfg["cylinder.height"] + lift + 0.02)
    base = hex_layer(rb, r0)
    data = ["LIGGGHTS data file: rough base", "", f"{len(base)} atoms", "3 atom types", "",
            f"{lo[0]} {hi[0]} xlo xhi", f"{lo[1]} {hi[1]} ylo yhi", f"{lo[2]} {hi[2]} zlo zhi", "", "Atoms", ""]
    data += [f"{k + 1} 2 {2 * r0:.10g} {rho * 1e9:.10g} {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}" for k, p in enumerate(base)]
    (wd / "base.data").write_text("\n".join(data) + "\n")
    write_stl(wd / "tube.stl", cfg["cylinder.diameter"] / 2, cfg["cylinder.height"])
    models = "hooke/stiffness tangential history rolling_friction epsd"
    options = "absolute_damping on limitForce on"  # model keywords: after the wall's arguments in wall/gran
    k = (3 * cfg["seed"]) % (len(PRIMES) - 2)
    pour_steps = int(math.ceil(n / cfg["pour.rate"] / dt))
    lift_steps = int(math.ceil(lift / cfg["cylinder.speed"] / dt))
    lines = [
        "# generated by bench/liggghts_lifting.py from the rollsim configuration in config.json",
        "atom_style granular", "atom_modify map array", "boundary f f f", "newton off",
        "communicate single vel yes", "units si",
        "read_data base.data",
        f"neighbor {0.2 * r0:.10g} bin", "neigh_modify delay 0 every 1 check yes",
        f"fix m1 all property/global kn peratomtypepair {table3(kn, kn, kn, kn, kn, kn)}",
        f"fix m2 all property/global kt peratomtypepair {table3(kt, kt, kt, kt, kt, kt)}",
        f"fix m3 all property/global gamman_abs peratomtypepair {table3(cn_pp, cn_pp, cn_w, cn_pp, cn_w, cn_w)}",
        f"fix m4 all property/global gammat_abs peratomtypepair {table3(0, 0, 0, 0, 0, 0)}",
        f"fix m5 all property/global coefficientFriction peratomtypepair {table3(mu, mu, mu, mu, mu, mu)}",
        f"fix m6 all property/global coefficientRollingFriction peratomtypepair "
        f"{table3(mu_r, mu_r, mu_r, mu_r, mu_r, mu_r)}",
        f"fix m7 all property/global coefficientRollingViscousDamping peratomtypepair "
        f"{table3(eta_r, eta_r, eta_r, eta_r, eta_r, eta_r)}",
        f"pair_style gran model {models} {options}", "pair_coeff * *",
        f"timestep {dt:.10g}",
        "fix gravi all gravity 9.81 vector 0.0 0.0 -1.0",
        "group base type 2", "fix freeze base freeze",
        # from 0.5 mm above the base spheres' tops: frozen spheres cut by a mesh crash LIGGGHTS 3.8 (a segfault in
        # its binning), and no grain's centre is lower (a grain in a hollow of the base sits at 5.3 mm), so the
        # grains meet the same wall as rollsim's tube from z = 0
        f"fix tube all mesh/surface file tube.stl type 3 move 0.0 0.0 {2 * r0 + 0.0005:.10g}",
        f"fix tubewall all wall/gran model {models} mesh n_meshes 1 meshes tube {options}",
        f"fix pts all particletemplate/sphere {PRIMES[k]} atom_type 1 density constant {rho:.10g} radius constant "
        f"{r0:.10g}",
        f"fix pdd all particledistribution/discrete {PRIMES[k + 1]} 1 pts 1.0",
        f"region ins cylinder z 0 0 {cfg['pour.radius'] - r0:.10g} {cfg['pour.z'] + r0:.10g} "
        f"{cfg['pour.z'] + cfg['pour.height'] - r0:.10g} units box",
        f"fix ins all insert/rate/region seed {PRIMES[k + 2]} distributiontemplate pdd nparticles {n} "
        f"particlerate {cfg['pour.rate']:.10g} insert_every {every} overlapcheck yes "
        f"vel constant 0.0 0.0 {-cfg['pour.speed']:.10g} region ins ntry_mc 10000",
        "fix integr all nve/sphere",
        "thermo 10000", "thermo_modify lost ignore norm no",
        f"run {pour_steps + int(round(fill / dt))}",
        f"fix lift all move/mesh mesh tube linear 0.0 0.0 {cfg['cylinder.speed']:.10g}",
        f"run {lift_steps}",
        "unfix lift",
        f"run {int(round(slump / dt))}",
        "write_dump all custom final.dump id type radius x y z vx vy vz",
    ]
    (wd / "in.lift").write_text("\n".join(lines) + "\n")
    (wd / "config.json").write_text(json.dumps(cfg, indent=1))
    return wd / "in.lift"


def run_seed(cfg: dict, d: Path, fill: float, lift: float, slump: float) -> dict:
    res = d / "result.json"
    if res.exists():
        return json.loads(res.read_text())
    wd = d / "liggghts"
    deck(cfg, wd, fill, lift, slump)
    lg = start_deck(wd, "in.lift")
    try:
        t0 = time.perf_counter()
        summary, rep, solver = pp.simulate(cfg)
        t_r = time.perf_counter() - t0
        t_l = lg.wait()
    except BaseException:
        lg.kill()
        raise
    dump = read_pile(wd / "final.dump")
    grains = dump.type == 1
    rep_l = angle_of_repose(dump.x[grains], dump.radius[grains], z0=2 * cfg["particles.radius"])
    mov = is_moving(solver.state.particle_flags.numpy())
    row = {"seed": cfg["seed"], "mu_r": cfg["rolling.mu_r"], **estimators(rep, "rollsim"),
           "rollsim_kept": int(mov.sum()), "rollsim_wall_s": t_r, "rollsim_sim_time": summary["sim_time"],
           "rollsim_lift_time": summary["lift_time"], **estimators(rep_l, "liggghts"),
           "liggghts_kept": int(grains.sum()), "liggghts_wall_s": t_l}
    tmp = res.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(row, indent=1))
    tmp.replace(res)
    return row


def write_doc(rows: list[dict], doc: Path, argv: list[str]):
    lines = ["# The lifting cylinder in rollsim and LIGGGHTS 3.8", "",
             f"Generated by `python bench/liggghts_lifting.py {' '.join(argv)}`.", "",
             (__doc__ or "").split("\n\n", 2)[2].strip(), ""]
    for mu_r in sorted({r["mu_r"] for r in rows}):
        sub = [r for r in rows if r["mu_r"] == mu_r]
        lines += [f"## mu_r = {mu_r:g}", "",
                  "| seed | rollsim angle [deg] | LIGGGHTS angle [deg] | rollsim 2H/D | LIGGGHTS 2H/D "
                  "| rollsim height [mm] | LIGGGHTS height [mm] | grains kept (rollsim / LIGGGHTS) "
                  "| wall [s] (rollsim / LIGGGHTS) |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in sub:
            lines.append(f"| {r['seed']} | {r['rollsim_angle_deg']:.2f} | {r['liggghts_angle_deg']:.2f} | "
                         f"{r['rollsim_hd_angle_deg']:.2f} | {r['liggghts_hd_angle_deg']:.2f} | "
                         f"{r['rollsim_height_m'] * 1e3:.1f} | {r['liggghts_height_m'] * 1e3:.1f} | "
                         f"{r['rollsim_kept']} / {r['liggghts_kept']} | "
                         f"{r['rollsim_wall_s']:.0f} / {r['liggghts_wall_s']:.0f} |")
        lines += ["", f"Means over n = {len(sub)} seeds with 95 % intervals (Student t); differences rollsim - "
                  "LIGGGHTS with Welch's 95 % interval (the codes agree at 95 % where it holds 0):", "",
                  "| quantity | rollsim | LIGGGHTS | difference |", "|---|---|---|---|"]
        for key, name, scale in (("angle_deg", "angle [deg]", 1.0), ("hd_angle_deg", "2H/D angle [deg]", 1.0),
                                 ("silhouette_deg", "silhouette [deg]", 1.0), ("height_m", "height [mm]", 1e3)):
            a = [r[f"rollsim_{key}"] * scale for r in sub]
            b = [r[f"liggghts_{key}"] * scale for r in sub]
            ma, _, ha, _ = mean_ci(a)  # (mean, sd, 95 % half-width, n)
            mb, _, hb, _ = mean_ci(b)
            d, dh = welch(a, b)
            lines.append(f"| {name} | {ma:.2f} ± {ha:.2f} | {mb:.2f} ± {hb:.2f} | {d:+.2f} ± {dh:.2f} |")
        lines.append("")
    doc.write_text("\n".join(lines).rstrip("\n") + "\n")
    print(f"wrote {doc}")


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--mu-r", type=float, nargs="+", default=[0.1])
    ap.add_argument("--fill", type=float, default=0.5, help="settling after the pour [s] (= the slump's)")
    ap.add_argument("--lift", type=float, default=0.07, help="how far the tube is lifted [m]")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--doc", type=Path)
    a = ap.parse_args(argv)
    for name, v in (("--fill", a.fill), ("--lift", a.lift)):
        if not (math.isfinite(v) and v > 0):
            ap.error(f"{name} = {v} is not allowed: a finite number > 0")
    for mu_r in a.mu_r:
        if not (math.isfinite(mu_r) and 0 <= mu_r <= 1):
            ap.error(f"--mu-r = {mu_r} is not allowed: numbers >= 0 and <= 1")
    rows = []
    for mu_r in a.mu_r:
        for seed in a.seeds:
            cfg = config(seed, mu_r, a.fill, a.lift, a.fill)
            row = run_seed(cfg, a.out / f"mu_r={mu_r:g}-seed={seed}", a.fill, a.lift, a.fill)
            print(json.dumps({k: row[k] for k in ("seed", "mu_r", "rollsim_angle_deg", "liggghts_angle_deg",
                                                  "rollsim_height_m", "liggghts_height_m", "rollsim_wall_s",
                                                  "liggghts_wall_s")}), flush=True)
            rows.append(row)
    if a.doc:
        write_doc(rows, a.doc, argv)


if __name__ == "__main__":
    main()
