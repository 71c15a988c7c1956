"""The hashed cell table against the dense one on whole pours: the default pile, in one process, interleaved.

    python bench/pile_cell_table.py [--counts 4000 32000] [--rounds 3] [--doc docs/bench/pile-cell-table.md]

``bench/cell_table.py`` compares the two tables on the speed pack, which rebuilds its lists a few times in
2000 steps; a pour rebuilds every 12-22 steps (``bench/pile_large.py``'s summaries), so the table's cost
there is mostly the rebuilds'.  Each count is the default pile (``poured-pile --case rough``, outputs off)
scaled as ``bench/pile_large.py`` scales it, simulated in this process with the builder's cell table forced
to ``hash`` and to ``dense`` (``ModelBuilder.set_domain(cell_table=...)``; the scene leaves it at
``auto``, which picks the dense table only where the box has no more cells than the hashed table has
slots), the two alternating in each round.  Per run: the wall time (summary.json's: the simulation
alone), the table's slots and places (``cell_slots``, ``cell_places``), the device bytes per particle as
the run ended, and the list rebuilds; per count the wall time's median over the rounds and each round's
ratio hashed / dense (> 1: the dense table is faster).  The rows, and so the piles, are the same with either
table: every run's final positions are compared with the first's, bit for bit.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pile_large import settings  # noqa: E402

TABLES = ("hash", "dense")


@contextlib.contextmanager
def forced_table(table: str):
    """Every ``ModelBuilder.set_domain`` inside gets ``cell_table=table``."""
    from rollsim.engine.builder import ModelBuilder

    original = ModelBuilder.set_domain

    def set_domain(self, lo, hi, **kw):
        return original(self, lo, hi, **(kw | {"cell_table": table}))

    ModelBuilder.set_domain = set_domain
    try:
        yield
    finally:
        ModelBuilder.set_domain = original


def runs(counts, rounds: int) -> list[dict]:
    from rollsim.params import resolve
    from rollsim.scenes import poured_pile as pp

    quiet = ["output.frame_interval=0", "output.render=false"]
    pp.simulate(resolve(pp.PARAMS, pp.CASES, "rough", sets=quiet + ["pour.count=300"]))  # kernels compiled
    rows, first = [], {}
    for r in range(rounds):
        for n in counts:
            cfg = resolve(pp.PARAMS, pp.CASES, "rough", sets=quiet + [f"{k}={v:g}" for k, v in settings(n).items()])
            for table in TABLES:
                with forced_table(table):
                    s, _, solver = pp.simulate(cfg)
                x = solver.state.particle_x.numpy()
                first.setdefault(n, x.copy())
                rows.append({"n": n, "table": table, "round": r, "wall": s["wall_time_s"], "slots": s["cell_slots"],
                             "places": s["cell_places"], "bytes": s["device_bytes_per_particle"],
                             "rebuilds": s["list_rebuilds"], "steps": s["steps"], "angle": s["angle_of_repose_deg"],
                             "bitwise": bool(np.array_equal(x, first[n]))})
                print(rows[-1], flush=True)
    return rows


def page(rows, command: str) -> str:
    md = [f"# The cell table on whole pours (`{command}`)", "", (__doc__ or "").split("\n\n", 2)[2].strip(), "",
          "| N poured | table | slots x places | device B per particle at the end | rebuilds (steps) | wall [s] "
          "(median; each round) | hashed / dense, each round (median) | angle [deg] | bitwise the first run |",
          "|---|---|---|---|---|---|---|---|---|"]
    for n in dict.fromkeys(r["n"] for r in rows):
        wall = {(r["table"], r["round"]): r["wall"] for r in rows if r["n"] == n}
        rounds = sorted({k for _, k in wall})
        ratios = [wall[("hash", k)] / wall[("dense", k)] for k in rounds]
        for table in TABLES:
            sel = [r for r in rows if r["n"] == n and r["table"] == table]
            walls = ", ".join(f"{r['wall']:.1f}" for r in sel)
            ratio = (f"{', '.join(f'{v:.3f}' for v in ratios)} ({float(np.median(ratios)):.3f})"
                     if table == "dense" else "")
            md.append(f"| {n} | {table} | {sel[0]['slots']} x {sel[0]['places']} | {sel[-1]['bytes']:.0f} | "
                      f"{sel[0]['rebuilds']} ({sel[0]['steps']}) | {float(np.median([r['wall'] for r in sel])):.1f} "
                      f"({walls}) | {ratio} | {sel[0]['angle']:.4f} | {'yes' if all(r['bitwise'] for r in sel) else '**no**'} |")
    return "\n".join(md) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[4000, 32000])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--doc", help="write the page")
    a = ap.parse_args(argv)
    if a.rounds < 1 or any(n < 1 for n in a.counts):
        raise SystemExit("--counts and --rounds: integers >= 1")
    text = page(runs(a.counts, a.rounds), "python bench/pile_cell_table.py "
                + " ".join(argv if argv is not None else sys.argv[1:]))
    print(text)
    if a.doc:
        Path(a.doc).write_text(text)


if __name__ == "__main__":
    main()
