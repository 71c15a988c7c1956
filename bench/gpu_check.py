"""The same kernels on a CUDA device: the accuracy quick check and the speed pack at N = 32k, 256k, 1M,
with agreement against the CPU.  Run it where a GPU is available (it needs nothing else):

    python bench/gpu_check.py [--device cuda:0] [--sizes 32000 256000 1000000] [--steps 1000] [--out out/gpu]

1. Accuracy: `rollsim bench accuracy --quick` on the CPU and on the GPU (ROLLSIM_DEVICE selects the
   device of every model); the largest relative difference of any value in accuracy.csv.
2. Speed: `bench_speed.prepare`, `timed_run`, `row_of` (settled periodic pack, epsd, dt 1e-5 s, float64 and float32) on the GPU:
   particle-steps/s at each N.
3. Agreement: the 32k pack advanced 200 steps on the CPU and on the GPU from the same state: the largest
   position difference over the particle radius (float64), and the contact count per particle.
Writes DIR/gpu.json and prints a table.
"""

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp


def accuracy(out: Path, device: str) -> dict:
    from rollsim.studies.bench_accuracy import run

    res = {}
    for dev in ("cpu", device):
        os.environ["ROLLSIM_DEVICE"] = dev
        d = out / f"accuracy-{dev.replace(':', '')}"
        d.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        run(d, quick=True, log=lambda *_: None)
        with open(d / "accuracy.csv", newline="") as fh:
            res[dev] = (list(csv.DictReader(fh)), time.perf_counter() - t0)
    os.environ.pop("ROLLSIM_DEVICE", None)
    cpu, gpu = res["cpu"][0], res[device][0]
    worst = 0.0
    for a, b in zip(cpu, gpu):
        va, vb = float(a["value"]), float(b["value"])
        if np.isfinite(va) and np.isfinite(vb):
            worst = max(worst, abs(va - vb) / max(abs(va), 1e-300))
    return {"rows": len(cpu), "max_rel_diff_value": worst, "wall_cpu_s": res["cpu"][1], "wall_gpu_s": res[device][1]}


def agreement(device: str, n=32000, steps=200) -> dict:
    from rollsim.scenes.speed_pack import DT, build, settled_tile, tiled, tiles
    from rollsim.engine.solver import Solver

    x = tiled(settled_tile(), tiles(n))
    out = {}
    for dev in ("cpu", device):
        model, state = build(x, tiles(n), device=dev)
        solver = Solver(model, state, dt=DT)
        solver.run(steps=steps)
        out[dev] = (state.particle_x.numpy().astype(float), state.contact_count.numpy().mean())
    dx = np.abs(out["cpu"][0] - out[device][0]).max() / 0.002
    return {"n_particles": n, "steps": steps, "max_position_diff_over_R": float(dx),
            "contacts_per_particle_cpu": float(out["cpu"][1]), "contacts_per_particle_gpu": float(out[device][1])}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--sizes", type=int, nargs="+", default=[32000, 256000, 1000000])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--out", default="out/gpu")
    a = ap.parse_args()
    if not wp.is_cuda_available():
        print("gpu_check: no CUDA device is available to Warp here; nothing to do", file=sys.stderr)
        return 2
    from rollsim.scenes.speed_pack import settled_tile, tiled, tiles
    from rollsim.studies.bench_speed import prepare, row_of, timed_run

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    report = {"device": wp.get_device(a.device).name, "warp": wp.config.version}
    report["accuracy_quick"] = accuracy(out, a.device)
    print(f"accuracy --quick: {report['accuracy_quick']['rows']} values, largest CPU/GPU relative difference "
          f"{report['accuracy_quick']['max_rel_diff_value']:.2e}")
    report["agreement"] = agreement(a.device)
    print(f"32k pack, 200 steps: max |x_cpu - x_gpu| / R = {report['agreement']['max_position_diff_over_R']:.2e}")
    x1 = settled_tile()
    rows = []
    for n in a.sizes:
        for precision in ("float64", "float32"):
            prep = prepare(tiled(x1, tiles(n)), tiles(n), True, a.steps, precision=precision, device=a.device)
            timed_run(prep)
            r = row_of(prep)
            rows.append({k: r[k] for k in ("n_particles", "precision", "particle_steps_per_s",
                                           "contacts_per_particle", "bytes_per_particle")})
            print(f"N = {n:8d} {precision}: {r['particle_steps_per_s'] / 1e6:8.2f} M particle-steps/s, "
                  f"{r['contacts_per_particle']:.2f} contacts/particle")
    report["speed"] = rows
    (out / "gpu.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out / 'gpu.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
