"""Time per kernel of one step: where the time goes (neighbour search, the two force passes,
integration), on a settled pile or on the speed benchmark's pack.

    python bench/step_profile.py --pack 4000 [--threads 1] [--reps 100]
    python bench/step_profile.py --case rough [--set KEY=VALUE ...] [--reps 100]

``--pack N``: the settled periodic pack of ``rollsim bench speed`` (N a multiple of 1000), run 200
steps; ``--case``: pours and settles the poured-pile preset.  Then each launch of the step is timed
alone (``rollsim.bench_speed.kernel_profile``) and printed in ns per particle, beside the whole step.
"""

import argparse

import numpy as np

from rollsim import bench_speed as bs


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pack", type=int, default=None)
    ap.add_argument("--case", default="rough")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--reps", type=int, default=100)
    ap.add_argument("--steps", type=int, default=1000)
    a = ap.parse_args()
    from rollsim.solver import Solver

    if a.pack:
        k = bs.tiles(bs.check_sizes([a.pack])[0])
        model, state = bs._build(bs.tiled(bs.settled_tile(), k), k)
        solver = Solver(model, state, dt=bs.DT)
        solver.run(steps=200)
        label = f"pack N={a.pack}"
    else:
        from rollsim.params import resolve
        from rollsim.scenes import poured_pile as pp

        cfg = resolve(pp.PARAMS, pp.CASES, a.case, sets=a.set + ["output.frame_interval=0", "output.render=false"])
        _, _, solver = pp.simulate(cfg)
        model, state = solver.model, solver.state
        label = f"pile {a.case}"
    bs.capture_chunks(solver, a.steps)
    wall = solver.run(steps=a.steps)
    n = model.particle_count
    flags = state.particle_flags.numpy()
    moving = int(np.count_nonzero((flags & 3) == 1))
    prof = bs.kernel_profile(solver, a.reps)
    g = model.grid
    print(f"{label}: {n} particles ({moving} moving), {g.cell_total} cells of {np.round(g.h * 1e3, 2)} mm, "
          f"rows of {model.contact_slots}, skin {model.skin * 1e3:.2f} mm, "
          f"{float(state.contact_count.numpy()[(flags & 3) == 1].mean()):.2f} contacts per moving particle, "
          f"{1000 * prof.get('rebuild_rate', 0):.1f} rebuilds per 1000 steps")
    for key, v in prof.items():
        if key != "rebuild_rate":
            print(f"  {key:14s} {v * 1e9 / n:8.1f} ns/particle")
    print(f"  whole step     {wall / a.steps * 1e9 / n:8.1f} ns/particle ({n * a.steps / wall / 1e6:.3f} M particle-steps/s,"
          f" {a.steps} steps)")


if __name__ == "__main__":
    main()
