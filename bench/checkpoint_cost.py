"""What a checkpoint costs: write time and size of the complete state of the settled speed pack
(epsd, float64) at N = 1k, 4k, 16k, 64k, as a share of the default interval (1 min of wall time) and of
the run time of 1000 steps (an interval of 0.01 s simulated at dt = 1e-5 s).

    python bench/checkpoint_cost.py [--sizes 1000 4000 16000 64000] [--repeats 5]
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from rollsim.bench_speed import DT, TILE_N, _build, settled_tile, tiled
from rollsim.checkpoint import DEFAULT_INTERVAL, Checkpointer, latest, parse_interval, state_arrays
from rollsim.solver import Solver


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000, 64000])
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    x1 = settled_tile()
    default = parse_interval(DEFAULT_INTERVAL).value
    print(f"{'N':>6s} {'MB':>7s} {'write ms':>9s} {'load ms':>8s} {'1000 steps s':>13s} "
          f"{'% of 1 min':>10s} {'% of 1000 steps':>16s}")
    for n in a.sizes:
        k = int(round((n / TILE_N) ** 0.5))
        model, state = _build(tiled(x1, k), k)
        solver = Solver(model, state, dt=DT)
        solver.run(steps=200)
        run_s = solver.run(steps=1000)
        with tempfile.TemporaryDirectory() as d:
            ck = Checkpointer(Path(d), parse_interval("1steps"), {"config": {}, "provenance": {}})
            times, loads = [], []
            for _ in range(a.repeats):
                t0 = time.perf_counter()
                ck.write(solver.steps_done, state_arrays(state), {"steps_done": solver.steps_done})
                times.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                latest(Path(d))
                loads.append(time.perf_counter() - t0)
            w, ld = statistics.median(times), statistics.median(loads)
            print(f"{n:6d} {ck.bytes / 1e6:7.2f} {w * 1e3:9.1f} {ld * 1e3:8.1f} {run_s:13.2f} "
                  f"{100 * w / default:10.3f} {100 * w / run_s:16.2f}")


if __name__ == "__main__":
    main()
