"""What the row width K costs: the speed pack run with fixed K values, interleaved rounds, medians.

    python bench/row_width.py --n 32000 --k 20 16 14 12 [--rounds 5] [--steps 300]

Every K at least as long as the longest row gives bitwise the same trajectory (rows hold their keys
in order), so the difference is the memory the (N, K) arrays occupy and stream through each step.
"""

import argparse
import statistics

from rollsim import bench_speed as bs
from rollsim.model import ModelBuilder
from rollsim.solver import Solver


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=32000)
    ap.add_argument("--k", type=int, nargs="+", default=[20, 16, 14, 12])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=300)
    a = ap.parse_args()
    k_tiles = bs.tiles(bs.check_sizes([a.n])[0])
    x = bs.tiled(bs.settled_tile(), k_tiles)
    orig = ModelBuilder.__init__
    solvers = {}
    for k in a.k:
        def init(self, *args, _k=k, **kw):
            kw["contact_slots"] = _k
            orig(self, *args, **kw)

        ModelBuilder.__init__ = init  # bench_speed._build with contact_slots = k
        try:
            model, state = bs._build(x, k_tiles, True)
        finally:
            ModelBuilder.__init__ = orig
        solver = Solver(model, state, dt=bs.DT)
        solver.run(steps=200)
        bs.capture_chunks(solver, a.steps)
        solvers[k] = solver
    rates = {k: [] for k in a.k}
    for _ in range(a.rounds):
        for k in a.k:
            wall = solvers[k].run(steps=a.steps)
            rates[k].append(a.n * a.steps / wall / 1e6)
    base = statistics.median(rates[a.k[0]])
    for k in a.k:
        m = statistics.median(rates[k])
        print(f"N = {a.n}, K = {k:3d}: {m:.3f} M particle-steps/s (median of {a.rounds}; x{m / base:.2f} vs K = "
              f"{a.k[0]}), bytes/particle {solvers[k].model.bytes_per_particle(solvers[k].state):.0f}")


if __name__ == "__main__":
    main()
