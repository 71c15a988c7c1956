"""Two threads against one on a real pour: where the threaded step's time goes on a pile.

    python bench/pile_threads.py --run DIR [--steps 1000] [--rounds 3] [--doc docs/bench/pile-threads.md]

DIR is a poured-pile run directory with a checkpoint (a run in progress, or one stopped with Ctrl-C:
the 20 000-sphere points of ``rollsim sweep poured-pile --preset pile-size`` checkpoint every minute).
Its newest valid checkpoint is restored three times, and in interleaved rounds of ``--steps`` steps
(no insertion: the pour's stream and heap as they are) the script times

* one thread alone;
* two independent one-thread solvers on two Python threads at once (both cores busy, nothing shared:
  the bound of two threads without any traffic between them, which memory bandwidth and the second
  core's availability set);
* the threaded step on two threads, its wall time split into its list rebuilds (their row build on
  both threads, and their serial rest: cells, partition, deferred marking) and the kernels, each thread's busy time inside the kernels (the time-stamp counter), its particle
  split and the share of deferred particles (``kernels/step_threads.py``).

It checks that the one- and two-thread solvers end bitwise equal.
"""

import argparse
import sys
import threading
import time
from pathlib import Path

import numpy as np


def load_run(run_dir) -> tuple[dict, Path, dict, dict]:
    """(configuration, checkpoint path, arrays, meta) of a run directory's newest valid checkpoint; exits
    with a message when it has none."""
    from rollsim.runs.registry import get_scene
    from rollsim.runs.rundir import run_dir_config
    from rollsim.io.checkpoint import scan
    from rollsim.params import configure

    d = Path(run_dir)
    stored = run_dir_config(d)
    cfg = configure(get_scene(stored.get("scene")), None, stored)
    found, _ = scan(d)
    if found is None:
        sys.exit(f"{d} has no valid checkpoint")
    return (cfg, *found)


def _restored(cfg, arrays, meta, threads):
    from rollsim.io.checkpoint import restore_state
    from rollsim.scenes.pile.setup import build

    solver = build(cfg, threads)[0]
    restore_state(solver.state, arrays, solver.model)
    solver.steps_done = int(meta["steps_done"])
    return solver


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


def main(argv=None):
    from rollsim.engine.flags import is_active

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", required=True, help="a poured-pile run directory with a checkpoint")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--doc", help="also write the result to this markdown file")
    a = ap.parse_args(argv)
    d = Path(a.run)
    cfg, path, arrays, meta = load_run(d)
    hz = tsc_hz()
    pair = [_restored(cfg, arrays, meta, 1) for _ in range(2)]
    thr = _restored(cfg, arrays, meta, 2)
    flags = thr.state.particle_flags.numpy()
    n_active = int(np.count_nonzero(is_active(flags)))
    thr.run(steps=1)  # makes the thread driver (``threads.ThreadDriver``), whose methods are timed below
    # each one-thread solver captures its graphs now, alone: Warp records one CPU graph at a time, and a
    # capture on one Python thread while the other replays is refused
    for solver in pair:
        solver.run(steps=a.steps)
    drv = thr._driver
    acc = instrument(drv, hz)
    steps = a.steps
    lines = [f"Run {d.name} ({cfg['pour.count']} spheres to pour, rolling.mu_r = {cfg['rolling.mu_r']:g}), checkpoint "
             f"{path.name}: {meta.get('progress', '')}; {n_active} active particles (base included). {steps} steps "
             f"per run, {a.rounds} interleaved rounds; time-stamp counter {hz / 1e9:.2f} GHz.", ""]
    made = meta.get("provenance", {}).get("command_line")
    if made:  # how the run was started (any copy of its directory restores the same state)
        made = [*made[:made.index("--out")], "--out", "DIR"] if "--out" in made else made
        lines[-1:-1] = ["", f"The run was started as `{' '.join(made)}`; this is its state at step {meta['steps_done']} "
                            "(a run is deterministic: the same command reaches the same state at that step)."]
    ratios, bounds, losses = [], [], []
    for r in range(a.rounds):
        alone, together, threaded = timed_round(pair, thr, acc, steps)
        active = is_active(thr.state.particle_flags.numpy())  # the slots of particles not yet poured idle
        part = np.bincount(drv._part.numpy()[active], minlength=2)
        per = acc["busy"] / (part * steps) * 1e9
        ratios.append(alone / threaded)
        bounds.append(2 * alone / together)
        # where two threads lose against alone / 2: more work in all (the busy time of both over one
        # thread's), the list rebuilds (their rows on both threads, their serial rest), and the rest of the
        # kernels' wall (barrier waits, launches)
        losses.append((float(acc["busy"].sum()) / alone - 1.0, acc["rebuild"] / threaded, acc["rows"] / threaded,
                       (acc["rebuild"] - acc["rows"]) / threaded, (acc["kernels"] - float(acc["busy"].max())) / threaded))
        lines.append(
            f"round {r + 1}: one thread {n_active * steps / alone / 1e6:.2f} M particle-steps/s "
            f"({alone / (n_active * steps) * 1e9:.0f} ns each); two independent solvers together "
            f"{2 * n_active * steps / together / 1e6:.2f} M (x{2 * alone / together:.2f}: the bound); two threads "
            f"{n_active * steps / threaded / 1e6:.2f} M (x{alone / threaded:.2f}): wall {threaded * 1e3:.0f} ms = list "
            f"rebuilds {acc['rebuild'] * 1e3:.0f} ms ({acc['rebuilds']}: rows on both threads {acc['rows'] * 1e3:.0f} "
            f"ms, serial {(acc['rebuild'] - acc['rows']) * 1e3:.0f} ms) + kernels {acc['kernels'] * 1e3:.0f} ms, "
            f"threads busy {acc['busy'][0] * 1e3:.0f} / {acc['busy'][1] * 1e3:.0f} ms for {part[0]} / {part[1]} "
            f"particles ({per[0]:.0f} / {per[1]:.0f} ns per particle-step), "
            f"{100 * float(thr.state.defer.numpy()[active].astype(bool).mean()):.1f} % of them deferred")
        print(lines[-1], flush=True)
    # the copies ran different numbers of steps (the first one twice per round): bring the threaded one
    # to the first one's step and compare
    thr.run(steps=pair[0].steps_done - thr.steps_done)
    same = all(np.array_equal(getattr(pair[0].state, f).numpy(), getattr(thr.state, f).numpy())
               for f in ("particle_x", "particle_v", "particle_omega"))
    inflation, rebuilds, rows, serial, waits = (float(np.median([x[i] for x in losses])) for i in range(5))
    lines += ["", "Where two threads lose (medians of the rounds): the two threads' busy time inside the step kernels "
              f"adds up to {100 * (1 + inflation):.0f} % of one thread's whole wall (one thread's wall also holds its "
              "list rebuilds; above 100 % the threads do extra work: the deferred particles' second pass, the "
              f"partners' state crossing between the cores' caches); the list rebuilds take {100 * rebuilds:.0f} % of "
              f"the two-thread wall: their row build on both threads {100 * rows:.0f} %, their serial rest (cells, "
              f"partition, deferred marking) {100 * serial:.0f} %; barrier waits and launches take "
              f"{100 * waits:.0f} %."]
    lines += ["", f"Two threads over one (median of the rounds): x{float(np.median(ratios)):.2f}; two independent "
              f"solvers' bound x{float(np.median(bounds)):.2f}. One and two threads end bitwise equal: "
              f"{'yes' if same else 'NO'}."]
    print(lines[-1])
    if a.doc:
        from rollsim.io.output import write_text

        cmd = "python bench/pile_threads.py " + " ".join(sys.argv[1:] if argv is None else argv)
        write_text(a.doc, f"# Two threads on a pour (`{cmd}`)\n\n" + "\n".join(lines) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
