"""The Hertz-Mindlin pile against Young's modulus: what the angle does between a reduced E and the real
material's, from finished sweeps of ``rollsim sweep poured-pile --set contact.model=hertz``.

    python bench/hertz_pile.py --sweeps out/hertz-E out/hertz-glass [--doc docs/hertz-pile.md]

Each sweep directory holds the runs of one or more Young's moduli (swept with ``--grid
material.youngs_modulus=...`` or fixed with ``--set``), each with several seeds.  Per E the page gives
the mean angle of every method (the sector fits, 2H/D, the silhouette) with its 95 % confidence
half-width (Student t), the time step, the wall time per run, and the difference of the mean angle to
the softest E's with its 95 % interval (Welch): a difference whose interval holds 0 is no effect at
95 %.  The sweeps' own commands are printed at the top, rebuilt from their sweep.json.
"""

import argparse
import csv
import json
import math
import sys
from pathlib import Path

from rollsim.measure.stats import mean_ci
from rollsim.studies.pile_size import welch

METHODS = [("angle_of_repose_deg", "sector fits"), ("height_diameter_angle_deg", "2H/D"),
           ("silhouette_angle_deg", "silhouette")]


def sweep_command(d: Path, defn: dict) -> str:
    """The ``rollsim sweep`` command line that makes (or resumes) the sweep in d."""
    parts = ["rollsim sweep", defn["scene"]]
    if defn.get("case"):
        parts += ["--case", defn["case"]]
    for k, v in defn.get("grid", {}).items():
        parts += ["--grid", f"{k}={','.join(v)}"]
    for k, v in defn.get("zip", {}).items():
        parts += ["--zip", f"{k}={','.join(v)}"]
    for s in defn.get("sets", []):
        parts += ["--set", s]
    if defn.get("seeds", 1) > 1:
        parts += ["--seeds", str(defn["seeds"])]
    return " ".join(parts + ["--out", str(d)])


def _setting(defn: dict, key: str, default: str) -> str:
    for s in defn.get("sets", []):
        if s.startswith(key + "="):
            return s.split("=", 1)[1]
    return default


def runs(d: Path) -> tuple[dict, list[dict]]:
    defn = json.loads((d / "sweep.json").read_text())
    with open(d / "sweep.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if r["status"] == "done"]
    e_fixed = _setting(defn, "material.youngs_modulus", "1e7")
    dt = _setting(defn, "time.dt", "1e-5")
    nu = _setting(defn, "material.poisson_ratio", "0.3")
    for r in rows:
        r["E"] = float(r.get("material.youngs_modulus") or e_fixed)
        r["dt"], r["nu"] = float(dt), float(nu)
    return defn, rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sweeps", nargs="+", required=True, help="finished sweep directories")
    ap.add_argument("--doc", help="also write the page to this file")
    a = ap.parse_args(argv)
    cmds, allrows = [], []
    for d in map(Path, a.sweeps):
        defn, rows = runs(d)
        cmds.append(sweep_command(d, defn))
        allrows += rows
    es = sorted({r["E"] for r in allrows})
    if not es:
        sys.exit("no finished runs in " + ", ".join(a.sweeps))
    ref = [float(r["angle_of_repose_deg"]) for r in allrows if r["E"] == es[0]]
    top = [float(r["angle_of_repose_deg"]) for r in allrows if r["E"] == es[-1]]
    md = [f"# Hertz-Mindlin pile against Young's modulus (`python bench/hertz_pile.py {' '.join(sys.argv[1:] if argv is None else argv)}`)",
          "", "The sweeps, each resumable with its own command:", ""] + [f"    {c}" for c in cmds] + [
          "", "Angles [deg]: mean over the seeds ± 95 % confidence half-width (Student t); the last column is the "
          f"differences of the sector-fit mean to the softest E's ({es[0]:g} Pa) and to the stiffest E's ({es[-1]:g} "
          "Pa: how far a reduced modulus moves the angle from the material's) with their 95 % intervals (Welch).", "",
          "| E [Pa] | nu | dt [s] | n | " + " | ".join(m for _, m in METHODS)
          + " | kept in the pile | wall time per run [s] | sector angle vs softest | vs stiffest |",
          "|---|---|---|---|" + "---|" * len(METHODS) + "---|---|---|---|"]
    for e in es:
        sel = [r for r in allrows if r["E"] == e]
        cells = []
        for key, _ in METHODS:
            m, _, hw, n = mean_ci([float(r[key]) for r in sel])
            cells.append(f"{m:.2f} ± {hw:.2f}" if math.isfinite(hw) else f"{m:.2f}")
        kept, _, _, _ = mean_ci([float(r["n_in_pile"]) for r in sel])
        wall, _, _, _ = mean_ci([float(r["wall_time_s"]) for r in sel])
        def vs(other, is_ref):
            if is_ref:
                return "reference"
            diff, dh = welch([float(r["angle_of_repose_deg"]) for r in sel], other)
            return f"{diff:+.2f} ± {dh:.2f}" + ("" if not math.isfinite(dh) else
                                                (" (differs)" if abs(diff) > dh else " (equal)"))

        md.append(f"| {e:g} | {sel[0]['nu']:g} | {sel[0]['dt']:g} | {len(sel)} | " + " | ".join(cells)
                  + f" | {kept:.0f} | {wall:.0f} | {vs(ref, e == es[0])} | {vs(top, e == es[-1])} |")
    text = "\n".join(md) + "\n"
    print(text)
    if a.doc:
        from rollsim.io.output import write_text

        write_text(a.doc, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
