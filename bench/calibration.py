"""Calibration end to end: ``rollsim calibrate`` recovers a known mu_r, from rollsim's own piles and from
LIGGGHTS' piles, and what it costs.

    python bench/calibration.py --out out/calibration [--mu-r 0.15 0.3] [--seeds 6]
                                [--liggghts out/pile-liggghts-4000 | --liggghts-target MU_R=T+-U:N:SOURCE]
                                [--doc docs/calibration.md]
                                [--joint [--second drum lifting roll-off] --joint-doc docs/calibration-joint.md]

1. Targets made by rollsim at known mu_r: an ensemble of ``--seeds`` seeds of the default converged pile
   (``rollsim sweep poured-pile --case rough --grid rolling.mu_r=... --seeds K``, seeds ``--target-seed`` on, which the
   calibration's own runs, from seed 1 on, do not reuse); each target is the ensemble's mean angle, its U the
   ensemble's 95 % half-width (Student t): what a laboratory reporting the mean of K piles would give.
2. For each target, ``rollsim calibrate poured-pile --case rough --target angle_of_repose_deg=T+-U --over
   rolling.mu_r=0.02,0.5 --tolerance 0.02 --budget 10min``: its estimate and 95 % interval against the
   known mu_r, its runs and wall time, and why it stopped.
3. ``--liggghts DIR``: the other code as the truth: the LIGGGHTS angles of a ``bench/liggghts_pile.py``
   comparison (its case and mu_r; its deck and rollsim's pile are the same set-up) as the target, which
   rollsim, at its default speed settings on that case, must recover within its interval;
   ``--liggghts-target 0.1=23.71+-0.84:6:docs/pile-liggghts-fast.md`` takes that ensemble's mean and
   half-width as a page publishes them.
4. ``--joint``: mu and mu_r together from two measurements of the same piles, the angle of repose and the
   2H/D angle (atan of twice the height over the base diameter: it weighs the pile's base, where the grains
   that roll furthest end, more than its flanks): a 3 x 3 design of contact.mu x rolling.mu_r, 2 seeds each
   (``rollsim sweep``), the quadratic surfaces of both quantities, and the joint 95 % region
   (``rollsim/measure/calibration_joint.py``) for the targets of rollsim's own ensemble at mu = 0.5 and the first
   ``--mu-r``; drawn in docs/images/calibration-joint.png, with whether the pair is identifiable.
   ``--second drum lifting roll-off``: the same with another second measurement in place of 2H/D: a second
   laboratory test's (the drum's dynamic angle, the lifting cylinder's angle: the target ensembles of both
   tests, ``--second-seeds`` of the second, at the known pair; the second target as
   SCENE/CASE:QTY=VALUE+-U, each design point run in both tests), or the same piles' count of spheres that
   roll off the base; each by ``rollsim calibrate`` with both targets; docs/images/calibration-joint-TEST.png.

Every step is a command a user would type and is resumable (rerun this script to continue); the page
quotes the commands.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
def bracket(known: float) -> tuple[float, float]:
    """The bracket a user would give around an expected value: 0.4 to 2 times it.  Much wider and the
    local parabola misses a response that flattens this much (over 0.02-0.5 a calibration of 0.15 returned
    0.181, interval 0.164-0.198: docs/calibration.md says so)."""
    return round(max(0.02, 0.4 * known), 4), round(min(0.6, 2.0 * known), 4)
TOLERANCE = 0.02
BUDGET = "10min"
# the rough case's speed settings for the LIGGGHTS case (compare-4000: its pour falls from a fixed cylinder
# higher than the rough case's), in float64 as its calibration on the page was run
FAST = ["time.dt=4e-5", "precision=float64", "settle.ke=1e-9", "settle.hold=0.05", "settle.max_time=2",
        ]


def rollsim(*args) -> None:
    cmd = [sys.executable, "-m", "rollsim", *map(str, args)]
    print("$", " ".join(cmd[2:]), flush=True)
    res = subprocess.run(cmd)
    if res.returncode != 0:
        sys.exit(f"rollsim {args[0]} failed (exit {res.returncode})")


def joint_result(cal_dir: Path, args: list, cmds: list):
    """A two-target calibration run (resumed where it stopped: one finished on its budget goes on when the
    budget has grown, and is read back otherwise), its command recorded: (calibration.json, the surfaces,
    the joint region, the runs' mu and mu_r)."""
    from rollsim.measure import calibration_joint as cj

    rollsim(*args)
    cmds.append(command(*args))
    res = json.loads((cal_dir / "calibration.json").read_text())
    runs = res["each_run"]
    x1, x2 = [r["x"][0] for r in runs], [r["x"][1] for r in runs]
    fit = cj.fit_surfaces(x1, x2, [r["y"] for r in runs])
    return res, fit, cj.region(fit, res["targets"], res["u95"]), x1, x2


def command(*args) -> str:
    return "rollsim " + " ".join(str(a) for a in args)


def mean_u(values) -> tuple[float, float, int]:
    from rollsim.measure.stats import mean_ci

    m, _, h, n = mean_ci(values)
    return m, h, n


def calibrate(out: Path, case: str, sets: list[str], target: float, u: float, known: float) -> tuple[dict, str]:
    lo, hi = bracket(known)
    args = ["calibrate", "poured-pile", "--case", case, *[a for s in sets for a in ("--set", s)],
            "--target", f"angle_of_repose_deg={target:.4f}+-{u:.4f}", "--over", f"rolling.mu_r={lo},{hi}",
            "--tolerance", TOLERANCE, "--budget", BUDGET, "--out", out]
    if not (out / "calibration.json").is_file():
        rollsim(*args)
    return json.loads((out / "calibration.json").read_text()), command(*args)


def row(label, known, res, cmd) -> str:
    lo, hi = res["interval"]
    held = "yes" if lo <= known <= hi else "**no**"
    ends = "" if res["bounded"] else " (an end is the bracket's)"
    floor = f"±{res['lab_floor']:.4f}" if res.get("lab_floor") is not None else "-"
    return (f"| {label} | {known:g} | {res['target']:.2f} ± {res['u95']:.2f} | {res['value']:.4f} | "
            f"[{lo:.4f}, {hi:.4f}] (±{res['half_width']:.4f}){ends} | {floor} | {held} | {res['runs']} | "
            f"{len(res['levels'])} | {res['width_by']} | {res['wall_time_s'] / 60:.1f} | {res['stopping']} |")


JOINT_MU = (0.3, 0.5, 0.7)
JOINT_MUR = (0.05, 0.15, 0.3)
QUANTITIES = ("angle_of_repose_deg", "height_diameter_angle_deg")


def angles_of(d: Path) -> dict:
    """rolling.mu_r -> the finished runs' summaries of a sweep directory."""
    from rollsim.runs.rundir import read_summary

    by = {}
    for p in json.loads((d / "sweep.json").read_text())["points"]:
        s = read_summary(d / "points" / p["id"])
        if s:
            by.setdefault(float(s["config"]["rolling.mu_r"]), []).append(s)
    return by


KNOWN_MU = 0.5  # the targets' contact.mu (the rough case's)


def known_cell(reg, mu_r: float) -> tuple[int, int]:
    """The region grid's (row, column) nearest the known pair (KNOWN_MU, mu_r)."""
    return int(np.argmin(np.abs(reg.g2 - mu_r))), int(np.argmin(np.abs(reg.g1 - KNOWN_MU)))


def region_figure(name: str, fit, reg, targets, x1, x2, mu_r: float, title: str) -> None:
    """docs/images/NAME: the joint region, the targets' level lines, the runs and the known pair."""
    from rollsim.io.output import atomic_path
    from rollsim.io.plots import _plt
    from rollsim.studies.calibrate_joint import draw_region

    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 4.4))
    draw_region(ax, fit, reg, targets, x1, x2, runs_label="runs")
    ax.plot([KNOWN_MU], [mu_r], "r*", ms=10, label="known (%g, %g)" % (KNOWN_MU, mu_r))
    ax.set_xlabel("contact.mu")
    ax.set_ylabel("rolling.mu_r")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(ROOT / "docs" / "images" / name) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def joint(out: Path, a, targets: dict, cmds: list) -> list[str]:
    """Section 4 of the module docstring: the page's lines (and the figure)."""
    from rollsim.measure import calibration_joint as cj

    d = out / "joint"
    sweep = ["sweep", "poured-pile", "--case", "rough", "--grid", "contact.mu=" + ",".join(map(str, JOINT_MU)),
             "--grid", "rolling.mu_r=" + ",".join(map(str, JOINT_MUR)), "--set", "seed=201", "--set",
             "output.frame_interval=0", "--set", "output.render=false", "--seeds", 2, "--out", d]
    rollsim(*sweep)
    cmds.append(command(*sweep))
    from rollsim.runs.rundir import read_summary

    runs = [read_summary(d / "points" / p["id"]) for p in json.loads((d / "sweep.json").read_text())["points"]]
    runs = [s for s in runs if s]
    x1 = [s["config"]["contact.mu"] for s in runs]
    x2 = [s["config"]["rolling.mu_r"] for s in runs]
    y = [[s[q] for q in QUANTITIES] for s in runs]
    fit = cj.fit_surfaces(x1, x2, y)
    mu_r = a.mu_r[0]
    tv = [mean_u([s[q] for s in targets[mu_r]]) for q in QUANTITIES]
    reg = cj.region(fit, [t for t, _, _ in tv], [u for _, u, _ in tv])
    region_figure("calibration-joint.png", fit, reg, [t for t, _, _ in tv], x1, x2, mu_r,
                  "joint 95 % region (green); dashed: each target's level line")
    held = bool(reg.inside[known_cell(reg, mu_r)])

    def iv(v):
        return "reaches the grid's edge" if v is None else f"[{v[0]:.3f}, {v[1]:.3f}]"

    return ["## Two parameters from two measurements", "",
            f"contact.mu and rolling.mu_r together from the angle of repose and the 2H/D angle of the same piles: the "
            f"3 x 3 design above (`{command(*sweep)}`, {len(runs)} runs), a quadratic surface of each quantity with "
            f"its lack of fit as a discrepancy (rms {math.sqrt(fit.delta[0]):.2f} and {math.sqrt(fit.delta[1]):.2f} "
            f"deg), and the joint 95 % region for the targets of rollsim's ensemble at mu = 0.5, mu_r = {mu_r:g} "
            f"({', '.join(f'{q} = {t:.2f} ± {u:.2f}' for q, (t, u, _) in zip(QUANTITIES, tv))}, n = {tv[0][2]}); "
            f"the scatter at one design point {math.sqrt(fit.sigma[0, 0]):.2f} and {math.sqrt(fit.sigma[1, 1]):.2f} deg, "
            f"correlated {fit.sigma[0, 1] / math.sqrt(fit.sigma[0, 0] * fit.sigma[1, 1]):+.2f} within a run.", "",
            "| estimate (mu, mu_r) | mu: simultaneous 95 % | mu_r: simultaneous 95 % | holds the known | identifiable |",
            "|---|---|---|---|---|",
            f"| ({reg.estimate[0]:.3f}, {reg.estimate[1]:.3f}) | {iv(reg.interval1)} | {iv(reg.interval2)} | "
            f"{'yes' if held else '**no**'} | {'yes' if reg.identifiable else '**no**'} |", "",
            "![the joint region](images/calibration-joint.png)", "",
            ("The two measurements pin both parameters: their level lines cross at an angle, and the region is one "
             "patch inside the design's box." if reg.identifiable else
             "The pair is not identifiable from these two measurements over this box: the region reaches its edge "
             "(the level lines of the two quantities run nearly together, so the measurements fix one combination "
             "of mu and mu_r, not each); a measurement that depends on them in other proportions is needed" +
             (": the next section tries others." if a.second else ".")), ""]


# the second measurement of a joint calibration: the scene and case measuring it, its quantity, what it is,
# and the runs' budget (each run is one in both tests: the 18 of the start design, then batches of two; a
# drum run takes 3-5 min, a pile 20 s).  "roll-off" is the same pile's count of spheres that leave the base
SECOND = {"drum": ("drum", "drum", "dynamic_angle_deg", "the drum's dynamic angle (10 rpm)", 24),
          "lifting": ("poured-pile", "lifting-cylinder", "angle_of_repose_deg", "the lifting cylinder's angle", 24),
          "roll-off": ("poured-pile", "rough", "n_removed", "the count of spheres that roll off the base", 60)}
TWO_TEST_TOLERANCE = 0.03


def two_tests(out: Path, a, targets: dict, test: str, cmds: list) -> tuple[str, str, tuple[str, bool]]:
    """Section 4 with a second laboratory test: the target ensembles of both tests at mu = 0.5 and the first
    --mu-r, then ``rollsim calibrate`` with both targets over (contact.mu, rolling.mu_r); the page's row and
    the figure's markdown, and (what it is, whether it identified the known pair)."""
    from rollsim.measure import calibration_joint as cj
    from rollsim.runs.rundir import read_summary
    from rollsim.studies.calibrate_input import measure_label

    scene, case, qty, what, budget = SECOND[test]
    mu_r = a.mu_r[0]
    if (scene, case) == ("poured-pile", "rough"):  # a second measurement of the target piles themselves
        second, prefix = targets[mu_r], ""
    else:
        d = out / f"{test}-targets"
        sweep = ["sweep", scene, "--case", case, "--grid", f"rolling.mu_r={mu_r:g}", "--set", f"seed={a.target_seed}",
                 "--set", "output.frame_interval=0", "--set", "output.render=false", "--seeds", a.second_seeds,
                 "--out", d]
        rollsim(*sweep)
        cmds.append(command(*sweep))
        second = [read_summary(d / "points" / p["id"]) for p in json.loads((d / "sweep.json").read_text())["points"]]
        prefix = f"{scene}/{case}:"
    t1, u1, n1 = mean_u([s["angle_of_repose_deg"] for s in targets[mu_r]])
    t2, u2, n2 = mean_u([s[qty] for s in second if s])
    cal_dir = out / f"joint-{test}"
    args = ["calibrate", "poured-pile", "--case", "rough", "--target", f"angle_of_repose_deg={t1:.4f}+-{u1:.4f}",
            "--target", f"{prefix}{qty}={t2:.4f}+-{u2:.4f}", "--over", "contact.mu=%g,%g" % JOINT_MU[::2],
            "--over", "rolling.mu_r=%g,%g" % JOINT_MUR[::2], "--tolerance", TWO_TEST_TOLERANCE, "--budget",
            budget, "--out", cal_dir]
    res, fit, reg, x1, x2 = joint_result(cal_dir, args, cmds)
    name = f"calibration-joint-{test}.png"
    region_figure(name, fit, reg, res["targets"], x1, x2, mu_r, f"the pile's angle (blue) and {what} (orange)")
    cell = known_cell(reg, mu_r)
    held = bool(reg.inside[cell])
    sd = np.sqrt(np.diag(fit.sigma))
    rho = fit.sigma[0, 1] / (sd[0] * sd[1])

    def iv(v):
        return "reaches the grid's edge" if v is None else f"[{v[0]:.3f}, {v[1]:.3f}] (±{0.5 * (v[1] - v[0]):.3f})"

    row = (f"| {what} = {t2:.2f} ± {u2:.2f} (n = {n2}) | ({reg.estimate[0]:.3f}, {reg.estimate[1]:.3f}) | "
           f"{iv(reg.interval1)} | {iv(reg.interval2)} | {'yes' if held else '**no**'} | "
           f"{'yes' if reg.identifiable else '**no**'} | {sd[0]:.2f}, {sd[1]:.2f} ({rho:+.2f}) | {res['runs']} | "
           f"{res['wall_time_s'] / 60:.0f} | {res['stopping']} |")
    if reg.identifiable and held:
        says = (f"With {what}, the pair is identifiable: the level lines cross, and the region is one patch inside "
                f"the box, mu within ±{0.5 * (reg.interval1[1] - reg.interval1[0]):.3f} and mu_r within "
                f"±{0.5 * (reg.interval2[1] - reg.interval2[0]):.3f}, holding the known pair.")
    elif reg.identifiable:
        says = (f"With {what}, the region is one patch inside the box but does not hold the known pair (Q there "
                f"{reg.q[cell]:.1f} against the "
                f"threshold {reg.threshold:.1f}): the fitted surfaces at the known pair give "
                + " and ".join(f"{v:.2f}" for v in fit.value(KNOWN_MU, mu_r)) + " against the targets "
                + " and ".join(f"{v:.2f}" for v in res["targets"]) + "; no identification to trust.")
    else:
        says = (f"With {what}, the pair is not identifiable over this box: the region reaches its edge, so the two "
                "measurements fix one combination of mu and mu_r, not each.")
    if qty == "n_removed":
        says += (" The count depends on the base (its radius and roughness) and the pour (height, rate) as much as "
                 "on the material: a laboratory using it pours onto the same base the same way and counts (or "
                 "weighs) the grains that leave it.")
    if all("fill_top" in s for s in second if s):  # the lifting cylinder: did the fill's core stand?
        def plateau(ss):
            return sum(s["pile_height"] >= 0.8 * s["fill_top"] for s in ss), len(ss)

        design = [read_summary(cal_dir / "runs" / r["id"] / measure_label(scene, case)) for r in res["each_run"]]
        (a1, b1), (a2, b2) = plateau([s for s in design if s]), plateau([s for s in second if s])
        cut = sum(bool(s.get("truncated_cone")) for s in [*design, *second] if s)
        stood = (f" The lifted fill's core stood as a plateau (the pile's height at least 0.8 of the fill's top, "
                 f"the rest a cone) in {a1} of {b1} design runs and {a2} of {b2} target runs")
        if a1 + a2 == 0 and cut == 0:
            says += stood + " and no pile is a truncated cone (rollsim.measure.repose's top radius): one outcome, a cone."
        else:
            says += (stood + f", {cut} piles are truncated cones: two outcomes, which a smooth surface with normal "
                     "scatter (the region's model) does not describe.")
    return row, f"{says}\n\n![{what}](images/{name})", (what, bool(reg.identifiable and held))


def liggghts_target(text: str) -> tuple[float, float, float, int, str]:
    """MU_R=T+-U:N:SOURCE as (mu_r, T, U, N, SOURCE), or the script stops saying what it takes."""
    try:
        spec, n, source = text.split(":", 2)
        mu_s, tu = spec.split("=")
        t, u = (float(v) for v in tu.split("+-"))
        mu, n = float(mu_s), int(n)
        if not (0 < mu and math.isfinite(t) and 0 < u < math.inf and n >= 2):
            raise ValueError
    except ValueError:
        sys.exit(f"--liggghts-target {text!r}: MU_R=T+-U:N:SOURCE (mu_r > 0, a finite T, 0 < U, N >= 2 piles, "
                 "the page they come from)")
    return mu, t, u, n, source


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--mu-r", type=float, nargs="+", default=[0.15, 0.3])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--target-seed", type=int, default=101, help="the first seed of the targets' ensembles")
    ap.add_argument("--liggghts", type=Path, help="a bench/liggghts_pile.py comparison directory")
    ap.add_argument("--joint", action="store_true", help="also mu and mu_r together from two quantities")
    ap.add_argument("--second", nargs="*", default=[], choices=sorted(SECOND),
                    help="with --joint: also mu and mu_r from the pile's angle and a second laboratory test's")
    ap.add_argument("--second-seeds", type=int, default=6, help="the second test's target ensemble")
    ap.add_argument("--liggghts-target", metavar="MU_R=T+-U:N:SOURCE",
                    help="LIGGGHTS' ensemble as published on a page (its mean, 95 %% half-width, size and the page), "
                         "when its comparison directory is not at hand")
    ap.add_argument("--doc", help="the recoveries' page")
    ap.add_argument("--joint-doc", help="with --joint: the two-parameter page")
    a = ap.parse_args(argv)
    lt = liggghts_target(a.liggghts_target) if a.liggghts_target else None
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    tgt_dir = out / "targets"
    sweep = ["sweep", "poured-pile", "--case", "rough", "--grid", "rolling.mu_r=" + ",".join(f"{m:g}" for m in a.mu_r),
             "--set", f"seed={a.target_seed}", "--set", "output.frame_interval=0", "--set", "output.render=false",
             "--seeds", a.seeds, "--out", tgt_dir]
    rollsim(*sweep)
    targets = angles_of(tgt_dir)
    rows, cmds = [], [command(*sweep)]
    for mu in a.mu_r:
        t, u, n = mean_u([s["angle_of_repose_deg"] for s in targets[mu]])
        res, cmd = calibrate(out / f"recover-{mu:g}", "rough", [], t, u, mu)
        cmds.append(cmd)
        rows.append(row(f"rollsim's own ensemble (n = {n}, seeds {a.target_seed}-{a.target_seed + n - 1})", mu, res,
                        cmd))
    if a.liggghts:
        results = [json.loads(p.read_text()) for p in sorted(a.liggghts.glob("*/result.json"))]
        mus = sorted({r["mu_r"] for r in results})
        first = json.loads(next(a.liggghts.glob("*/liggghts/config.json")).read_text())
        case = "compare-4000" if first.get("pour.count") == 4000 and not first.get("pour.follow") else None
        if case is None:
            sys.exit(f"{a.liggghts}: a compare-4000 comparison expected")
        for mu in mus:
            t, u, n = mean_u([r["liggghts_angle_deg"] for r in results if r["mu_r"] == mu])
            res, cmd = calibrate(out / f"liggghts-{mu:g}", case, FAST, t, u, mu)
            cmds.append(cmd)
            rows.append(row(f"LIGGGHTS' ensemble (`{a.liggghts}`, n = {n}; case {case})", mu, res, cmd))
    if lt:
        mu, t, u, n, source = lt
        res, cmd = calibrate(out / f"liggghts-{mu:g}", "compare-4000", FAST, t, u, mu)
        cmds.append(cmd)
        rows.append(row(f"LIGGGHTS' ensemble ({source}, n = {n}; case compare-4000)", mu, res, cmd))
    joint_cmds = []
    joint_md = joint(out, a, targets, joint_cmds) if a.joint else []
    if a.joint and a.second:
        rows2 = [two_tests(out, a, targets, test, joint_cmds) for test in a.second]
        t1, u1, n1 = mean_u([s["angle_of_repose_deg"] for s in targets[a.mu_r[0]]])
        joint_md += [
            "### With a second measurement", "",
            f"The same box, the pile's angle ({t1:.2f} ± {u1:.2f}, n = {n1}) and a second measurement from "
            f"rollsim's ensembles at mu = 0.5, mu_r = {a.mu_r[0]:g}: another laboratory test's quantity (named by its "
            "scene and case, `SCENE/CASE:QTY=VALUE+-U`; each design point run in both tests with one seed), or the "
            "same piles' count of spheres that roll off the base. Each row is one `rollsim calibrate` with both "
            "targets: its 3 x 3 start design, then in each batch a run at the region's point farthest from every "
            "run (while one is more than an eighth of the box away) and the runs that shrink the joint region most, "
            f"until both half-widths are {TWO_TEST_TOLERANCE} or its budget of runs is spent; the surfaces' lack of "
            "fit enters the region as a discrepancy (rollsim/measure/calibration_joint.py). \"scatter\": each quantity's "
            "run-to-run standard deviation at one design point (deg; spheres for the count), and their correlation "
            "within a run.", "",
            "| second measurement's target | estimate (mu, mu_r) | mu: simultaneous 95 % | mu_r: simultaneous 95 % | "
            "holds the known | identifiable | scatter | runs | wall [min] | stopped on |",
            "|---|---|---|---|---|---|---|---|---|---|", *[r for r, _, _ in rows2], "", *[x for _, f, _ in rows2 for x in (f, "")]]
        found = [w for _, _, (w, ok) in rows2 if ok]
        joint_md.append(
            f"Of these second measurements, {', '.join(found)} identif{'ies' if len(found) == 1 else 'y'} mu and mu_r "
            "at the known pair." if found else
            "None of these second measurements identifies mu and mu_r at the known pair: each fixes a combination "
            "of them (a band across the box), and a bounded interval of one key, where the table gives one, is the "
            "most it pins.  What is left is mu measured directly (the grains sliding on a plate of their own "
            "material) and mu_r calibrated alone from the pile ([calibration](calibration.md)); the closed drum's "
            "wall view beside the pile is on [identification](identification.md).")
    this = "python bench/calibration.py " + " ".join(sys.argv[1:] if argv is None else argv)
    md = [f"# Calibration: known mu_r recovered (`{this}`)", "",
          "A target angle made at a known mu_r, with its own 95 % half-width as the laboratory's U, handed to "
          "`rollsim calibrate`, which must return an interval holding the known value. Each calibration "
          "(rollsim/studies/calibrate.py: a test-inversion interval that holds on any monotone response) "
          "starts from 2 seeds at the ends and the middle of its bracket (0.4 to 2 times the known value, as a "
          f"user brackets an expectation), adds levels where the interval's ends are undecided, and stops at a "
          f"half-width of {TOLERANCE} or after {BUDGET} of wall time on this 2-core machine (two runs at a "
          "time). \"levels\": the distinct mu_r it ran; \"width set by\": what limits the interval.", "",
          "The commands:", "", *[f"    {c}" for c in cmds], "",
          "| target from | known mu_r | target T ± U [deg] | calibrated mu_r | 95 % interval | U alone allows | "
          "holds the known | runs | levels | width set by | wall [min] | stopped on |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|",
          *rows, "",
          "\"U alone allows\": the half-width the target's U leaves even with exact simulations, U / |d angle / "
          "d mu_r| at the estimate (`lab_floor` in calibration.json): no number of runs gets below it, and it "
          "grows where the angle flattens.", "",
          "Two parameters (mu with mu_r) from two measurements: [calibration-joint](calibration-joint.md)."]
    text = "\n".join(md)
    print(text)
    from rollsim.io.output import write_text

    if a.doc:
        write_text(ROOT / a.doc if not Path(a.doc).is_absolute() else a.doc, text)
    if a.joint and a.joint_doc:
        jm = [f"# Calibration: mu and mu_r together (`{this}`)", "",
              "The commands (the targets' ensemble as on [calibration](calibration.md)):", "",
              *[f"    {c}" for c in joint_cmds], "", *joint_md]
        write_text(ROOT / a.joint_doc if not Path(a.joint_doc).is_absolute() else a.joint_doc, "\n".join(jm))


if __name__ == "__main__":
    main()
