"""The hashed cell table against the dense one on the speed pack, in one process, interleaved rounds (the
machine is shared and noisy: compare within a round).  Each run starts from the same state with a rebuild
every time a particle has moved half the skin, as in any run; the two tables must end bitwise equal.
``--doc FILE`` writes the result as a page (``docs/bench/cell-table.md``) headed by the command that wrote it.

    python bench/cell_table.py [--sizes 4000 32000] [--steps 2000] [--rounds 3] [--doc docs/bench/cell-table.md]
"""

import argparse
import os
import statistics
import sys
import time

import numpy as np

from rollsim.scenes import speed_pack as bs
from rollsim.engine.solver import Solver
from rollsim.studies.bench_speed import check_sizes


def one(x, k, table, steps):
    model, state = bs.build(bs.tiled(x, k), k, cell_table=table)
    solver = Solver(model, state, dt=bs.DT)
    solver.run(steps=50)  # compile, capture, first rebuild: not timed
    t0 = time.perf_counter()
    solver.run(steps=steps)
    wall = time.perf_counter() - t0
    return wall, state.particle_x.numpy().copy(), model.grid, int(state.rebuild.numpy()[2])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[4000, 32000])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--doc", help="also write the result as a markdown page")
    a = ap.parse_args()
    check_sizes(a.sizes, False)
    x1 = bs.settled_tile()
    lines = [f"{os.cpu_count()} cores; {a.steps} timed steps per run (after 50 untimed), {a.rounds} interleaved "
             "rounds; ns per particle-step (best of the rounds) and the ratio hashed / dense (median of the rounds' "
             "ratios; > 1: the hashed table is slower)", "",
             "| N | dense cells | hashed slots | places per slot (dense / hashed) | rebuilds | dense [ns] | hashed [ns] "
             "| ratio hashed / dense | rounds' ratios | bitwise equal |", "|---|---|---|---|---|---|---|---|---|---|"]
    for n in a.sizes:
        k = bs.tiles(n)
        walls = {"dense": [], "hash": []}
        ratios, equal = [], True
        for _ in range(a.rounds):
            wd, xd, gd, rebuilds = one(x1, k, "dense", a.steps)
            wh, xh, gh, _ = one(x1, k, "hash", a.steps)
            walls["dense"].append(wd)
            walls["hash"].append(wh)
            ratios.append(wh / wd)
            equal &= bool(np.array_equal(xd, xh))
        ns = {t: min(w) / (a.steps * n) * 1e9 for t, w in walls.items()}
        lines.append(f"| {n} | {gd.cell_total} | {gh.cell_total} | {gd.capacity} / {gh.capacity} | {rebuilds} | "
                     f"{ns['dense']:.0f} | {ns['hash']:.0f} | x{statistics.median(ratios):.3f} | "
                     f"{', '.join(f'{r:.3f}' for r in ratios)} | {'yes' if equal else 'NO'} |")
        print(lines[-1], flush=True)
    if a.doc:
        from rollsim.io.output import write_text

        cmd = "python bench/cell_table.py " + " ".join(sys.argv[1:])
        write_text(a.doc, f"# Cell table: hashed against dense on the speed pack (`{cmd}`)\n\n" + "\n".join(lines)
                   + "\n")
        print(f"wrote {a.doc}")


if __name__ == "__main__":
    main()
