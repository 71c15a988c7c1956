"""Does the time step set the paper study's angle?  The study's pile at its smallest radius (where the
time step is the largest fraction of the stability limit, which scales as r^1.5 at a fixed stiffness),
mu_r = 0.4, poured at two time steps with the same seeds; the criterion is the pour rate's
(docs/pile-size.md): the means differ by less than the finer step's 95 % half-width (less than half the
width of its confidence interval), with the difference's own 95 % interval (Welch) beside it.

    python bench/pile_dt.py --out out/pile-dt [--dt 1e-5 2e-5] [--seeds 6] [--workers 2] [--doc docs/pile-dt.md]

The runs are one ``rollsim sweep`` (printed at the top of the page); rerun to resume it.
"""

import argparse
import sys
from pathlib import Path

from rollsim.runs.rundir import read_summary
from rollsim.studies import sweep, sweep_design


def main(argv=None):
    from rollsim.io.output import write_text
    from rollsim.measure.stats import mean_ci
    from rollsim.studies.pile_size import welch

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--dt", nargs=2, default=["1e-5", "2e-5"], metavar=("FINE", "COARSE"))
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--mu-r", default="0.4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--doc")
    a = ap.parse_args(argv)
    r = min(sweep_design.PAPER_RADII)
    pour = sweep_design.froude_pour(r)
    pr = sweep_design.PRESETS["paper-pile-study"]
    sets = [f"{k}={v}" for k, v in pour.items()] + [s for s in pr["sets"] if not s.startswith("time.dt=")] + \
        [f"rolling.mu_r={a.mu_r}"]
    defn = sweep_design.define("poured-pile", "small", {"time.dt": list(a.dt)}, {}, sets, seeds=a.seeds)
    out = Path(a.out)
    res = sweep.run(defn, out, workers=a.workers)
    by = {dt: [] for dt in a.dt}
    done = [row for row in res["rows"] if row["status"] == "done"]
    for row in done:
        by[row["time.dt"]].append(float(row["angle_of_repose_deg"]))
    # the stability limit does not depend on dt: any finished run's
    limit = read_summary(out / "points" / done[0]["id"]).get("dt_limit", float("nan")) if done else float("nan")
    fine, coarse = a.dt
    mf, _, hf, nf = mean_ci(by[fine])
    mc, _, hc, nc = mean_ci(by[coarse])
    d, dh = welch(by[coarse], by[fine])
    ok = abs(d) < hf
    cmd = ("rollsim sweep poured-pile --case small --grid time.dt=" + ",".join(a.dt) + " "
           + " ".join(f"--set {s}" for s in sets) + f" --seeds {a.seeds} --out {out}")
    lines = [f"# Does the time step set the angle? (`python bench/pile_dt.py {' '.join(sys.argv[1:] if argv is None else argv)}`)",
             "", f"The paper study's pile at r = {r * 1e3:g} mm (its smallest radius: the time step is the largest "
             f"fraction of the stability limit there), mu_r = {a.mu_r}, {pr['sets'][0].split('=')[1]} spheres, the same "
             f"seeds at two time steps: `{cmd}`. The stability limit is {limit:.3g} s.", "",
             "| dt [s] | fraction of the limit | angle [deg] | n |", "|---|---|---|---|",
             f"| {fine} | {float(fine) / limit:.2f} | {mf:.2f} ± {hf:.2f} | {nf} |",
             f"| {coarse} | {float(coarse) / limit:.2f} | {mc:.2f} ± {hc:.2f} | {nc} |", "",
             f"The coarser step moves the mean by {d:+.2f} ± {dh:.2f}° (Welch, 95 %): "
             + (f"less than the finer step's half-width {hf:.2f}°, so dt = {coarse} s does not move the angle at "
                "this resolution." if ok else f"not less than the finer step's half-width {hf:.2f}°: the time step "
                "matters here."), ""]
    print("\n".join(lines))
    if a.doc:
        write_text(a.doc, "\n".join(lines))
    return 0 if nf and nc else 1


if __name__ == "__main__":
    sys.exit(main())
