"""Write examples/README.md: every example run at its defaults (its number against its reference, its
picture), and the column collapse as an ensemble.

    python examples/_gallery.py --out out/gallery

Each row's run is ``rollsim run examples/FILE.py --out OUT/NAME`` (the command is on the page); the
pictures are copied to examples/images/.  (The leading underscore keeps this file out of ``rollsim list
examples``: it is not a scene.)
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROWS = [  # (file, settings, what it checks, [(summary key, reference key or value, label)])
    ("incline.py", [], "a sphere above the critical tilt tan(theta) = 1.25 mu_r rolls down with "
     "a = (5/7) g (sin theta - mu_r cos theta)", [("acceleration", "acceleration_analytic", "acceleration [m/s^2]")]),
    ("incline.py", ["--set", "incline.tilt_ratio=0.8"], "below it (tan(theta) = 0.8 mu_r) the sphere holds",
     [("distance", 0.0, "distance rolled in 0.3 s [m]")]),
    ("ball_rolling_law.py", [], "the paper's fig. 14 with the rolling law set in the file",
     [("max_displacement", "paper_max_displacement", "max displacement [m]")]),
    ("column_collapse.py", [], "the collapse of a column of aspect ratio near 1.6 against Lube et al. 2004's fits",
     [("runout_ratio", "lube_runout_ratio", "runout (r_inf - r_i) / r_i"),
      ("final_height_ratio", "lube_height_ratio", "height h_inf / r_i")]),
    ("closed_drum.py", [], "a closed drum at 20 rpm: the surface at the glass against the bulk's",
     [("wall_angle_deg", "bulk_angle_deg", "wall-view angle [deg] (reference: the bulk view's)")]),
    ("silo_beverloo.py", [], "a flat-bottomed silo's discharge through an orifice of 6 d against Beverloo's law",
     [("mass_flow_rate", "beverloo_mass_flow_rate", "mass flow rate [kg/s]")]),
    ("chute_bagnold.py", [], "steady flow of a 20 d layer down a 26 deg chute against Bagnold's profile",
     [("bagnold_exponent", 1.5, "the profile's best exponent (Bagnold: 3/2)"),
      ("bagnold_misfit", 0.0, "Bagnold's form's RMS misfit / u_s")]),
]
ENSEMBLES = [("column_collapse.py", 6, ("runout", "final_height", "aspect", "height_vs")),
             ("closed_drum.py", 6, ("wall_angle", "bulk_angle", "wall_minus")),
             ("silo_beverloo.py", 4, ("beverloo_ratio", "mass_flow", "bulk_density")),
             ("chute_bagnold.py", 3, ("bagnold", "surface_speed"))]


def rollsim(*args):
    cmd = [sys.executable, "-m", "rollsim", *map(str, args)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"{' '.join(cmd[2:])} failed (exit {res.returncode}): {res.stderr.strip()[-500:]}")
    return res.stdout


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, type=Path)
    a = ap.parse_args(argv)
    (HERE / "images").mkdir(exist_ok=True)
    lines = ["# The gallery: scene files that check their number (`python examples/_gallery.py "
             f"--out {a.out}`)", "",
             "Each example is one scene file in the stage form (PARAMS, build, measure, and control where it has "
             "phases; `docs/scenes.md`), run here at its defaults with the command in its row, and in the fast "
             "tests at a smaller size (`tests/test_examples.py`, with the tolerance each states).", "",
             "| example | command | what it checks | quantity | rollsim | reference | wall [s] |", "|---|---|---|---|---|---|---|"]
    pictures = []
    for k, (file, sets, what, checks) in enumerate(ROWS):
        out = a.out / f"{Path(file).stem}-{k}"
        rollsim("run", HERE / file, *sets, "--overwrite", "--quiet", "--out", out)
        s = json.loads((out / "summary.json").read_text())
        cmd = " ".join(["rollsim run", f"examples/{file}", *sets, "--out", "DIR"])
        for key, ref, label in checks:
            r = s[ref] if isinstance(ref, str) else ref
            lines.append(f"| {file} | `{cmd}` | {what} | {label} | {s[key]:.5g} | {r:.5g} | {s['wall_time_s']:.1f} |")
        png = next(out.glob("*.png"), None)
        if png is not None and not sets:
            shutil.copy(png, HERE / "images" / f"{Path(file).stem}.png")
            pictures.append((file, f"images/{Path(file).stem}.png"))
    from rollsim.measure.stats import mean_ci

    for file, seeds, keys in ENSEMBLES:
        ens = a.out / f"{Path(file).stem}-ensemble"
        text = rollsim("sweep", HERE / file, "--seeds", seeds, "--set", "output.render=false", "--overwrite", "--out", ens)
        lines += ["", f"`rollsim sweep examples/{file} --seeds {seeds} --set output.render=false --out DIR`: mean ± 95 % "
                  "half-width (Student t) over the seeds:", "", "```",
                  *[ln.strip() for ln in text.splitlines() if ln.strip().startswith(keys)], "```", ""]
        runs = [json.loads(p.read_text()) for p in sorted((ens / "points").glob("*/summary.json"))]
        if file == "column_collapse.py":
            m, _, h, n = mean_ci([r["runout_vs_lube"] for r in runs])
            lines.append(f"rollsim's deposit runs out {m:.2f} ± {h:.2f} (n = {n}) of the distance Lube et al.'s fit "
                         "gives (their sands, rice and sugar scatter by 10-20 % about it), with mu 0.5 and rolling "
                         "friction mu_r 0.1 on spheres; the example's test holds one run to that band, not to the fit.")
        elif file == "chute_bagnold.py":
            m, _, h, n = mean_ci([r["bagnold_exponent"] for r in runs])
            lines.append(f"The chute's profile fits Bagnold's form to a few per cent of its surface speed; its best "
                         f"exponent is {m:.2f} ± {h:.2f} (n = {n}), below Bagnold's 1.5, in a layer of 20 d (thinner "
                         "layers shear more linearly).")
        elif file == "silo_beverloo.py":
            m, _, h, n = mean_ci([r["beverloo_ratio"] for r in runs])
            lines.append(f"The silo passes {m:.2f} ± {h:.2f} (n = {n}) of Beverloo's rate with C = 0.58 and k = 1.5, at a "
                         "fill packed to the bulk density above (C spans 0.55-0.65 over the materials Nedderman cites).")
        else:
            m, _, h, n = mean_ci([r["wall_minus_bulk_deg"] for r in runs])
            lines.append(f"The glass holds the surface {m:+.2f} ± {h:.2f} deg (n = {n}) steeper than the bulk; the "
                         "built-in closed drum (R 40 mm, L 40 mm, 10 rpm) reads 4.1-4.4 deg "
                         "(docs/bench/drum-estimators.md).")
        lines.append("")
    for file, rel in pictures:
        lines += [f"**{file}**", "", f"![{file}]({rel})", ""]
    (HERE / "README.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
