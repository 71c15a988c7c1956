"""mu and mu_r identified from two laboratory tests (docs/identification.md): the poured pile's angle and
the closed drum's wall-view angle, at known pairs.

    python bench/identify.py --out out/identify --doc docs/identification.md [--pairs 0.5,0.15 0.3,0.3]

For each known pair (contact.mu, rolling.mu_r):

1. the targets, made by rollsim at that pair as a laboratory reports its tests: the poured pile's angle
   (``poured-pile --case rough``, 12 seeds) and the closed drum's dynamic angle in its wall view (``drum
   --case closed``: what a camera sees through the glass end, 6 seeds), each the ensemble's mean with its
   95 % half-width (Student t) as U; seeds from ``--target-seed`` on, which the calibration's own runs (from
   seed 1) do not reuse;
2. ``rollsim calibrate poured-pile --case rough --target angle_of_repose_deg=T1+-U1 --target
   drum/closed:dynamic_angle_deg=T2+-U2 --over contact.mu=0.2,0.7 --over rolling.mu_r=0.05,0.4 --tolerance
   0.03 --budget 32``: each design point run in both tests with the same values and seed, the polynomial
   surfaces of both quantities (the cubic once the design carries it), their lack of fit as a discrepancy,
   runs where the region has none (its probes), and the joint 95 % region (``rollsim/measure/calibration_joint.py``);
3. the estimate and the simultaneous 95 % intervals against the known pair, whether the pair is
   identifiable (the region one patch inside the box), the runs and the wall time.

Every step is a command a user would type and is resumable (rerun this script to continue); the page
quotes the commands.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from calibration import command, joint_result, mean_u, rollsim  # noqa: E402  (bench/ holds both scripts)

ROOT = Path(__file__).resolve().parents[1]
BOX = (("contact.mu", 0.2, 0.7), ("rolling.mu_r", 0.05, 0.4))
PILE_SEEDS, DRUM_SEEDS = 12, 6
TOLERANCE, BUDGET = 0.03, 32
QUIET = ["--set", "output.frame_interval=0", "--set", "output.render=false"]


def pair_of(text: str) -> tuple[float, float]:
    try:
        mu, mu_r = (float(v) for v in text.split(","))
    except ValueError:
        sys.exit(f"--pairs {text!r}: MU,MU_R (two numbers)")
    (_, lo1, hi1), (_, lo2, hi2) = BOX
    if not (lo1 < mu < hi1 and lo2 < mu_r < hi2):
        sys.exit(f"--pairs {text!r}: inside the box contact.mu {lo1}-{hi1}, rolling.mu_r {lo2}-{hi2}")
    return mu, mu_r


def summaries(d: Path) -> list[dict]:
    from rollsim.runs.rundir import read_summary

    return [s for p in json.loads((d / "sweep.json").read_text())["points"]
            if (s := read_summary(d / "points" / p["id"]))]


def identify(out: Path, mu: float, mu_r: float, seed: int, cmds: list) -> tuple[str, str, str, dict]:
    """One known pair: its targets, the calibration, the page's rows (the result, the slopes), its figure's
    markdown and what it found (identified: the region one patch holding the known pair; cross: the level
    lines' angle)."""
    d = out / f"mu={mu:g}-mu_r={mu_r:g}"
    known = ["--set", f"contact.mu={mu:g}", "--set", f"rolling.mu_r={mu_r:g}", "--set", f"seed={seed}"]
    targets = []
    for scene, case, n, qty in (("poured-pile", "rough", PILE_SEEDS, "angle_of_repose_deg"),
                                ("drum", "closed", DRUM_SEEDS, "dynamic_angle_deg")):
        sd = d / f"{scene}-{case}-targets"
        args = ["sweep", scene, "--case", case, *known, *QUIET, "--seeds", n, "--out", sd]
        rollsim(*args)
        cmds.append(command(*args))
        targets.append(mean_u([s[qty] for s in summaries(sd)]))
    (t1, u1, n1), (t2, u2, n2) = targets
    cal = d / "calibrate"
    args = ["calibrate", "poured-pile", "--case", "rough", "--target", f"angle_of_repose_deg={t1:.4f}+-{u1:.4f}",
            "--target", f"drum/closed:dynamic_angle_deg={t2:.4f}+-{u2:.4f}",
            *[a for key, lo, hi in BOX for a in ("--over", f"{key}={lo:g},{hi:g}")],
            "--tolerance", TOLERANCE, "--budget", BUDGET, "--out", cal]
    res, fit, reg, x1, x2 = joint_result(cal, args, cmds)
    cell = int(np.argmin(np.abs(reg.g2 - mu_r))), int(np.argmin(np.abs(reg.g1 - mu)))
    held = bool(reg.inside[cell])
    sd = np.sqrt(np.diag(fit.sigma))
    rho = fit.sigma[0, 1] / (sd[0] * sd[1])
    name = f"identification-{mu:g}-{mu_r:g}.png"
    surface = {2: "quadratic", 3: "cubic"}[fit.degree]
    from rollsim.studies.calibrate_joint import grid_points

    (_, lo1, hi1), (_, lo2, hi2) = BOX
    grid = {(round(a, 9), round(b, 9)) for a, b in grid_points({"lo": [lo1, lo2], "hi": [hi1, hi2]})}
    probes = sum((round(a, 9), round(b, 9)) not in grid for a, b in zip(x1, x2))  # runs off the start grid
    figure(name, fit, reg, res["targets"], x1, x2, mu, mu_r)
    local = np.sqrt(fit.discrepancy(mu, mu_r))  # the held-out discrepancy where the answer is

    def iv(v, k):
        return "reaches the box's edge" if v is None else f"[{v[0]:.3f}, {v[1]:.3f}] (±{0.5 * (v[1] - v[0]):.3f})"

    row = (f"| ({mu:g}, {mu_r:g}) | {t1:.2f} ± {u1:.2f} (n = {n1}) | {t2:.2f} ± {u2:.2f} (n = {n2}) | "
           f"({reg.estimate[0]:.3f}, {reg.estimate[1]:.3f}) | {iv(reg.interval1, 0)} | {iv(reg.interval2, 1)} | "
           f"{'yes' if held else '**no**'} | {'yes' if reg.identifiable else '**no**'} | {sd[0]:.2f}, {sd[1]:.2f} "
           f"({rho:+.2f}) | {surface} | {math.sqrt(fit.delta[0]):.2f}, {math.sqrt(fit.delta[1]):.2f} | "
           f"{local[0]:.2f}, {local[1]:.2f} | {probes} | "
           f"{res['runs']} | {res['wall_time_s'] / 60:.0f} | {res['stopping']} |")
    g, cross = slopes(fit, mu, mu_r)
    miss = fit.value(mu, mu_r) - np.array(res["targets"])  # the surfaces' lack of fit where the answer is
    grads = (f"| ({mu:g}, {mu_r:g}) | {g[0][0]:+.1f}, {g[0][1]:+.1f} | {g[1][0]:+.1f}, {g[1][1]:+.1f} | "
             f"{g[0][1] / g[0][0]:+.2f} | {g[1][1] / g[1][0]:+.2f} | {cross:.1f} | {miss[0]:+.2f}, {miss[1]:+.2f} |")
    if reg.identifiable and held:
        says = (f"At ({mu:g}, {mu_r:g}) the pair is identified: the level lines cross, the region is one patch "
                f"inside the box and holds the known pair.")
    elif reg.identifiable:
        says = (f"At ({mu:g}, {mu_r:g}) the region is one patch but misses the known pair (Q there {reg.q[cell]:.1f} "
                f"against {reg.threshold:.1f}): no identification to trust.")
    else:
        says = (f"At ({mu:g}, {mu_r:g}) the pair is not identifiable over this box: the region reaches its edge, so "
                "the two tests fix one combination of mu and mu_r, not each.")
    found = {"identified": bool(reg.identifiable and held), "cross": cross}
    return row, grads, f"{says}\n\n![the region at ({mu:g}, {mu_r:g})](images/{name})", found


def conclusion(found: list[dict], pairs) -> str:
    """What the page concludes: whether the closed drum identifies the pairs, and so what to advise."""
    crosses = ", ".join(f"{f['cross']:.1f}" for f in found)
    if all(f["identified"] for f in found):
        return (f"The poured pile with the closed drum's wall view identifies mu and mu_r at each of the {len(found)} "
                f"known pairs (level lines crossing at {crosses} deg): this pair of tests is the advice.")
    missed = [f"({m:g}, {r:g})" for f, (m, r) in zip(found, pairs) if not f["identified"]]
    return (f"The poured pile with the closed drum's wall view does not identify mu and mu_r at {', '.join(missed)} "
            f"(of {len(found)} known pairs): their level lines cross at {crosses} deg (the box a unit square), too "
            "shallow a crossing for the targets' and the runs' scatter, and the region is a band along them.  "
            "calibration-joint.md tries other second measurements on the pile (the periodic drum, the lifting "
            "cylinder, the count of spheres that roll off the base); where none identifies both, mu measured "
            "directly and mu_r calibrated alone from the pile (calibration.md) is what is left.  The wall times are "
            "the calibrations' own, beside other jobs on the same two cores.")


def slopes(fit, mu: float, mu_r: float, h: float = 1e-4):
    """Each fitted surface's gradient at the known pair, ((d/dmu, d/dmu_r) of the pile's angle, of the
    drum's) [deg per unit], and the angle [deg] between the two level lines there, in the box's scaled
    coordinates (each key over its bracket): near 0 the lines run together and the two tests fix one
    combination of mu and mu_r only."""
    (_, lo1, hi1), (_, lo2, hi2) = BOX
    gx = (fit.value(mu + h, mu_r) - fit.value(mu - h, mu_r)) / (2 * h)
    gy = (fit.value(mu, mu_r + h) - fit.value(mu, mu_r - h)) / (2 * h)
    g = [(float(gx[k]), float(gy[k])) for k in range(2)]
    a, b = (np.array([gk[0] * (hi1 - lo1), gk[1] * (hi2 - lo2)]) for gk in g)
    cos = abs(float(a @ b)) / (np.linalg.norm(a) * np.linalg.norm(b))
    return g, float(np.degrees(np.arccos(min(1.0, cos))))


def figure(name, fit, reg, targets, x1, x2, mu, mu_r):
    from rollsim.io.output import atomic_path
    from rollsim.io.plots import _plt
    from rollsim.studies.calibrate_joint import draw_region

    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 4.4))
    draw_region(ax, fit, reg, targets, x1, x2, runs_label="runs")
    ax.plot([mu], [mu_r], "r*", ms=10, label=f"known ({mu:g}, {mu_r:g})")
    ax.set_xlabel("contact.mu")
    ax.set_ylabel("rolling.mu_r")
    ax.set_title("the pile's angle (blue) and the closed drum's wall view (orange)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(ROOT / "docs" / "images" / name) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--pairs", nargs="+", default=["0.5,0.15", "0.3,0.3"], help="known pairs MU,MU_R")
    ap.add_argument("--target-seed", type=int, default=301, help="the first seed of the targets' ensembles")
    ap.add_argument("--doc", help="the page")
    a = ap.parse_args(argv)
    pairs = [pair_of(p) for p in a.pairs]
    a.out.mkdir(parents=True, exist_ok=True)
    cmds, rows = [], []
    for mu, mu_r in pairs:
        rows.append(identify(a.out, mu, mu_r, a.target_seed, cmds))
    md = [f"# mu and mu_r from two laboratory tests (`python bench/identify.py {' '.join(argv)}`)", "",
          (__doc__ or "").split("\n\n", 2)[2].split("\n\nEvery step")[0].strip(), "",
          "The commands:", "", *[f"    {c}" for c in cmds], "",
          "\"scatter\": each quantity's run-to-run standard deviation at one design point (the pure error) [deg], and "
          "their correlation within a run; \"surface\": the polynomial fitted; \"discrepancy\": the root mean squared "
          "bias of each surface at the design points, beyond the scatter (its lack of fit, a part of the region's "
          "width); \"held out at the known\": the same measured by leaving each design point out, weighted to the "
          "known pair (rollsim/measure/calibration_joint.py; the region takes the larger of the two at each point); "
          "\"off the grid\": runs away from the 3 x 3 start grid (the probes where the region had none, "
          "and estimates).", "",
          "| known (mu, mu_r) | pile's angle T1 ± U1 [deg] | closed drum, wall view T2 ± U2 [deg] | estimate (mu, mu_r) | "
          "mu: simultaneous 95 % | mu_r: simultaneous 95 % | holds the known | identifiable | scatter | surface | "
          "discrepancy [deg] | held out at the known [deg] | off the grid | runs | wall [min] | stopped on |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|", *[r[0] for r in rows], "",
          "Why: each fitted surface's slopes at the known pair [deg per unit of mu, of mu_r], the rolling "
          "friction's weight against the sliding friction's in each test (d/dmu_r over d/dmu), and the angle "
          "between the two level lines there (the box scaled to a unit square; 0: they run together, and the "
          "region stretches along them), and each surface's value at the known pair less its target (the "
          "surfaces' lack of fit there, which the discrepancy must cover for the region to hold the known pair).", "",
          "| known (mu, mu_r) | pile: d/dmu, d/dmu_r | drum wall view: d/dmu, d/dmu_r | pile: ratio | drum: ratio | "
          "level lines cross at [deg] | surface - target at the known: pile, drum [deg] |", "|---|---|---|---|---|---|---|",
          *[r[1] for r in rows], "",
          *[x for r in rows for x in (r[2], "")], conclusion([r[3] for r in rows], pairs), ""]
    text = "\n".join(md)
    print(text)
    if a.doc:
        from rollsim.io.output import write_text

        write_text(ROOT / a.doc if not Path(a.doc).is_absolute() else a.doc, text)


if __name__ == "__main__":
    main()
