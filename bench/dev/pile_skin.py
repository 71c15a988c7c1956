"""Would a larger Verlet skin speed a pour?  The falling stream moves fast, so it flags a list rebuild
every 20 steps or so; a larger skin rebuilds less often but lists more partners that every step checks.

    python bench/dev/pile_skin.py --run DIR [--steps 300] [--rounds 3] [--factors 1 2 3]

DIR is a poured-pile run directory with a checkpoint.  Its newest valid checkpoint is restored once per
skin factor (the skin is ``factor x SKIN_FRACTION x R_min``; the scene builds with the default), and
the copies are stepped on one thread in interleaved timed rounds.  The rows are sorted and hold every
partner in reach, so the skin changes no bit of the trajectory (``kernels/neighbours.py``): the script
checks that the copies end bitwise equal, and prints each one's time, rebuilds and row length.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def main(argv=None):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pile_threads import load_run

    import rollsim.builder as rb
    from rollsim.io.checkpoint import restore_state
    from rollsim.scenes import poured_pile as pp

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--factors", type=float, nargs="+", default=[1.0, 2.0, 3.0])
    a = ap.parse_args(argv)
    cfg, path, arrays, meta = load_run(a.run)
    default = rb.SKIN_FRACTION
    solvers = []
    try:
        for f in a.factors:
            # the scene has no skin setting (the default is the usual 0.1 d): the builder's default, scaled
            rb.SKIN_FRACTION = default * f
            s = pp.build(cfg, 1)[0]
            restore_state(s.state, arrays, s.model)
            s.steps_done = int(meta["steps_done"])
            s.run(steps=10)  # compiles, and sizes the rows
            solvers.append(s)
    finally:
        rb.SKIN_FRACTION = default
    print(f"{Path(a.run).name}, {path.name}: {meta.get('progress', '')}; {a.steps} steps per round, "
          f"{a.rounds} interleaved rounds, one thread")
    walls = [[] for _ in solvers]
    rebuilds = [0] * len(solvers)
    for _ in range(a.rounds):
        for k, s in enumerate(solvers):
            c0 = int(s.state.rebuild.numpy()[2])
            t = time.perf_counter()
            s.run(steps=a.steps)
            walls[k].append(time.perf_counter() - t)
            rebuilds[k] += int(s.state.rebuild.numpy()[2]) - c0
    ref = solvers[0]
    for k, (f, s) in enumerate(zip(a.factors, solvers)):
        same = all(np.array_equal(getattr(ref.state, q).numpy(), getattr(s.state, q).numpy())
                   for q in ("particle_x", "particle_v", "particle_omega"))
        print(f"skin x{f:g} ({s.model.skin * 1e3:.2f} mm): median {np.median(walls[k]) * 1e3:.0f} ms "
              f"(rounds {', '.join(f'{w * 1e3:.0f}' for w in walls[k])}), "
              f"{rebuilds[k] / a.rounds:.1f} rebuilds per round, rows of {s.state.contact_id.shape[1]} slots; "
              f"speed against x{a.factors[0]:g}: x{np.median(walls[0]) / np.median(walls[k]):.2f}; "
              f"bitwise equal: {'yes' if same else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
