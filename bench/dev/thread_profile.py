"""Where the two-thread step's time goes, on the speed pack: for each size, in one process, interleaved
rounds of 1000 steps of

* one thread alone (``pair_step``),
* two independent one-thread solvers on two Python threads at once (each on its own copy of the pack:
  both cores busy, nothing shared: the bound for two threads without any cross-thread traffic),
* the threaded step on two threads (``pair_threads``), with its wall time split into its list rebuilds
  (their row build, on both threads, and their serial rest: cells, partition, deferred marking) and the
  kernels, and each thread's busy time inside the kernels (phases 1 and 2,
  timed by the threads themselves with the time-stamp counter; the rest of a launch is barrier waits).

    python bench/dev/thread_profile.py [--sizes 4000 32000] [--rounds 3] [--steps 1000]

The busy time over the particle-steps of a thread is its cost per particle-step, to compare with one
thread alone: the gap is what the threads cost each other (deferred particles whose state and slots
move between the cores' caches, 145-313 ns per cache line on the 2-core machine of ``docs/bench/speed``).
"""

import argparse
import threading
import time

import numpy as np

from rollsim.scenes import speed_pack as bs
from rollsim.studies.bench_speed import check_sizes
from rollsim.solver import Solver


def tsc_hz() -> float:
    """The time-stamp counter's rate, measured against the wall clock (``sync.cycles``)."""
    import warp as wp

    from rollsim.kernels.sync import cycles

    @wp.kernel
    def read(out: wp.array(dtype=wp.int64)):
        out[0] = cycles()

    buf = wp.zeros(1, dtype=wp.int64, device="cpu")
    wp.launch(read, dim=1, inputs=[buf], device="cpu")
    t0, c0 = time.perf_counter(), int(buf.numpy()[0])
    time.sleep(0.2)
    wp.launch(read, dim=1, inputs=[buf], device="cpu")
    return (int(buf.numpy()[0]) - c0) / (time.perf_counter() - t0)


def instrument(drv, hz) -> dict:
    """Time a thread driver's list rebuilds (``rebuild``; of it, ``rows``: the row build on every thread,
    the rest is serial: cells, partition, deferred marking) and kernel launches, and read its threads'
    busy time; the returned dict accumulates them (``reset`` clears it before a timed run)."""
    acc = {}
    rebuild0, on_threads0 = drv._rebuild_threaded, drv._on_threads

    def rebuild():
        t = time.perf_counter()
        rebuild0()
        acc["rebuild"] += time.perf_counter() - t
        acc["rebuilds"] += 1

    def on_threads(fn):
        t = time.perf_counter()
        on_threads0(fn)
        if fn.__name__ == "launch":
            acc["kernels"] += time.perf_counter() - t
            acc["busy"] += drv._busy.numpy() / hz
        elif fn.__name__ == "rows":  # a rebuild's row build, on every thread (the rest of it is serial)
            acc["rows"] += time.perf_counter() - t

    drv._rebuild_threaded, drv._on_threads = rebuild, on_threads
    reset(acc, drv)
    return acc


def reset(acc: dict, drv):
    acc.update(rebuild=0.0, rows=0.0, rebuilds=0, kernels=0.0, busy=np.zeros(drv.threads))


def timed_round(pair, thr, acc, steps) -> tuple[float, float, float]:
    """One interleaved round: ``pair[0]`` alone, both of ``pair`` at once on two Python threads, then the
    threaded solver ``thr`` (``acc`` reset just before it): their wall seconds (alone, together, threaded)."""
    t = time.perf_counter()
    pair[0].run(steps=steps)
    alone = time.perf_counter() - t
    both = [threading.Thread(target=pair[i].run, kwargs={"steps": steps}) for i in range(2)]
    t = time.perf_counter()
    for th in both:
        th.start()
    for th in both:
        th.join()
    together = time.perf_counter() - t
    reset(acc, thr._driver)
    t = time.perf_counter()
    thr.run(steps=steps)
    return alone, together, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[4000, 32000])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=1000)
    a = ap.parse_args()
    hz = tsc_hz()
    Solver.MIN_PARTICLES_PER_THREAD = 1
    x1 = bs.settled_tile(log=lambda *_: None)
    steps = a.steps
    print(f"{steps} steps per run, {a.rounds} interleaved rounds; time-stamp counter {hz / 1e9:.2f} GHz")
    for n in check_sizes(a.sizes):
        k = bs.tiles(n)
        x = bs.tiled(x1, k)
        pair = []
        for _ in range(2):
            model, state = bs.build(x, k)
            s = Solver(model, state, dt=bs.DT, threads=1)
            s.run(steps=300)
            pair.append(s)
        model, state = bs.build(x, k)
        thr = Solver(model, state, dt=bs.DT, threads=2)
        thr.run(steps=300)
        drv = thr._driver  # the thread driver (``threads.ThreadDriver``) the first run made: its methods are timed
        acc = instrument(drv, hz)
        for r in range(a.rounds):
            alone, together, threaded = timed_round(pair, thr, acc, steps)
            per = acc["busy"] / (np.bincount(drv._part.numpy(), minlength=2) * steps) * 1e9
            print(f"N = {n}, round {r + 1}: one thread {n * steps / alone / 1e6:.2f} M ({alone / (n * steps) * 1e9:.0f} "
                  f"ns/particle-step); two independent solvers {2 * n * steps / together / 1e6:.2f} M together; "
                  f"pair_threads {n * steps / threaded / 1e6:.2f} M: wall {threaded * 1e3:.0f} ms = list rebuilds "
                  f"{acc['rebuild'] * 1e3:.1f} ms ({acc['rebuilds']}; rows on both threads {acc['rows'] * 1e3:.1f} ms, "
                  f"serial {(acc['rebuild'] - acc['rows']) * 1e3:.1f} ms) + kernels {acc['kernels'] * 1e3:.0f} ms, "
                  f"busy {acc['busy'][0] * 1e3:.0f} / {acc['busy'][1] * 1e3:.0f} ms ({per[0]:.0f} / {per[1]:.0f} "
                  f"ns/particle-step), {100 * float(thr.state.defer.numpy().mean()):.1f} % deferred", flush=True)


if __name__ == "__main__":
    main()
