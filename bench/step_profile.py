"""Time per kernel of one step on a settled pile: where the time goes (neighbour update vs forces).

    python bench/step_profile.py [--case rough] [--set KEY=VALUE ...] [--steps 200]

Pours and settles the preset, then replays each launcher of the step alone from a captured
graph (`steps` times) and prints microseconds per step and the share of each.
"""

import argparse
import time

import numpy as np
import warp as wp

from rollsim.kernels.forces import launch_contact_forces
from rollsim.kernels.integrate import launch_integrate
from rollsim.kernels.monitor import advance_step
from rollsim.kernels.neighbours import clear_cells, make_grid_kernels, sort_cells
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp


def timed(fn, steps):
    fn()
    wp.synchronize()
    with wp.ScopedCapture() as cap:
        for _ in range(steps):
            fn()
    t = time.perf_counter()
    wp.capture_launch(cap.graph)
    wp.synchronize()
    return (time.perf_counter() - t) / steps * 1e6


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="rough")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--steps", type=int, default=200)
    a = ap.parse_args()
    cfg = resolve(pp.PARAMS, pp.CASES, a.case, sets=a.set + ["output.frame_interval=0", "output.render=false"])
    summary, _, solver = pp.simulate(cfg)
    m, s, law, g = solver.model, solver.state, solver.law, solver.model.grid
    remove, bin_ = make_grid_kernels(law)
    parts = {
        "remove outside": lambda: wp.launch(remove, m.particle_count, inputs=[g.lo, g.hi, g.length, s.particle_x,
                                                                            s.particle_flags, s.contact_id, s.removed]),
        "clear cells": lambda: wp.launch(clear_cells, g.cell_total, inputs=[s.cell_count]),
        "bin": lambda: (wp.launch(clear_cells, g.cell_total, inputs=[s.cell_count]),
                        wp.launch(bin_, m.particle_count, inputs=[g.lo, g.inv_h, g.dims, s.particle_x,
                                                                  s.particle_flags, s.cell_count, s.cell_particles,
                                                                  s.overflow])),
        "sort cells": lambda: wp.launch(sort_cells, g.cell_total, inputs=[s.cell_count, s.cell_particles]),
        "contact forces": lambda: launch_contact_forces(law, m, s, solver.dt),
        "integration": lambda: launch_integrate(law, m, s, solver.gravity, solver.dt),
        "step counter": lambda: wp.launch(advance_step, 1, inputs=[s.step]),
    }
    us = {k: timed(f, a.steps) for k, f in parts.items()}
    us["bin"] -= us["clear cells"]  # measured together so that the cell counts stay valid
    full = timed(solver.step, a.steps)
    flags = s.particle_flags.numpy()
    moving = int(np.count_nonzero((flags & 3) == 1))
    print(f"{a.case}: {m.particle_count} particles ({moving} moving, {summary['n_base_particles']} fixed), "
          f"{g.cell_total} cells of {g.h * 1e3:.2f} mm (capacity {g.capacity}), {m.contact_slots} contact slots, "
          f"{summary['mean_contacts_per_particle']:.2f} contacts per moving particle")
    total = sum(us.values())
    for k, v in us.items():
        print(f"  {k:16s} {v:9.1f} us/step  {v / total:6.1%}")
    print(f"  whole step       {full:9.1f} us/step  ({moving / full:.2f} M moving particle-steps/s)")


if __name__ == "__main__":
    main()
