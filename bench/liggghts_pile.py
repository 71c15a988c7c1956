"""The poured pile side by side in rollsim and LIGGGHTS 3.8, as ensembles, from one scene configuration.

    python bench/liggghts_pile.py --case compare-4000 --mu-r 0.1 0.4 --seeds 1 2 3 --out out/peer

For each mu_r and seed it resolves the rollsim configuration, writes the LIGGGHTS input deck
generated from it (DIR/mu_r=X-seed=K/liggghts/in.pile), and runs LIGGGHTS (`liggghts`, one serial
process, in the background) and rollsim (one thread, in this process) at the same time, one core
each, so that both see the same machine load.  Both final piles are measured with the same
angle-of-repose code (rollsim.measure.repose).  A finished point keeps its result.json and is not rerun
(rerun the command to continue a comparison cut short).  DIR/comparison.md gives every run and, per
mu_r, each code's mean angle and height with their 95 % confidence half-widths (Student t) and the
difference of the means with its 95 % interval (Welch): the codes agree at 95 % where that interval
holds 0.

Same physics in both: linear spring-dashpot with absolute damping (hooke/stiffness,
absolute_damping on: gamman_abs = c_n, gammat_abs = c_t; ``limitForce on``: no tension, as rollsim's
pile), or with ``--set contact.model=hertz`` Hertz-Mindlin from E, nu and e (``model hertz``, Tsuji
damping, ``limitForce on``), tangential history, EPSD rolling friction (LIGGGHTS `epsd`: k_r = 2.25
k_n mu_r^2 R*^2 with k_n the normal stiffness at the current overlap, damping eta_r 2 sqrt(I_r k_r)
below the cap), the same damping per pair (the base particles are atom type 2 with the grains'
properties; a flat floor is a wall/gran of its own type 2), the same dt, particles, pour rate,
cylinder and initial speed, and the same simulated time.  With the linear law the frozen base spheres
are 1e9 times denser than the grains: their mass enters only LIGGGHTS' epsd rolling inertia, which
then is rollsim's (a fixed sphere adds nothing: I_r = 1.4 m R^2 of the grain); with Hertz their mass
also sets the Tsuji damping, as in rollsim, so they keep the grains' density.  ``--liggghts-tension``
and ``--liggghts-light-base`` leave LIGGGHTS' own behaviour in place instead, to measure what each
changes; ``--other-deck DIR`` sets such a comparison's ensembles of both codes beside this one's
(bench/liggghts_contact.py shows the same terms on single contacts). The pour: LIGGGHTS inserts at
random positions (insert/rate/region, overlap-checked Monte Carlo), rollsim likewise with
``pour.sites = random`` (case compare-4000) or on its default jittered lattice. Differences that
remain: LIGGGHTS applies tangential damping only while sticking and checks Coulomb on the spring
force alone, rollsim caps the spring+dashpot trial force (kernels/contact_law.py; the pile has no
tangential dashpot); LIGGGHTS keeps the rolling torque unrotated and projects the shear spring
without keeping its length, rollsim rotates both onto the tangent plane.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple


from pile_mu_r import add_sweep_args, write_markdown  # bench/ is the script's folder, so it is on sys.path
from rollsim.engine.flags import is_moving
from rollsim.io.output import write_csv
from rollsim.io.pilefile import read_pile
from rollsim.params import resolve
from rollsim.measure.repose import angle_of_repose
from rollsim.scenes import poured_pile as pp
from rollsim.scenes.pile.setup import hex_layer
from rollsim.measure.stats import mean_ci
from rollsim.studies.liggghts import BASE_DENSITY_FACTOR, hertz_fixes, linear_constants, material_fixes, start_deck
from rollsim.studies.pile_size import welch


# LIGGGHTS wants large primes as random seeds; rollsim's seed k picks the k-th triple
PRIMES = [15485863, 15485867, 32452843, 32452867, 49979687, 49979693, 67867967, 67867979, 86028121, 86028157,
          104395301, 104395303, 122949823, 122949829, 141650939, 141650963, 160481183, 160481219]


class DeckOptions(NamedTuple):
    """Where the deck may leave LIGGGHTS' own defaults in place of rollsim's physics (to measure them).

    tension     the linear law without ``limitForce on``: LIGGGHTS' normal force k_n d - c_n v_n may pull
                at the end of a contact, and its Coulomb and rolling limits take |F_n|; rollsim's pile
                clips F_n at zero
    light_base  the frozen base spheres of the grains' density: LIGGGHTS' epsd rolling inertia of a
                grain-base contact is then 0.7 m R^2 (both masses), its rolling dashpot 1/sqrt(2) of
                rollsim's, whose fixed sphere adds nothing (1.4 m R^2); by default, with the linear law,
                the base is BASE_DENSITY_FACTOR times denser (its mass enters nothing else there)
    skin        LIGGGHTS' neighbour skin in grain radii (``neighbor S bin``; 0.2 by default, as rollsim's
                builder), so that each code may run at its fastest skin: the skin changes which pairs
                the lists hold, not the forces
    """

    tension: bool = False
    light_base: bool = False
    skin: float = 0.2

    @staticmethod
    def of(point: Path) -> "DeckOptions":
        """The options a point's deck was written with (read from its in.pile and base.data)."""
        text = (point / "liggghts" / "in.pile").read_text()
        rho = float(re.search(r"density constant (\S+)", text).group(1))
        base = point / "liggghts" / "base.data"
        light = True
        if base.exists():
            atoms = base.read_text().split("Atoms", 1)[1].split()
            light = math.isclose(float(atoms[3]), rho)
        r0 = float(re.search(r"radius constant (\S+)", text).group(1))
        skin = float(re.search(r"^neighbor (\S+) bin", text, re.M).group(1)) / r0
        return DeckOptions(tension="hooke/stiffness" in text and "limitForce on" not in text, light_base=light,
                           skin=round(skin, 6))

    def label(self) -> str:
        return (("tension (no limitForce)" if self.tension else "limitForce on") + ", "
                + ("base of the grains' density" if self.light_base else "base 1e9 x denser")
                + (f", skin {self.skin:g} r" if self.skin != 0.2 else ""))


def deck(cfg: dict, workdir: Path, opts: DeckOptions = DeckOptions()) -> Path:
    """Write in.pile (and base.data for a rough base) for LIGGGHTS from a resolved pile configuration
    (``DeckOptions``: the LIGGGHTS defaults left in place, to measure them)."""
    workdir.mkdir(parents=True, exist_ok=True)
    r0 = cfg["particles.radius"]
    rho = cfg["particles.density"]
    kn, kt, cn_pp, cn_w = linear_constants(cfg)
    rough = cfg["base.kind"] == "rough"
    cn_2 = cn_pp if rough else cn_w  # type 2 = base particles (pair) or the floor wall
    ct = cfg["contact.ct_over_cn"]
    mu, mu_r, eta_r = cfg["contact.mu"], cfg["rolling.mu_r"], cfg["rolling.eta_r"]
    if cfg["rolling.model"] not in ("epsd",) and mu_r > 0:
        raise SystemExit("the LIGGGHTS deck supports rolling.model = epsd (or mu_r = 0)")
    rb = cfg["base.radius"]
    dt = cfg["time.dt"]
    z_ins = cfg["pour.z"]
    hc = cfg["pour.height"]
    n = cfg["pour.count"]
    every = max(1, int(round(cfg["pour.interval"] / dt)))
    pour_time = n / cfg["pour.rate"]
    total = pour_time + cfg["settle.max_time"]
    steps = int(round(total / dt))
    lo = (-rb - 4 * r0, -rb - 4 * r0, -0.02) if rough else (-rb, -rb, -4 * r0)
    hi = (rb + 4 * r0, rb + 4 * r0, z_ins + hc + 0.05)
    rolling = "rolling_friction epsd" if mu_r > 0 else "rolling_friction off"
    if cfg["contact.model"] == "hertz":
        law, law_opts = "hertz", " limitForce on"  # rollsim's Hertz law has no tension
        fixes = hertz_fixes(cfg["material.youngs_modulus"], cfg["material.poisson_ratio"], cfg["contact.restitution"],
                            mu, mu_r, eta_r)
    else:
        law, law_opts = "hooke/stiffness", " absolute_damping on" + ("" if opts.tension else " limitForce on")
        fixes = material_fixes(kn, kt, (cn_pp, cn_2, cn_2), (ct * cn_pp, ct * cn_2, ct * cn_2), mu, mu_r, eta_r)
    k = (3 * cfg["seed"]) % (len(PRIMES) - 2)
    seed_tpl, seed_dist, seed_ins = PRIMES[k], PRIMES[k + 1], PRIMES[k + 2]

    lines = [
        "# generated by bench/liggghts_pile.py from the rollsim configuration in config.json",
        "atom_style granular",
        "atom_modify map array",
        "boundary f f f",
        "newton off",
        "communicate single vel yes",
        "units si",
        f"region domain block {lo[0]} {hi[0]} {lo[1]} {hi[1]} {lo[2]} {hi[2]} units box",
    ]
    if rough:
        base = hex_layer(rb, r0)
        data = ["LIGGGHTS data file: rough base", "", f"{len(base)} atoms", "2 atom types", "",
                f"{lo[0]} {hi[0]} xlo xhi", f"{lo[1]} {hi[1]} ylo yhi", f"{lo[2]} {hi[2]} zlo zhi", "", "Atoms", ""]
        heavy = cfg["contact.model"] != "hertz" and not opts.light_base  # Hertz: m* enters Tsuji's damping
        rho_b = rho * BASE_DENSITY_FACTOR if heavy else rho
        data += [f"{k + 1} 2 {2 * r0:.10g} {rho_b:.10g} {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}" for k, p in enumerate(base)]
        (workdir / "base.data").write_text("\n".join(data) + "\n")
        lines.append("read_data base.data")
    else:
        lines.append("create_box 2 domain")
    lines += [
        f"neighbor {opts.skin * r0:.10g} bin",
        "neigh_modify delay 0 every 1 check yes",
        *fixes,
        f"pair_style gran model {law} tangential history {rolling}{law_opts}",
        "pair_coeff * *",
        f"timestep {dt:.10g}",
        "fix gravi all gravity 9.81 vector 0.0 0.0 -1.0",
    ]
    if rough:
        lines += ["group base type 2", "fix freeze base freeze"]
    else:
        lines.append(f"fix floor all wall/gran model {law} tangential history {rolling}{law_opts} "
                     "primitive type 2 zplane 0.0")
    lines += [
        f"fix pts all particletemplate/sphere {seed_tpl} atom_type 1 density constant {rho:.10g} radius constant "
        f"{r0:.10g}",
        f"fix pdd all particledistribution/discrete {seed_dist} 1 pts 1.0",
        f"region ins cylinder z 0 0 {cfg['pour.radius'] - r0:.10g} {z_ins + r0:.10g} {z_ins + hc - r0:.10g} units box",
        f"fix ins all insert/rate/region seed {seed_ins} distributiontemplate pdd nparticles {n} "
        f"particlerate {cfg['pour.rate']:.10g} insert_every {every} overlapcheck yes "
        f"vel constant 0.0 0.0 {-cfg['pour.speed']:.10g} region ins ntry_mc 10000",
        "fix integr all nve/sphere",
        "thermo 10000",
        "thermo_modify lost ignore norm no",
        f"run {steps}",
        "write_dump all custom final.dump id type radius x y z vx vy vz",
    ]
    path = workdir / "in.pile"
    path.write_text("\n".join(lines) + "\n")
    (workdir / "config.json").write_text(json.dumps(cfg, indent=1))
    return path


def ran_config(point: Path) -> dict:
    """The rollsim configuration a point ran with (its liggghts/config.json), a key it predates at its default."""
    return {q.key: q.default for q in pp.PARAMS} | json.loads((point / "liggghts" / "config.json").read_text())


def estimators(rep, prefix: str) -> dict:
    """The angle report's four estimates (sector fits, their scatter, 2H/D, silhouette) and height."""
    return {f"{prefix}_angle_deg": rep.angle_deg, f"{prefix}_sector_std_deg": rep.sector_std_deg,
            f"{prefix}_height_m": rep.height, f"{prefix}_hd_angle_deg": rep.height_diameter_angle_deg,
            f"{prefix}_silhouette_deg": rep.silhouette_angle_deg}


def run_point(cfg: dict, d: Path, opts: DeckOptions = DeckOptions(), check_config: bool = True,
              ours: dict | None = None) -> dict:
    """One seed of one mu_r in both codes at once (LIGGGHTS in the background, rollsim here), or the
    result.json a previous invocation left (refused where that point's deck is not the one this
    configuration writes now: a changed deck must go to another DIR).  Both final piles stay in the
    point's folder (liggghts/final.dump; rollsim/final.csv: x, y, z, r of the grains), for
    ``rollsim angle``.  ``ours``: rollsim's own configuration where it differs from the deck's
    (``--rollsim-set``; kept in rollsim/config.json)."""
    res = d / "result.json"
    wd = d / "liggghts"
    if res.exists():
        def files(folder: Path):
            return [(folder / f).read_text() if (folder / f).exists() else None for f in ("in.pile", "base.data")]
        with tempfile.TemporaryDirectory() as tmp:
            deck(cfg, Path(tmp), opts)
            now = files(Path(tmp))
        if files(wd) != now:
            raise SystemExit(f"{d} was run with another LIGGGHTS deck than this configuration writes now "
                             f"(compare {wd / 'in.pile'} with a fresh one): give another --out")
        ran = ran_config(d)
        own = d / "rollsim" / "config.json"
        # a key the saved configuration predates ran at its default
        saved = {q.key: q.default for q in pp.PARAMS} | json.loads(own.read_text()) if own.exists() else None
        if check_config and ours is not None and saved != ours:
            raise SystemExit(f"{d} was run with other rollsim settings than --rollsim-set gives: give another --out")
        if check_config and ran != cfg:
            keys = sorted(k for k in set(ran) | set(cfg) if ran.get(k) != cfg.get(k))
            raise SystemExit(f"{d} was run with another rollsim configuration ({', '.join(keys)}): give another --out")
        return json.loads(res.read_text())
    deck(cfg, wd, opts)
    lg = start_deck(wd, "in.pile")
    try:
        t0 = time.perf_counter()
        summary, rep, solver = pp.simulate(ours or cfg)
        t_r = time.perf_counter() - t0
        t_l = lg.wait()
    except BaseException:
        lg.kill()
        raise
    moving = is_moving(solver.state.particle_flags.numpy())
    x = solver.state.particle_x.numpy().astype(float)[moving]
    (d / "rollsim").mkdir(parents=True, exist_ok=True)
    if ours is not None:
        (d / "rollsim" / "config.json").write_text(json.dumps(ours, indent=1))
    write_csv(d / "rollsim" / "final.csv", {"x": x[:, 0], "y": x[:, 1], "z": x[:, 2],
                                            "r": solver.model.radius_np[moving]})
    dump = read_pile(wd / "final.dump")
    grains = dump.type == 1
    z0 = 0.0 if cfg["base.kind"] == "flat" else 2 * cfg["particles.radius"]
    rep_l = angle_of_repose(dump.x[grains], dump.radius[grains], z0=z0)
    row = {
        "mu_r": cfg["rolling.mu_r"], "seed": cfg["seed"], "contact_model": cfg["contact.model"],
        "liggghts_tension": opts.tension, "liggghts_light_base": opts.light_base,
        **estimators(rep, "rollsim"), "rollsim_kept": summary["n_in_pile"], "rollsim_wall_s": t_r,
        **estimators(rep_l, "liggghts"), "liggghts_kept": int(grains.sum()), "liggghts_wall_s": t_l,
        "sim_time": summary["sim_time"], "steps": summary["steps"],
    }
    tmp = res.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(row, indent=1))
    tmp.replace(res)  # a point is finished only once its result is whole
    return row


def compared(a: list[float], b: list[float]) -> tuple[int, str, str, str, str]:
    """Two ensembles of angles and their difference: (n of a, 'mean ± 95 % half-width' of a and of b, the
    difference of the means ± its 95 % interval (Welch), and "agree" where that holds 0, else "differ")."""
    (ma, _, ha, n), (mb, _, hb, _) = mean_ci(a), mean_ci(b)
    d, dh = welch(a, b)
    verdict = "–" if not math.isfinite(dh) else ("agree" if abs(d) <= dh else "differ")
    return n, f"{ma:.2f} ± {ha:.2f}", f"{mb:.2f} ± {hb:.2f}", f"{d:+.2f} ± {dh:.2f}", verdict


def ensemble(rows, mu_r, code: str, key: str) -> tuple[float, float, int]:
    """(mean, 95 % half-width, n) of one code's quantity over the seeds of one mu_r."""
    m, _, hw, n = mean_ci([r[f"{code}_{key}"] for r in rows if r["mu_r"] == mu_r])
    return m, hw, n


def ensemble_table(rows, mus) -> list[str]:
    md = ["| mu_r | n (ours / LIGGGHTS) | rollsim angle [deg] | LIGGGHTS angle [deg] | difference [deg] (Welch 95 %) | "
          "at 95 % | rollsim height [mm] | LIGGGHTS height [mm] | height difference [mm] | "
          "total wall ours / LIGGGHTS [s] | ratio |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for mu_r in mus:
        sel = [r for r in rows if r["mu_r"] == mu_r]
        if not sel:
            continue
        n, ra, la, d, verdict = compared([r["rollsim_angle_deg"] for r in sel], [r["liggghts_angle_deg"] for r in sel])
        hr, hrh, _ = ensemble(sel, mu_r, "rollsim", "height_m")
        hl, hlh, _ = ensemble(sel, mu_r, "liggghts", "height_m")
        hd, hdh = welch([r["rollsim_height_m"] for r in sel], [r["liggghts_height_m"] for r in sel])
        tw_r, tw_l = sum(r["rollsim_wall_s"] for r in sel), sum(r["liggghts_wall_s"] for r in sel)
        md.append(f"| {mu_r:g} | {n} / {n} | {ra} | {la} | {d} | "
                  f"{verdict} | {hr * 1e3:.1f} ± {hrh * 1e3:.1f} | {hl * 1e3:.1f} ± {hlh * 1e3:.1f} | "
                  f"{hd * 1e3:+.1f} ± {hdh * 1e3:.1f} | {tw_r:.0f} / {tw_l:.0f} | {tw_r / tw_l:.2f} |")
    return md


ESTIMATORS = [("hd_angle_deg", "height and base, atan(2H/D)"), ("silhouette_deg", "side-view silhouette")]


def estimator_table(rows, mus) -> list[str]:
    """Per mu_r and estimator (besides the sector fits): both codes' means and the Welch difference, over the
    seeds whose result.json has it."""
    md = ["| mu_r | estimator | n | rollsim [deg] | LIGGGHTS [deg] | difference [deg] (Welch 95 %) | at 95 % |",
          "|---|---|---|---|---|---|---|"]
    for mu_r in mus:
        for key, label in ESTIMATORS:
            sel = [r for r in rows if r["mu_r"] == mu_r and f"rollsim_{key}" in r]
            if not sel:
                continue
            n, ra, la, d, verdict = compared([r[f"rollsim_{key}"] for r in sel], [r[f"liggghts_{key}"] for r in sel])
            md.append(f"| {mu_r:g} | {label} | {n} | {ra} | {la} | {d} | {verdict} |")
    return md


def rollsim_settings(point: Path, cfg: dict) -> str:
    """The rollsim settings a point ran with that differ from ``cfg`` (a key it predates at its default)."""
    ran = ran_config(point)
    diff = [f"{k} = {ran[k]}" for k in sorted(ran) if k not in ("seed", "rolling.mu_r") and ran[k] != cfg.get(k)]
    return ", ".join(diff) or "the same"


def other_runs(rows, others: dict, mus, opts: DeckOptions) -> list[str]:
    """This page's runs against another comparison's on the same seeds (others: {folder: (DeckOptions,
    rollsim settings that differ, rows)}): each code's ensemble there and here, with the Welch difference,
    or, for rollsim, "bitwise the same" where its runs did not change."""
    def diff(a, b):
        n, ma, mb, d, verdict = compared(a, b)
        return n, f"{ma} | {mb} | {d} ({verdict})"

    md = [f"Against other comparisons of the same case and seeds: what each change of the LIGGGHTS deck (this page: "
          f"{opts.label()}) or of rollsim's settings moves in each code's angle (this page first, then the other).", "",
          "| mu_r | other comparison: LIGGGHTS deck; rollsim settings | n | LIGGGHTS here | there | difference [deg] "
          "(Welch 95 %) | rollsim here | there | difference [deg] (Welch 95 %) |", "|---|---|---|---|---|---|---|---|---|"]
    for mu_r in mus:
        for folder, (o_opts, settings, o_rows) in others.items():
            pairs = [(r, o) for r in rows for o in o_rows if r["mu_r"] == o["mu_r"] == mu_r and r["seed"] == o["seed"]]
            if not pairs:
                continue
            n, lig = diff([r["liggghts_angle_deg"] for r, _ in pairs], [o["liggghts_angle_deg"] for _, o in pairs])
            if all(r["rollsim_angle_deg"] == o["rollsim_angle_deg"] and r["rollsim_height_m"] == o["rollsim_height_m"]
                   for r, o in pairs):
                ours = "bitwise the same runs | | "
            else:
                ours = diff([r["rollsim_angle_deg"] for r, _ in pairs], [o["rollsim_angle_deg"] for _, o in pairs])[1]
            md.append(f"| {mu_r:g} | `{folder}`: {o_opts.label()}; rollsim {settings} | {n} | {lig} | {ours} |")
    return md + [""]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_sweep_args(ap, case="compare-4000")
    ap.add_argument("--liggghts-tension", action="store_true",
                    help="the linear law without limitForce in LIGGGHTS (its default: the damped normal force "
                         "may pull), to measure what that changes; rollsim's pile never pulls")
    ap.add_argument("--liggghts-light-base", action="store_true",
                    help="the frozen base spheres of the grains' density in LIGGGHTS, so that its epsd rolling "
                         "inertia counts their mass (rollsim's fixed spheres add none), to measure what that changes")
    ap.add_argument("--liggghts-skin", type=float, default=0.2, metavar="S",
                    help="LIGGGHTS' neighbour skin in grain radii (default 0.2): its fastest skin may not be "
                         "rollsim's")
    ap.add_argument("--other-deck", metavar="DIR", action="append", default=[],
                    help="a comparison of the same case and seeds run with another LIGGGHTS deck or other rollsim "
                         "settings (read from its files): nothing is run there; the page sets both codes' ensembles "
                         "beside this one's (repeatable)")
    ap.add_argument("--rollsim-set", metavar="KEY=VALUE", action="append", default=[],
                    help="a setting for rollsim only (its own time step, precision, settling, sleep), the deck keeps "
                         "LIGGGHTS at the case's: the two codes each at their own settings, on the same pile "
                         "(repeatable)")
    a = ap.parse_args(argv)
    if not (0.0 < a.liggghts_skin <= 10.0):
        sys.exit(f"--liggghts-skin {a.liggghts_skin:g}: a skin in grain radii, > 0 and <= 10")
    opts = DeckOptions(tension=a.liggghts_tension, light_base=a.liggghts_light_base, skin=a.liggghts_skin)
    if shutil.which("liggghts") is None:
        sys.exit("liggghts is not on PATH (apt-get install liggghts)")
    out = Path(a.out)
    rows, others = [], {}
    for mu_r, seed in [(m, s) for m in a.mu_r for s in a.seeds]:
        cfg = resolve(pp.PARAMS, pp.CASES, a.case, sets=a.set + [f"rolling.mu_r={mu_r}", f"seed={seed}",
                                                                    "output.render=false", "output.frame_interval=0"])
        ours = resolve(pp.PARAMS, pp.CASES, a.case, sets=a.set + a.rollsim_set + [
            f"rolling.mu_r={mu_r}", f"seed={seed}", "output.render=false", "output.frame_interval=0"]) \
            if a.rollsim_set else None
        name = f"mu_r={mu_r:g}-seed={seed}"
        rows.append(run_point(cfg, out / name, opts, ours=ours))
        print(json.dumps(rows[-1]), flush=True)
        for folder in a.other_deck:
            point = Path(folder) / name
            if (point / "result.json").exists():  # read back and checked against its own deck; nothing runs
                o_opts = DeckOptions.of(point)
                entry = others.setdefault(folder, (o_opts, rollsim_settings(point, cfg), []))
                entry[2].append(run_point(cfg, point, o_opts, check_config=False))
    out.mkdir(parents=True, exist_ok=True)
    (out / "comparison.json").write_text(json.dumps(rows, indent=1))
    law = ("Hertz-Mindlin (E = {:g} Pa, nu = {:g}, e = {:g}; LIGGGHTS `model hertz tangential history limitForce on`)"
           .format(cfg["material.youngs_modulus"], cfg["material.poisson_ratio"], cfg["contact.restitution"])
           if cfg["contact.model"] == "hertz" else
           "linear spring-dashpot (LIGGGHTS `model hooke/stiffness tangential history absolute_damping on{}`)".format(
               "" if opts.tension else " limitForce on") + (
               "; in LIGGGHTS without limitForce (its default): its normal force may pull at the end of a contact, "
               "rollsim's does not" if opts.tension else ": no tension in either code") + (
               "; LIGGGHTS' frozen base spheres of the grains' density (its epsd rolling inertia of a grain-base contact "
               "0.7 m R^2, rollsim's 1.4 m R^2)" if opts.light_base else
               "; LIGGGHTS' frozen base spheres 1e9 times denser, so that its epsd rolling inertia of a grain-base "
               "contact is rollsim's, 1.4 m R^2"))
    md = [f"# Poured pile: rollsim vs LIGGGHTS 3.8 (`{' '.join(['python bench/liggghts_pile.py'] + sys.argv[1:])}`)",
          "", f"Case `{a.case}` ({pp.CASES[a.case].description}); {cfg['pour.count']} spheres of r = "
          f"{cfg['particles.radius'] * 1e3:g} mm; {law}, rolling `epsd` (eta_r = {cfg['rolling.eta_r']:g}); dt = "
          f"{cfg['time.dt']:g} s. Same particles, law, dt, pour and simulated time in both codes; each seed runs "
          "both at once on this 2-core machine, one core each; angles from rollsim.measure.repose for both "
          "(the sector fits of the free surface).", "",
          *([f"rollsim at its own settings, the deck's otherwise: {', '.join(f'`{x}`' for x in a.rollsim_set)} "
             "(LIGGGHTS keeps the case's dt and exactly its settling time; rollsim stops on its settling criterion)",
             ""] if a.rollsim_set else []),
          "Per mu_r: each code's mean over the seeds ± 95 % confidence half-width (Student t), and the difference "
          "of the means with its 95 % interval (Welch); \"agree\" where that interval holds 0.", "",
          *ensemble_table(rows, a.mu_r), "",
          "The same piles by the other two estimators of rollsim.measure.repose (both codes' final piles are kept in "
          "each point's folder, for `rollsim angle`):", "", *estimator_table(rows, a.mu_r), "",
          *(other_runs(rows, others, a.mu_r, opts) if others else []),
          "Every run:", "",
          "| mu_r | seed | rollsim angle [deg] | ± sectors | LIGGGHTS angle [deg] | ± sectors | difference | "
          "rollsim height [mm] | LIGGGHTS height [mm] | kept (ours / LIGGGHTS) | wall time ours / LIGGGHTS [s] | "
          "ratio |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['mu_r']:g} | {r['seed']} | {r['rollsim_angle_deg']:.1f} | {r['rollsim_sector_std_deg']:.1f} | "
                  f"{r['liggghts_angle_deg']:.1f} | {r['liggghts_sector_std_deg']:.1f} | "
                  f"{r['rollsim_angle_deg'] - r['liggghts_angle_deg']:+.1f} | {r['rollsim_height_m'] * 1e3:.1f} | "
                  f"{r['liggghts_height_m'] * 1e3:.1f} | {r['rollsim_kept']} / {r['liggghts_kept']} | "
                  f"{r['rollsim_wall_s']:.0f} / {r['liggghts_wall_s']:.0f} | "
                  f"{r['rollsim_wall_s'] / r['liggghts_wall_s']:.2f} |")
    write_markdown(md, out / "comparison.md", a.doc)


if __name__ == "__main__":
    main()
