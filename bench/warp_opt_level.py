"""Warp's CPU optimisation level against the default pile's wall time: does -O3 pay over Warp's -O2?

    python bench/warp_opt_level.py [--levels 2 3] [--seeds 1 2 3] [--case rough] [--out DIR] [--doc PAGE]

Each seed's pile runs once per level, the levels interleaved, one run at a time (the machine otherwise
idle), each level with its own kernel cache (``ROLLSIM_KERNEL_CACHE``: DIR/cache-LEVEL, compiled by an
untimed small pour first).  A run is ``rollsim run poured-pile`` in a fresh interpreter that sets
``warp.config.optimization_level`` before rollsim's kernels are built.  Printed: each run's wall time
(summary.json, the simulation alone), the levels' mean ratio, and whether each seed's piles are bitwise the
same (final.vtu): without fast-math a higher level may not reorder floating-point sums.  ``--doc``: the
same as a page (docs/bench/warp-opt-level.md).
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import subprocess
import sys
from pathlib import Path

RUN = ("import sys, warp; warp.config.optimization_level = int(sys.argv[1]); "
       "from rollsim.app.cli import main; sys.argv = ['rollsim'] + sys.argv[2:]; sys.exit(main())")
QUIET = ["--set", "output.frame_interval=0", "--set", "output.render=false"]


def run(level: int, out: Path, case: str, sets: list[str], cache: Path) -> dict:
    env = os.environ | {"ROLLSIM_KERNEL_CACHE": str(cache)}
    subprocess.run([sys.executable, "-c", RUN, str(level), "run", "poured-pile", "--case", case, *QUIET, *sets,
                    "--out", str(out)], check=True, env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return json.loads((out / "summary.json").read_text())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3], choices=[0, 1, 2, 3])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--case", default="rough")
    ap.add_argument("--out", type=Path, default=Path("out/warp-opt-level"))
    ap.add_argument("--doc", help="write the table as a markdown page")
    a = ap.parse_args(argv)
    walls = {lv: [] for lv in a.levels}
    rows, same_all = [], True
    for lv in a.levels:  # compile each level's kernels first, untimed
        run(lv, a.out / f"warm-{lv}", a.case, ["--set", "pour.count=300"], a.out / f"cache-{lv}")
    for seed in a.seeds:
        for lv in a.levels:
            s = run(lv, a.out / f"O{lv}-seed{seed}", a.case, ["--set", f"seed={seed}"], a.out / f"cache-{lv}")
            walls[lv].append(s["wall_time_s"])
            print(f"-O{lv} seed {seed}: {s['wall_time_s']:.2f} s, angle {s['angle_of_repose_deg']:.6f} deg", flush=True)
            rows.append(f"| {seed} | -O{lv} | {s['wall_time_s']:.2f} | {s['angle_of_repose_deg']:.6f} |")
        first = a.out / f"O{a.levels[0]}-seed{seed}" / "final.vtu"
        same = all(filecmp.cmp(first, a.out / f"O{lv}-seed{seed}" / "final.vtu", shallow=False) for lv in a.levels)
        print(f"seed {seed}: the piles are {'bitwise the same' if same else 'NOT bitwise the same'}", flush=True)
        same_all &= same
    base = sum(walls[a.levels[0]]) / len(a.seeds)
    ratios = [f"-O{a.levels[0]} / -O{lv} wall: {base / (sum(walls[lv]) / len(a.seeds)):.3f} (means of {len(a.seeds)} runs)"
              for lv in a.levels[1:]]
    print("\n".join(ratios))
    if a.doc:
        from rollsim.io.output import write_text

        cmd = "python bench/warp_opt_level.py " + " ".join(sys.argv[1:] if argv is None else argv)
        write_text(a.doc, "\n".join([
            f"# Warp's CPU optimisation level on the pile (`{cmd}`)", "",
            (__doc__ or "").split("\n\n", 1)[1].split("``--doc``")[0].strip(), "",
            "| seed | level | wall [s] | angle [deg] |", "|---|---|---|---|", *rows, "",
            *ratios, "", f"Each seed's piles at every level: {'bitwise the same' if same_all else 'NOT bitwise the same'}.",
            ""]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
