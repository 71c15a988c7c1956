"""Would storing a pile's particles in spatial order speed its step?  The lead for re-sorting at list
rebuilds (as LIGGGHTS' ``atom_modify sort``), measured before building it.

    python bench/dev/pile_sort.py --run DIR [--steps 1000] [--rounds 3]

DIR is a poured-pile run directory with a checkpoint.  The active particles of its newest valid
checkpoint (positions, velocities, spins; the contact history is dropped, in both) are built twice with
the scene's law and domain: in their index order (insertion order: how a pile stores them) and in the
builder's cell order (``ModelBuilder(sort=True)``), then stepped on one thread in interleaved timed
rounds.  The two are different runs (another summation order), so only their speed is compared.
"""

import argparse
import sys
import time
from pathlib import Path


def main(argv=None):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pile_threads import load_run

    import rollsim as rs
    from rollsim.flags import is_active, is_fixed
    from rollsim.scenes import poured_pile as pp

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    cfg, path, arrays, meta = load_run(a.run)
    x, v, w = arrays["state/particle_x"], arrays["state/particle_v"], arrays["state/particle_omega"]
    f = arrays["state/particle_flags"]
    scene = pp.build(cfg, 1)[0]
    r = scene.model.radius_np
    act = is_active(f)
    fix = is_fixed(f) & act
    mov = act & ~fix
    print(f"{path.name}: {int(mov.sum())} moving, {int(fix.sum())} fixed")

    def make(sort):
        b = rs.ModelBuilder(precision=cfg["precision"], orientation=False, sort=sort)
        g = b.add_material(rs.Material("grain", cfg["particles.density"]))
        b.set_contact(g, g, pp._contact(cfg, float(scene.model.mass_np[mov][0]) / 2.0))
        rb, r0 = cfg["base.radius"], cfg["particles.radius"]
        b.set_domain((-rb - 4 * r0, -rb - 4 * r0, -0.02), (rb + 4 * r0, rb + 4 * r0, pp._domain_top(cfg)))
        b.add_spheres(x[fix], r[fix], g, fixed=True)
        b.add_spheres(x[mov], r[mov], g, v=v[mov], omega=w[mov])
        model, state = b.finalize()
        return rs.Solver(model, state, dt=cfg["time.dt"], gravity=(0.0, 0.0, -9.81))

    solvers = {k: make(k) for k in (False, True)}
    for s in solvers.values():
        s.run(steps=200)
    walls = {False: [], True: []}
    for rnd in range(a.rounds):
        for k, s in solvers.items():
            t = time.perf_counter()
            s.run(steps=a.steps)
            walls[k].append(time.perf_counter() - t)
        print(f"round {rnd + 1}: insertion order {walls[False][-1]:.2f} s, cell order {walls[True][-1]:.2f} s, "
              f"x{walls[False][-1] / walls[True][-1]:.2f}", flush=True)
    n = int(act.sum())
    print(f"best: insertion order {n * a.steps / min(walls[False]) / 1e6:.2f} M particle-steps/s, cell order "
          f"{n * a.steps / min(walls[True]) / 1e6:.2f} M")
    return 0


if __name__ == "__main__":
    sys.exit(main())
