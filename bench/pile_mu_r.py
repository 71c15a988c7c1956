"""Angle of repose against the rolling-resistance coefficient for one pile preset.

    python bench/pile_mu_r.py --case flat --mu-r 0 0.1 0.3 --out out/flat-sweep [--seeds 1 2]

Runs the preset once per (mu_r, seed), one after the other, and writes DIR/table.md and
DIR/table.json (the angle by each method with its scatter, height, base radius, particles kept, wall time).
"""

import argparse
import json
import sys
from pathlib import Path

from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp


def main(argv=None):
    ap = argparse.ArgumentParser()
    add_sweep_args(ap, case=None)
    a = ap.parse_args(argv)
    rows = []
    for mu_r in a.mu_r:
        for seed in a.seeds:
            cfg = resolve(pp.PARAMS, pp.CASES, a.case, sets=a.set + [f"rolling.mu_r={mu_r}", f"seed={seed}",
                                                                        "output.render=false"])
            s, rep, _ = pp.simulate(cfg)
            rows.append({"mu_r": mu_r, "seed": seed} | {k: s[k] for k in (
                "angle_of_repose_deg", "sector_std_deg", "angle_fit_residual", "height_diameter_angle_deg",
                "silhouette_angle_deg", "silhouette_std_deg", "pile_height", "pile_base_radius", "n_in_pile",
                "n_removed", "settled", "sim_time", "wall_time_s", "particle_steps_per_s")})
            print(json.dumps(rows[-1]), flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table.json").write_text(json.dumps(rows, indent=1))
    md = [f"`python bench/pile_mu_r.py {' '.join(sys.argv[1:] if argv is None else argv)}`", "",
          "Angles by the three methods of `rollsim/measure/repose.py`: the sector fits of the free surface (mean ± the "
          "sectors' standard deviation), height and base diameter (atan 2H/D), the side-view silhouette.", "",
          "| mu_r | seed | angle [deg] | ± sectors | fit residual [mm] | 2H/D [deg] | silhouette [deg] | height [mm] | "
          "base radius [mm] | in pile | removed | settled | sim time [s] | wall [s] | M particle-steps/s |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['mu_r']:g} | {r['seed']} | {r['angle_of_repose_deg']:.1f} | {r['sector_std_deg']:.1f} | "
                  f"{r['angle_fit_residual'] * 1e3:.2f} | {r['height_diameter_angle_deg']:.1f} | "
                  f"{r['silhouette_angle_deg']:.1f} ± {r['silhouette_std_deg']:.1f} | {r['pile_height'] * 1e3:.1f} | "
                  f"{r['pile_base_radius'] * 1e3:.1f} | {r['n_in_pile']} | {r['n_removed']} | {r['settled']} | "
                  f"{r['sim_time']:.2f} | {r['wall_time_s']:.0f} | {r['particle_steps_per_s'] / 1e6:.2f} |")
    write_markdown(md, out / "table.md", a.doc)


def add_sweep_args(ap, *, case):
    """The options both pile drivers take: a preset (required when case is None), mu_r values, seeds,
    extra --set overrides, the output folder and an optional docs/ copy of the table."""
    ap.add_argument("--case", required=case is None, default=case)
    ap.add_argument("--mu-r", type=float, nargs="+", default=[0.0, 0.1, 0.3])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1])
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", required=True)
    ap.add_argument("--doc", help="also write the markdown table to this file (e.g. docs/...)")


def write_markdown(lines, path: Path, doc=None):
    """Write a markdown table to ``path`` (and to ``doc`` when given), and print it."""
    text = "\n".join(lines) + "\n"
    for p in [path] + ([Path(doc)] if doc else []):
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
