"""The threaded step's partition block size on a pile: deferred share against speed.

    python bench/dev/partition_block.py --run DIR [--blocks 16 4 1] [--steps 1000] [--rounds 3]

``ThreadDriver.PARTITION_BLOCK`` consecutive particle indices go to one thread (so that two threads
rarely write one cache line).  On a pile the indices follow the insertion order, not space, so a block
straddles the slab faces and its particles become deferred.  From the newest checkpoint of DIR, one
thread and two threads at each block size step in interleaved timed rounds; the script prints the
speed-up over one thread, the deferred share of the active particles, and whether every variant ends
bitwise where one thread does (any partition gives the same bits).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def main(argv=None):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pile_threads import _restored, load_run

    from rollsim.flags import is_active
    from rollsim.threads import ThreadDriver

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--blocks", type=int, nargs="+", default=[16, 4, 1])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    cfg, _, arrays, meta = load_run(a.run)
    one = _restored(cfg, arrays, meta, 1)
    one.run(steps=1)
    thr = {}
    default = ThreadDriver.PARTITION_BLOCK
    for b in a.blocks:
        ThreadDriver.PARTITION_BLOCK = b  # the driver's first partition (in the next run) reads it
        s = _restored(cfg, arrays, meta, 2)
        s.run(steps=1)
        s._driver.PARTITION_BLOCK = b  # and keeps it when the class default is restored
        thr[b] = s
    ThreadDriver.PARTITION_BLOCK = default
    act = is_active(one.state.particle_flags.numpy())
    n = int(act.sum())
    walls = {k: [] for k in ["one", *a.blocks]}
    for r in range(a.rounds):
        t = time.perf_counter()
        one.run(steps=a.steps)
        walls["one"].append(time.perf_counter() - t)
        for b, s in thr.items():
            t = time.perf_counter()
            s.run(steps=a.steps)
            walls[b].append(time.perf_counter() - t)
        print(f"round {r + 1}: one thread {n * a.steps / walls['one'][-1] / 1e6:.2f} M particle-steps/s; " + "; ".join(
            f"block {b}: x{walls['one'][-1] / walls[b][-1]:.2f} "
            f"({100 * float(s.state.defer.numpy()[act].astype(bool).mean()):.1f} % deferred)"
            for b, s in thr.items()), flush=True)
    same = all(np.array_equal(one.state.particle_x.numpy(), s.state.particle_x.numpy()) for s in thr.values())
    print("medians: " + ", ".join(f"block {b}: x{float(np.median(np.array(walls['one']) / np.array(walls[b]))):.2f}"
                                  for b in a.blocks) + f"; bitwise equal to one thread: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
