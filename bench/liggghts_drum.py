"""The closed drum side by side in rollsim and LIGGGHTS 3.8 (docs/drum-liggghts.md): the same drum (in
LIGGGHTS two triangle meshes written from rollsim's walls, the mantle and the end discs, turned with
``fix move/mesh rotate``), the same fill, grains, law and schedule, measured by the same estimator.

    python bench/liggghts_drum.py --seeds 1 2 --mu-r 0.1 0.4 --out out/drum-liggghts --doc docs/drum-liggghts.md \
        [--float64-sweep out/protocols/drum-closed]

The case ``drum --case closed`` (radius 40 mm, 40 mm between the end discs, 35 % filled, 10 rpm, dt 4e-5 s);
LIGGGHTS starts from rollsim's fill (the same grains at the same sites, read_data) and writes a dump at
each of rollsim's snapshot times (drum.samples a revolution after drum.start_up revolutions), which
rollsim's estimator (``scenes/drum.py``: ``snapshot``, ``measure``) measures as it measures its own
snapshots: the wall view (grains within drum.view_depth of the front disc) and the bulk view, by both
estimators.  The linear law as in bench/liggghts_pile.py (hooke/stiffness, absolute damping with c_n from
the restitution at m* = m/2 for grain pairs and m* = m for grain-wall pairs, tangential damping c_t =
contact.ct_over_cn c_n as gammat_abs, limitForce on, tangential history, epsd rolling); atom type 1 the
grains, 2 the mantle, 3 the ends, each wall pair with its friction and rolling friction.  The meshes: 128
facets round (flat facets within R (1 - cos(pi/128)) = 0.012 mm of rollsim's cylinder), rings 5 mm long;
each disc a fan of 128 triangles.  LIGGGHTS (float64, skin 0.2 r) and rollsim (float32, set here: the
case runs float64, which docs/bench/drum-estimators.md compares with float32) run at the same time, one
core each; a finished seed keeps its result.json.  ``--float64-sweep DIR``: a sweep of the case itself, at its
own float64 and otherwise the same configuration (docs/protocols.md's drum-closed sweep, seeds from 1), set
beside the LIGGGHTS runs as a second rollsim ensemble: whether the float32 pinned here explains a difference.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from rollsim.io.pilefile import read_pile
from rollsim.params import resolve
from rollsim.scenes import drum
from rollsim.measure.stats import mean_ci
from rollsim.studies.liggghts import linear_constants, start_deck, stl_facet, table3
from rollsim.studies.pile_size import welch

SEGMENTS = 128
RING = 0.005  # m, the mantle's ring length along the axis


def config(seed: int, mu_r: float) -> dict:
    return resolve(drum.PARAMS, drum.CASES, "closed", sets=[
        f"seed={seed}", f"rolling.mu_r={mu_r}", "precision=float32", "output.frame_interval=0", "output.render=false"])


def write_meshes(wd: Path, radius: float, length: float):
    """mantle.stl (the cylinder about y from y = 0 to L, normals to the axis) and ends.stl (the discs at
    y = 0 and y = L, normals into the drum)."""
    phi = np.linspace(0.0, 2.0 * math.pi, SEGMENTS, endpoint=False)
    ys = np.linspace(0.0, length, max(1, int(round(length / RING))) + 1)

    def at(k, y):
        return (radius * math.cos(phi[k % SEGMENTS]), y, radius * math.sin(phi[k % SEGMENTS]))

    lines = ["solid mantle"]
    for y0, y1 in zip(ys[:-1], ys[1:]):
        for k in range(SEGMENTS):
            mid = 0.5 * (phi[k] + (phi[k] + 2 * math.pi / SEGMENTS))
            n = (-math.cos(mid), 0.0, -math.sin(mid))
            stl_facet(lines, (at(k, y0), at(k + 1, y0), at(k + 1, y1)), n)
            stl_facet(lines, (at(k, y0), at(k + 1, y1), at(k, y1)), n)
    lines.append("endsolid mantle")
    (wd / "mantle.stl").write_text("\n".join(lines) + "\n")
    lines = ["solid ends"]
    for y, ny in ((0.0, 1.0), (length, -1.0)):
        for k in range(SEGMENTS):
            stl_facet(lines, ((0.0, y, 0.0), at(k, y), at(k + 1, y)), (0.0, ny, 0.0))
    lines.append("endsolid ends")
    (wd / "ends.stl").write_text("\n".join(lines) + "\n")


def snapshot_steps(cfg: dict) -> list[int]:
    """The steps of rollsim's snapshots (``scenes/drum.py``'s schedule)."""
    period = 2 * math.pi / drum.omega(cfg)
    start = cfg["drum.start_up"] * period
    n = cfg["drum.revolutions"] * cfg["drum.samples"]
    return [int(round((start + (k + 1) * period / cfg["drum.samples"]) / cfg["time.dt"])) for k in range(n)]


def deck(cfg: dict, wd: Path) -> Path:
    """in.drum, fill.data, mantle.stl and ends.stl from a resolved configuration: LIGGGHTS writes
    snap_K.dump at rollsim's K-th snapshot's step."""
    wd.mkdir(parents=True, exist_ok=True)
    solver, _ = drum.build(cfg)
    x = solver.state.particle_x.numpy().astype(float) + solver.model.origin
    radii = solver.model.radius_np.astype(float)
    r0, rho = cfg["particles.radius"], cfg["particles.density"]
    kn, kt, cn_pp, cn_w = linear_constants(cfg)
    f = cfg["contact.ct_over_cn"]
    mu = cfg["contact.mu"]
    mu_m, mu_e = drum.pair_value(cfg, "drum.mantle_mu", "contact.mu"), drum.pair_value(cfg, "drum.end_mu", "contact.mu")
    mr = cfg["rolling.mu_r"]
    mr_m = drum.pair_value(cfg, "drum.mantle_mu_r", "rolling.mu_r")
    mr_e = drum.pair_value(cfg, "drum.end_mu_r", "rolling.mu_r")
    eta = cfg["rolling.eta_r"]
    big_r, length, dt = cfg["drum.radius"], cfg["drum.length"], cfg["time.dt"]
    period = 2 * math.pi / drum.omega(cfg)
    pad = 4 * r0
    data = ["LIGGGHTS data file: rollsim's closed-drum fill", "", f"{len(x)} atoms", "3 atom types", "",
            f"{-big_r - pad} {big_r + pad} xlo xhi", f"{-pad} {length + pad} ylo yhi",
            f"{-big_r - pad} {big_r + pad} zlo zhi", "", "Atoms", ""]
    data += [f"{k + 1} 1 {2 * r:.10g} {rho:.10g} {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}"
             for k, (p, r) in enumerate(zip(x, radii))]
    (wd / "fill.data").write_text("\n".join(data) + "\n")
    write_meshes(wd, big_r, length)
    models = "hooke/stiffness tangential history rolling_friction epsd"
    options = "absolute_damping on limitForce on"
    rot = f"rotate origin 0. 0. 0. axis 0. 1. 0. period {period:.12g}"  # right-handed about +y, as rollsim's spin
    lines = [
        "# generated by bench/liggghts_drum.py from the rollsim configuration in config.json",
        "atom_style granular", "atom_modify map array", "boundary f f f", "newton off",
        "communicate single vel yes", "units si",
        "read_data fill.data",
        f"neighbor {0.2 * r0:.10g} bin", "neigh_modify delay 0 every 1 check yes",
        f"fix m1 all property/global kn peratomtypepair {table3(kn, kn, kn, kn, kn, kn)}",
        f"fix m2 all property/global kt peratomtypepair {table3(kt, kt, kt, kt, kt, kt)}",
        f"fix m3 all property/global gamman_abs peratomtypepair {table3(cn_pp, cn_w, cn_w, cn_w, cn_w, cn_w)}",
        f"fix m4 all property/global gammat_abs peratomtypepair "
        f"{table3(f * cn_pp, f * cn_w, f * cn_w, f * cn_w, f * cn_w, f * cn_w)}",
        f"fix m5 all property/global coefficientFriction peratomtypepair {table3(mu, mu_m, mu_e, mu_m, mu_m, mu_e)}",
        f"fix m6 all property/global coefficientRollingFriction peratomtypepair "
        f"{table3(mr, mr_m, mr_e, mr_m, mr_m, mr_e)}",
        f"fix m7 all property/global coefficientRollingViscousDamping peratomtypepair "
        f"{table3(eta, eta, eta, eta, eta, eta)}",
        f"pair_style gran model {models} {options}", "pair_coeff * *",
        f"timestep {dt:.10g}",
        "fix gravi all gravity 9.81 vector 0.0 0.0 -1.0",
        "fix mantle all mesh/surface file mantle.stl type 2",
        "fix ends all mesh/surface file ends.stl type 3",
        f"fix walls all wall/gran model {models} mesh n_meshes 2 meshes mantle ends {options}",
        f"fix turn1 all move/mesh mesh mantle {rot}",
        f"fix turn2 all move/mesh mesh ends {rot}",
        "fix integr all nve/sphere",
        "thermo 25000", "thermo_modify lost ignore norm no",
    ]
    done = 0
    for k, step in enumerate(snapshot_steps(cfg)):
        lines += [f"run {step - done}" + (" pre no post no" if k else ""),
                  f"write_dump all custom snap_{k}.dump id type radius x y z vx vy vz"]
        done = step
    (wd / "in.drum").write_text("\n".join(lines) + "\n")
    (wd / "config.json").write_text(json.dumps(cfg, indent=1))
    return wd / "in.drum"


def measure_dumps(cfg: dict, wd: Path) -> dict:
    """rollsim's measurement of LIGGGHTS' snapshots, as of its own."""
    names = list(drum.views(cfg, np.zeros((0, 3))))
    profiles, chords = {v: [] for v in names}, {v: [] for v in names}
    for k in range(len(snapshot_steps(cfg))):
        dump = read_pile(wd / f"snap_{k}.dump")
        grains = dump.type == 1
        for view, (profile, chord) in drum.snapshot(cfg, dump.x[grains], dump.radius[grains]).items():
            profiles[view].append(profile)
            chords[view].append(chord)
    return drum.measure(cfg, profiles, chords)


QUANTITIES = ("wall_profile_deg", "wall_frames_deg", "bulk_profile_deg", "bulk_frames_deg")


def run_seed(cfg: dict, d: Path) -> dict:
    res = d / "result.json"
    if res.exists():
        return json.loads(res.read_text())
    wd = d / "liggghts"
    path = deck(cfg, wd)
    lg = start_deck(wd, path.name)
    try:
        t0 = time.perf_counter()
        summary, solver = drum.simulate(cfg)
        t_r = time.perf_counter() - t0
        t_l = lg.wait()
    except BaseException:
        lg.kill()
        raise
    got = measure_dumps(cfg, wd)
    row = {"seed": cfg["seed"], "mu_r": cfg["rolling.mu_r"], "grains": summary["n_particles"],
           **{f"rollsim_{q}": summary[q] for q in QUANTITIES}, **{f"liggghts_{q}": got[q] for q in QUANTITIES},
           "rollsim_wall_s": t_r, "liggghts_wall_s": t_l, "steps": summary["steps"]}
    tmp = res.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(row, indent=1))
    tmp.replace(res)
    for p in wd.glob("snap_*.dump"):  # measured: the snapshots are not kept (about 100 kB each)
        p.unlink()
    return row


def float64_rows(d: Path) -> list[dict]:
    """The finished runs of a sweep of ``drum --case closed`` at float64 whose configuration is this
    comparison's but the precision (each checked against ``config``), as rows of this page's quantities."""
    from rollsim.runs.rundir import read_summary

    out = []
    for p in sorted((d / "points").iterdir()):
        s = read_summary(p)
        if not s:
            continue
        cfg = s["config"]
        want = config(cfg["seed"], cfg["rolling.mu_r"]) | {"precision": "float64"}
        same = {k: v for k, v in cfg.items() if not k.startswith("output.")} == \
            {k: v for k, v in want.items() if not k.startswith("output.")}
        if not same:
            raise SystemExit(f"{p}: not this comparison's configuration at float64")
        out.append({"seed": cfg["seed"], "mu_r": cfg["rolling.mu_r"], **{q: s[q] for q in QUANTITIES}})
    return out


def float64_lines(rows: list[dict], f64: list[dict], sweep: Path) -> list[str]:
    names = {"wall_profile_deg": "wall view, profile", "wall_frames_deg": "wall view, frames",
             "bulk_profile_deg": "bulk view, profile", "bulk_frames_deg": "bulk view, frames"}
    lines = ["", f"## rollsim at the case's own float64 ({sweep}: the same configuration, "
             f"{len(f64)} runs), against the same LIGGGHTS runs", "",
             "| mu_r | quantity | rollsim float64 [deg] (n) | LIGGGHTS [deg] (n) | float64 - LIGGGHTS [deg] | "
             "float32 - LIGGGHTS [deg] |", "|---|---|---|---|---|---|"]
    verdicts = []
    for mu_r in sorted({r["mu_r"] for r in rows}):
        sub_l = [r for r in rows if r["mu_r"] == mu_r]
        sub_f = [r for r in f64 if r["mu_r"] == mu_r]
        for q, name in names.items():
            a, b, c = [r[q] for r in sub_f], [r[f"liggghts_{q}"] for r in sub_l], [r[f"rollsim_{q}"] for r in sub_l]
            ma, _, ha, na = mean_ci(a)
            mb, _, hb, nb = mean_ci(b)
            d64, h64 = welch(a, b)
            d32, h32 = welch(c, b)
            lines.append(f"| {mu_r:g} | {name} | {ma:.2f} ± {ha:.2f} ({na}) | {mb:.2f} ± {hb:.2f} ({nb}) | "
                         f"{d64:+.2f} ± {h64:.2f} | {d32:+.2f} ± {h32:.2f} |")
            verdicts.append((mu_r, name, abs(d64) <= h64, abs(d32) <= h32, d32, h32, d64, h64))
    holds = all(v[2] for v in verdicts)
    lines += ["", ("At its own float64 every difference from LIGGGHTS holds 0." if holds else
                   "At its own float64 some differences from LIGGGHTS do not hold 0: "
                   + "; ".join(f"{n} at mu_r = {m:g}" for m, n, ok, *_ in verdicts if not ok) + ".")]
    lines += [f"At float32 the {n} at mu_r = {m:g} differed by {d:+.2f} ± {h:.2f} deg; at float64 {e:+.2f} ± {g:.2f}: "
              "the difference was rollsim's float32 (which the closed case no longer uses)."
              for m, n, ok64, ok32, d, h, e, g in verdicts if ok64 and not ok32]
    return lines


def write_doc(rows: list[dict], doc: Path, argv: list[str], f64=None):
    names = {"wall_profile_deg": "wall view, profile", "wall_frames_deg": "wall view, frames",
             "bulk_profile_deg": "bulk view, profile", "bulk_frames_deg": "bulk view, frames"}
    lines = ["# The closed drum in rollsim and LIGGGHTS 3.8", "",
             f"Generated by `python bench/liggghts_drum.py {' '.join(argv)}`.", "",
             (__doc__ or "").split("\n\n", 2)[2].strip(), "",
             "| mu_r | seed | grains | " + " | ".join(f"{v} (rollsim / LIGGGHTS) [deg]" for v in names.values())
             + " | wall [s] (rollsim / LIGGGHTS) |", "|---|---|---|" + "---|" * len(names) + "---|"]
    for r in rows:
        lines.append(f"| {r['mu_r']:g} | {r['seed']} | {r['grains']} | "
                     + " | ".join(f"{r['rollsim_' + q]:.2f} / {r['liggghts_' + q]:.2f}" for q in names)
                     + f" | {r['rollsim_wall_s']:.0f} / {r['liggghts_wall_s']:.0f} |")
    lines += ["", "Means over the seeds with 95 % intervals (Student t); differences rollsim - LIGGGHTS with Welch's "
              "95 % interval (the codes agree at 95 % where it holds 0):", "",
              "| mu_r | quantity | rollsim [deg] | LIGGGHTS [deg] | difference [deg] |", "|---|---|---|---|---|"]
    for mu_r in sorted({r["mu_r"] for r in rows}):
        sub = [r for r in rows if r["mu_r"] == mu_r]
        for q, name in names.items():
            a = [r[f"rollsim_{q}"] for r in sub]
            b = [r[f"liggghts_{q}"] for r in sub]
            ma, _, ha, _ = mean_ci(a)
            mb, _, hb, _ = mean_ci(b)
            d, dh = welch(a, b) if len(sub) > 1 else (ma - mb, math.nan)
            lines.append(f"| {mu_r:g} | {name} | {ma:.2f} ± {ha:.2f} | {mb:.2f} ± {hb:.2f} | {d:+.2f} ± {dh:.2f} |")
    mus = sorted({r["mu_r"] for r in rows})
    if len(mus) == 2:
        lines += ["", f"The rise from mu_r = {mus[0]:g} to {mus[1]:g} (Welch 95 %):", "",
                  "| quantity | rollsim [deg] | LIGGGHTS [deg] |", "|---|---|---|"]
        for q, name in names.items():
            cells = []
            for code in ("rollsim", "liggghts"):
                hi = [r[f"{code}_{q}"] for r in rows if r["mu_r"] == mus[1]]
                lo = [r[f"{code}_{q}"] for r in rows if r["mu_r"] == mus[0]]
                d, dh = welch(hi, lo)
                cells.append(f"{d:+.2f} ± {dh:.2f}")
            lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    if f64:
        lines += float64_lines(rows, *f64)
    doc.write_text("\n".join(lines) + "\n")
    print(f"wrote {doc}")


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--mu-r", type=float, nargs="+", default=[0.1, 0.4])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--doc", type=Path)
    ap.add_argument("--float64-sweep", type=Path, help="a sweep of the case at float64 to set beside LIGGGHTS")
    a = ap.parse_args(argv)
    for mu_r in a.mu_r:
        if not (math.isfinite(mu_r) and 0 <= mu_r <= 1):
            ap.error(f"--mu-r = {mu_r} is not allowed: numbers >= 0 and <= 1")
    rows = []
    for mu_r in a.mu_r:
        for seed in a.seeds:
            row = run_seed(config(seed, mu_r), a.out / f"mu_r={mu_r:g}-seed={seed}")
            print(json.dumps({k: row[k] for k in ("seed", "mu_r", "rollsim_wall_profile_deg", "liggghts_wall_profile_deg",
                                                  "rollsim_wall_s", "liggghts_wall_s")}), flush=True)
            rows.append(row)
    if a.doc:
        f64 = (float64_rows(a.float64_sweep), a.float64_sweep) if a.float64_sweep else None
        write_doc(rows, a.doc, argv, f64)


if __name__ == "__main__":
    main()
