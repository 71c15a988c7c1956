"""Storage order and the step: a pile's grains in the order they arrived against cell order.

    python bench/pile_order.py [--piles out/pile-large/n4000-sort0 out/pile-large/n200000-sort0]
                               [--ensemble out/pile-order-ensemble] [--threads-out out/pile-order-threads]
                               [--doc docs/bench/pile-order.md]

A pour activates its slots in the order the grains arrive, so the grains that end side by side on the
cone's flank were poured seconds apart and sit far apart in memory: a row's partners miss the cache.
``neighbours.sort_every`` (``rollsim/engine/reorder.py``) re-sorts them in cell order every so many steps.

1. **The step at each pile's end** (``final.vtu`` of a run without sorting, whose slots are in the order
   of arrival: ``python bench/pile_large.py --counts 4000 32000 200000 --sort-every 0`` makes the piles
   ``out/pile-large/n*-sort0``): the same grains at rest built twice with the run's materials, in that stored order and in
   cell order (``builder.spatial_order``, the order a sort leaves), one thread, 100 steps to settle the
   rows, then 4 blocks of 250 steps each, alternating, the best block of each; ns per particle-step over
   every grain (the fixed base included).  The sort's own cost: one ``reorder.resort`` of the stored
   order (host NumPy), against a sort interval of 1000 of those steps.
2. **The answer** (``--ensemble``: ``rollsim sweep poured-pile --case rough --grid
   neighbours.sort_every=0,1000 --seeds 10 ...``): the default pile's angle with and without sorting, the
   mean with its 95 % Student t interval, the difference with its Welch interval; a sort changes the order
   of the force sums, so the piles are not bitwise each other's (``tests/test_reorder.py`` checks the
   same physics to round-off on a pack).
3. **Two threads on a whole pour** (``--threads-out DIR``): the 20 000-sphere pour of
   ``docs/bench/pile-cost.md`` (``THREADS_POUR``), ``rollsim run`` in a child process with one thread
   and with two, without sorting and with the default sort, one run at a time on the otherwise idle
   machine, one after the other, in ``--thread-rounds`` rounds, each run its own folder (an existing run
   is reused); the wall time is the summary's (the simulation alone).  One and two threads must end bitwise equal (final.vtu).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import tomllib
from pathlib import Path

import numpy as np


def pile_model(d: Path, sort: bool):
    """The grains of ``d/final.vtu`` at rest, with ``d/config.toml``'s grain material and domain, stored as
    in the file (``sort`` False) or in cell order."""
    import rollsim as rs
    from rollsim.io.pilefile import read_pile
    from rollsim.scenes.pile import setup as ps

    cfg = tomllib.loads((d / "config.toml").read_text())
    pile = read_pile(d / "final.vtu")  # validated: finite positions, radii > 0, fixed 0 or 1
    x, r, fx = pile.x, pile.radius, pile.fixed
    r0 = cfg["particles.radius"]
    b = rs.ModelBuilder(precision=cfg["precision"], orientation=False, sort=sort,
                        skin=cfg["neighbours.skin"] * float(r.min()))
    g = ps.grain_material(b, cfg, cfg["particles.density"] * 4.0 / 3.0 * math.pi * r0 ** 3)
    cuts = np.flatnonzero(np.diff(fx.astype(int))) + 1  # runs of fixed / moving grains, in the file's order
    for xs, rr, fs in zip(np.split(x, cuts), np.split(r, cuts), np.split(fx, cuts)):
        b.add_spheres(xs, rr, g, fixed=bool(fs[0]))
    rb = cfg["base.radius"]
    b.set_domain((-rb - 4 * r0, -rb - 4 * r0, -0.02), (rb + 4 * r0, rb + 4 * r0, float(x[:, 2].max()) + 0.05))
    model, state = b.finalize()
    return rs.Solver(model, state, dt=cfg["time.dt"]), cfg


def step_row(d: Path, blocks: int = 4, steps: int = 250) -> dict:
    from rollsim.engine.flags import is_moving
    from rollsim.engine.reorder import resort

    solvers = {}
    for name, sort in (("stored", False), ("cell order", True)):
        solvers[name], cfg = pile_model(d, sort)
        solvers[name].run(steps=100)
    best = {name: math.inf for name in solvers}
    for _ in range(blocks):
        for name, s in solvers.items():
            t = time.perf_counter()
            s.run(steps=steps)
            best[name] = min(best[name], time.perf_counter() - t)
    s = solvers["stored"]
    n = s.model.particle_count
    t = time.perf_counter()
    resort(s.model, s.state)
    sort_s = time.perf_counter() - t
    ns = {name: v / steps / n * 1e9 for name, v in best.items()}
    return {"pile": str(d), "n": n, "moving": int(np.count_nonzero(is_moving(s.state.particle_flags.numpy()))),
            "ns": ns, "sort_s": sort_s, "sort_share": sort_s / (best["cell order"] / steps * 1000)}


THREADS_POUR = {"pour.count": 20000, "base.radius": 0.1609, "pour.radius": 0.04827, "pour.rate": 20715.0}


def thread_runs(out: Path, rounds: int = 1) -> list[dict]:
    """Section 3's pours, ``rounds`` rounds of the four (each round the four one after the other, so that a
    change of the machine's load meets them alike): {sort_every, threads, round, wall, steps, angle, bitwise}."""
    import filecmp
    import subprocess

    rows = []
    for r in range(rounds):
        for every in (0, 1000):
            for threads in (1, 2):
                d = out / f"sort{every}-t{threads}" if r == 0 else out / f"sort{every}-t{threads}-r{r}"
                if not (d / "summary.json").exists():
                    sets = [a for k, v in THREADS_POUR.items() for a in ("--set", f"{k}={v:g}")]
                    subprocess.run([sys.executable, "-m", "rollsim", "run", "poured-pile", "--case", "rough", *sets,
                                    "--set", "output.frame_interval=0", "--set", "output.render=false", "--set",
                                    f"neighbours.sort_every={every}", "--threads", str(threads), "--out", str(d)],
                                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                s = json.loads((d / "summary.json").read_text())
                one = d.parent / d.name.replace(f"-t{threads}", "-t1")
                rows.append({"sort_every": every, "threads": threads, "round": r, "wall": s["wall_time_s"],
                             "steps": s["steps"], "angle": s["angle_of_repose_deg"],
                             "bitwise": threads == 1 or filecmp.cmp(one / "final.vtu", d / "final.vtu", shallow=False)})
    return rows


def ensemble(d: Path) -> dict:
    """{sort_every: [(seed, angle, wall time), ...]} of a sweep over neighbours.sort_every."""
    sw = json.loads((d / "sweep.json").read_text())
    out = {}
    for p in sw["points"]:
        f = d / "points" / p["id"] / "summary.json"
        if p["status"] != "done" or not f.exists():
            continue
        s = json.loads(f.read_text())
        out.setdefault(int(p["values"]["neighbours.sort_every"]), []).append(
            (int(p["values"]["seed"]), s["angle_of_repose_deg"], s["wall_time_s"]))
    return out


def page(rows, ens, command: str, threads=()) -> str:
    from rollsim.measure.stats import mean_ci
    from rollsim.studies.pile_size import welch

    md = [f"# Storage order and the step (`{command}`)", "", (__doc__ or "").split("\n\n", 2)[2].strip(), ""]
    if rows:
        md += ["## The step at each pile's end", "",
               "| pile | grains (moving) | stored, order of arrival [ns per particle-step] | cell order [ns] | "
               "stored / cell order | one sort [s] | a sort every 1000 steps, x the steps' time |",
               "|---|---|---|---|---|---|---|"]
        for r in rows:
            md.append(f"| {r['pile']} | {r['n']} ({r['moving']}) | {r['ns']['stored']:.1f} | {r['ns']['cell order']:.1f} | "
                      f"{r['ns']['stored'] / r['ns']['cell order']:.2f} | {r['sort_s']:.3f} | {r['sort_share']:.3f} |")
        md.append("")
    if ens:
        md += ["## The answer: the default pile with and without sorting", "",
               "| neighbours.sort_every | piles | angle [deg] (95 %) | mean wall [s] |", "|---|---|---|---|"]
        for every in sorted(ens):
            a = [v[1] for v in ens[every]]
            m, _, h, n = mean_ci(a)
            md.append(f"| {every} | {n} | {m:.2f} ± {h:.2f} | {np.mean([v[2] for v in ens[every]]):.1f} |")
        if len(ens) == 2:
            e0, e1 = sorted(ens)
            d, h = welch([v[1] for v in ens[e1]], [v[1] for v in ens[e0]])
            md += ["", f"Difference (sort every {e1} minus never): {d:+.2f} ± {h:.2f} deg (Welch, 95 %): "
                   + ("the interval holds 0, the same answer." if abs(d) <= h else "**the interval excludes 0.**"),
                   "", "The wall times are those of the sweep's runs, one configuration after the other on a shared "
                   "machine; the step's cost is the table above, measured side by side."]
    if threads:
        rounds = sorted({r["round"] for r in threads})
        md += ["", "## Two threads on a whole 20 000-sphere pour", "",
               f"{len(rounds)} round(s): the wall time's median over the rounds; the ratios are each round's (its runs "
               "side by side) and their median.", "",
               "| neighbours.sort_every | threads (steps) | wall [s] (each round) | one thread / this (each round) "
               "| over the unsorted one thread | angle [deg] | bitwise the one thread's |", "|---|---|---|---|---|---|---|"]
        wall = {(r["sort_every"], r["threads"], r["round"]): r["wall"] for r in threads}
        for every in (0, 1000):
            for t in (1, 2):
                rs = [r for r in threads if r["sort_every"] == every and r["threads"] == t]
                med = float(np.median([r["wall"] for r in rs]))
                ratios = [wall[(every, 1, k)] / wall[(every, t, k)] for k in rounds]  # side by side, per round
                over = float(np.median([wall[(0, 1, k)] / wall[(every, t, k)] for k in rounds]))
                each = ", ".join(f"{v:.2f}" for v in ratios)
                walls = ", ".join(f"{r['wall']:.1f}" for r in rs)
                md.append(f"| {every} | {t} ({rs[0]['steps']}) | {med:.1f} ({walls}) | "
                          f"{float(np.median(ratios)):.2f} ({each}) | {over:.2f} | {rs[0]['angle']:.2f} | "
                          f"{'yes' if all(r['bitwise'] for r in rs) else '**no**'} |")
    return "\n".join(md) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--piles", type=Path, nargs="*", default=[Path("out/pile-large/n4000-sort0"),
                                                             Path("out/pile-large/n200000-sort0")])
    ap.add_argument("--ensemble", type=Path, default=None)
    ap.add_argument("--threads-out", type=Path, default=None, help="section 3's runs (none without it)")
    ap.add_argument("--thread-rounds", type=int, default=1, help="rounds of section 3's four pours")
    ap.add_argument("--doc", help="write the page")
    a = ap.parse_args(argv)
    rows = []
    for d in a.piles:
        if not (d / "final.vtu").exists():
            raise SystemExit(f"{d}/final.vtu is missing: python bench/pile_large.py --sort-every 0 makes the unsorted piles")
        rows.append(step_row(d))
        print(rows[-1], flush=True)
    ens = ensemble(a.ensemble) if a.ensemble else {}
    threads = thread_runs(a.threads_out, a.thread_rounds) if a.threads_out else []
    text = page(rows, ens, "python bench/pile_order.py " + " ".join(argv if argv is not None else sys.argv[1:]), threads)
    print(text)
    if a.doc:
        Path(a.doc).write_text(text)


if __name__ == "__main__":
    main()
