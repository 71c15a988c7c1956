"""Speed-up of `rollsim sweep` on this machine: the same sweep with 1 worker and with one worker per core,
one after the other in this run (fresh directories), wall time of each and their ratio.

    python bench/sweep_speedup.py [--workers 2] [--out out/sweep-speedup]

The sweep: the paper study's 3 mm points (119 spheres on the rough base) at mu_r = 0, 0.1, 0.2, 0.3.
"""

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ARGS = ["sweep", "poured-pile", "--case", "rough", "--grid", "rolling.mu_r=0,0.1,0.2,0.3",
        "--set", "particles.radius=0.003", "--set", "pour.count=119", "--set", "output.render=false"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--out", default="out/sweep-speedup")
    a = ap.parse_args()
    out = Path(a.out)
    walls = {}
    for w in (1, a.workers):
        d = out / f"workers-{w}"
        shutil.rmtree(d, ignore_errors=True)
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "rollsim.cli", *ARGS, "--workers", str(w), "--out", str(d)],
                           capture_output=True, text=True)
        walls[w] = time.perf_counter() - t0
        if p.returncode != 0:
            print(p.stdout + p.stderr, file=sys.stderr)
            return 1
        print(f"{w} worker(s): {walls[w]:.1f} s  ({p.stdout.strip().splitlines()[-1]})")
    print(f"speed-up with {a.workers} workers over 1: {walls[1] / walls[a.workers]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
