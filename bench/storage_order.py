"""The speed pack stored in three orders, timed in one process, interleaved: as built (the tiles'
pouring order), in cell order (``ModelBuilder(sort=True)``, what ``rollsim bench speed`` uses) and
shuffled.  Shows what memory locality is worth for the one-kernel step.

    python bench/storage_order.py --n 32000 [--rounds 5]
"""

import argparse

import numpy as np

import rollsim.model as rm
from rollsim import bench_speed as bs
from rollsim.solver import Solver


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=32000)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    k = bs.tiles(bs.check_sizes([a.n])[0])
    x = bs.tiled(bs.settled_tile(), k)
    orders = {"as built": np.arange(len(x)), "shuffled": np.random.default_rng(1).permutation(len(x))}
    init = rm.ModelBuilder.__init__
    solvers = {}
    for name in ("as built", "cell order", "shuffled"):
        def unsorted(self, *args, **kw):  # the benchmark's builder, without its sort=True
            init(self, *args, **(kw | {"sort": False}))

        rm.ModelBuilder.__init__ = init if name == "cell order" else unsorted
        try:
            model, state = bs._build(x if name == "cell order" else x[orders[name]], k)
        finally:
            rm.ModelBuilder.__init__ = init
        solver = Solver(model, state, dt=bs.DT)
        solver.run(steps=500)  # compile, capture the 250-step chunk graph, contacts formed
        solvers[name] = solver
    steps = max(250, 250 * round(2_000_000 / a.n / 250))
    best = {name: float("inf") for name in solvers}
    for _ in range(a.rounds):
        for name, solver in solvers.items():
            best[name] = min(best[name], solver.run(steps=steps) / steps)
    base = best["as built"]
    print(f"N = {a.n}, best of {a.rounds} interleaved rounds of {steps} steps:")
    for name, t in best.items():
        print(f"  {name:10s} {a.n / t / 1e6:6.3f} M particle-steps/s  {t / a.n * 1e9:6.1f} ns/particle  "
              f"x{base / t:.2f} over as built")


if __name__ == "__main__":
    main()
