"""The neighbour lists' skin chosen for the time step: the default pile's wall time against the skin.

    python bench/pile_skin.py [--skins 0.3 0.45 0.6 0.9 1.2] [--seeds 1 2 3] [--case rough] [--out DIR]
                              [--doc docs/bench/pile-skin.md]

The trade (Verlet 1967; Allen & Tildesley, Computer Simulation of Liquids, sec. 5.3): pairs closer than
2 r_max + skin are listed, and the lists are rebuilt when a grain has moved skin / 2 since the last
rebuild. A larger skin means fewer rebuilds (a grain falling at v rebuilds every skin / (2 v dt) steps:
at 1 m/s, dt 4e-5 s and skin 0.6 r = 1.2 mm, every 15 steps) and longer rows (more pairs tested that do
not touch, about (2 r + skin)^3 - (2 r)^3 more per grain). The contacts are the same for any skin, so the
pile is bitwise the same (``tests/test_pile.py``; checked here on every seed's final.vtu), and the wall
time alone decides.

Each seed's pile runs once per skin, the skins interleaved, one run at a time (the machine otherwise idle),
``rollsim run poured-pile --case CASE`` at the case's defaults with outputs off. Printed and written: each
run's wall time (summary.json: the simulation alone) and list rebuilds per 1000 steps; per skin the mean
wall time and its ratio to the default skin's (the mean of the per-seed ratios, with a 95 % Student t
interval over the seeds: the ratio is measured side by side, seed by seed).
"""

from __future__ import annotations

import argparse
import filecmp
import json
import subprocess
import sys
from pathlib import Path

QUIET = ["--set", "output.frame_interval=0", "--set", "output.render=false"]


def run(out: Path, case: str, skin: float, seed: int) -> dict:
    if not (out / "summary.json").exists():
        subprocess.run([sys.executable, "-m", "rollsim", "run", "poured-pile", "--case", case, *QUIET, "--set",
                        f"neighbours.skin={skin:g}", "--set", f"seed={seed}", "--out", str(out)], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.loads((out / "summary.json").read_text())


def mean_ci(v):
    """(mean, 95 % Student t half-width) of the seeds' values (``rollsim.measure.stats.mean_ci``)."""
    from rollsim.measure.stats import mean_ci as stats_mean_ci

    m, _, half, _ = stats_mean_ci(v)
    return m, half


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skins", type=float, nargs="+", default=[0.3, 0.45, 0.6, 0.9, 1.2])
    ap.add_argument("--default", type=float, default=0.6, help="the case's skin, the ratios' reference")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--case", default="rough")
    ap.add_argument("--out", type=Path, default=Path("out/pile-skin"))
    ap.add_argument("--doc", help="write the table as a markdown page")
    a = ap.parse_args(argv)
    skins = sorted(set(a.skins) | {a.default})
    res = {}
    for seed in a.seeds:
        for skin in skins:
            s = run(a.out / f"skin{skin:g}-seed{seed}", a.case, skin, seed)
            res[(skin, seed)] = s
            print(f"skin {skin:g} seed {seed}: {s['wall_time_s']:.2f} s, {s['list_rebuilds']} rebuilds in "
                  f"{s['steps']} steps, angle {s['angle_of_repose_deg']:.6f} deg", flush=True)
    same = all(filecmp.cmp(a.out / f"skin{skins[0]:g}-seed{seed}" / "final.vtu",
                           a.out / f"skin{skin:g}-seed{seed}" / "final.vtu", shallow=False)
               for seed in a.seeds for skin in skins)
    rows = []
    for skin in skins:
        walls = [res[(skin, s)]["wall_time_s"] for s in a.seeds]
        ratio = [res[(a.default, s)]["wall_time_s"] / res[(skin, s)]["wall_time_s"] for s in a.seeds]
        reb = [1000 * res[(skin, s)]["list_rebuilds"] / res[(skin, s)]["steps"] for s in a.seeds]
        (w, _), (r, rc), (b, _) = mean_ci(walls), mean_ci(ratio), mean_ci(reb)
        rows.append(f"| {skin:g}{' (default)' if skin == a.default else ''} | {w:.2f} | {b:.1f} | "
                    f"{r:.3f} ± {rc:.3f} |")
    def speed(k):
        return mean_ci([res[(a.default, s)]["wall_time_s"] / res[(k, s)]["wall_time_s"] for s in a.seeds])

    best = max(skins, key=lambda k: speed(k)[0])
    bm, bc = speed(best)
    verdict = (f"Fastest on average: skin {best:g}, x{bm:.3f} ± {bc:.3f} over the default" +
               (": its interval holds 1, so no skin is measurably faster than the default here."
                if best != a.default and abs(bm - 1) <= bc else "."))
    md = [f"# The skin against the default pile's wall time (`python bench/pile_skin.py "
          f"{' '.join(argv if argv is not None else sys.argv[1:])}`)", "",
          (__doc__ or "").split("\n\n", 2)[2].strip(), "",
          f"Case `{a.case}` at its defaults (dt, precision, settling), seeds {', '.join(map(str, a.seeds))}; "
          f"one run at a time.", "",
          "| skin [x r] | wall per pile [s] | list rebuilds per 1000 steps | speed over the default skin "
          "(95 %) |", "|---|---|---|---|", *rows, "",
          f"Every seed's final pile is {'bitwise the same at every skin' if same else 'NOT bitwise the same'}. "
          + verdict, "",
          "Every run:", "", "| skin | seed | wall [s] | rebuilds | steps | angle [deg] |", "|---|---|---|---|---|---|"]
    md += [f"| {k:g} | {s} | {res[(k, s)]['wall_time_s']:.2f} | {res[(k, s)]['list_rebuilds']} | "
           f"{res[(k, s)]['steps']} | {res[(k, s)]['angle_of_repose_deg']:.4f} |" for s in a.seeds for k in skins]
    text = "\n".join(md) + "\n"
    print(text)
    if a.doc:
        Path(a.doc).write_text(text)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
