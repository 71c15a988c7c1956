"""The threaded one-kernel step against one thread on the speed pack, in one process, interleaved rounds
(the machine is shared and noisy: compare within a round).  Every size runs on every thread count,
below ``Solver.MIN_PARTICLES_PER_THREAD`` too (which is how that threshold was chosen), and more threads
than cores shows what the barriers' yield is worth.  Also checks that every thread count ends bitwise
where one thread does, and gives the share of particles deferred (listed by another thread's rows:
``forces.pair_threads``) at the end.

    python bench/thread_scaling.py [--sizes 1000 2000 4000 32000] [--threads 1 2 3] [--steps 1000] [--rounds 3]
"""

import argparse
import os
import statistics

import numpy as np

from rollsim import bench_speed as bs
from rollsim.solver import Solver


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000, 4000, 32000])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    Solver.MIN_PARTICLES_PER_THREAD = 1  # every size on every thread count
    x1 = bs.settled_tile()
    print(f"{os.cpu_count()} cores; {a.steps} steps per run, {a.rounds} interleaved rounds; M particle-steps/s "
          f"(best of the rounds) and the ratio to one thread (median of the rounds' ratios)")
    for n in bs.check_sizes(a.sizes):
        k = bs.tiles(n)
        x = bs.tiled(x1, k)
        solvers = {}
        for t in a.threads:
            model, state = bs._build(x, k)
            s = Solver(model, state, dt=bs.DT, threads=t)
            s.run(steps=200)  # warm-up: compile, contacts formed
            solvers[t] = (s, [])
        for _ in range(a.rounds):
            for s, walls in solvers.values():
                walls.append(s.run(steps=a.steps))
        one = solvers[a.threads[0]][1]
        ref = solvers[a.threads[0]][0].state.particle_x.numpy()
        parts = []
        for t, (s, walls) in solvers.items():
            same = np.array_equal(s.state.particle_x.numpy(), ref)
            ratio = statistics.median(w1 / w for w1, w in zip(one, walls))
            deferred = f", {100 * float(s.state.defer.numpy().mean()):.1f} % deferred" if t > 1 else ""
            parts.append(f"{t} thr {n * a.steps / min(walls) / 1e6:.2f} M (x{ratio:.2f}{deferred}"
                         f"{'' if same else ', NOT bitwise'})")
        print(f"N = {n}: " + "; ".join(parts))


if __name__ == "__main__":
    main()
