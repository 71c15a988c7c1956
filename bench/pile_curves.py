"""Storage along space-filling curves against the cell order: the step on whole piles.

    python bench/pile_curves.py [--piles out/pile-large/n4000-sort1000 out/pile-large/n32000-sort1000
                                 out/pile-large/n200000-sort1000] [--blocks 5] [--steps 200]
                                [--doc docs/bench/pile-curves.md]

The piles are ``bench/pile_large.py``'s runs (``python bench/pile_large.py --counts 4000 32000 200000
--sort-every 1000``: the default pile poured at each N), read from their ``final.vtu``.  Each pile's grains
at rest are built three times with the run's materials (``bench/pile_order.py``'s ``pile_model``), stored
along each of ``builder.SORT_CURVES`` over the cells of side 2 R_max (``builder.spatial_order``):

- ``zyx``: z-major, then y, then x, the order the solver's re-sorts keep (``reorder.py``);
- ``morton``: the Z-order curve (the cells' coordinate bits interleaved);
- ``hilbert``: the Hilbert curve (each cell a face neighbour of the one before).

A curve keeps a cell's neighbours in all three directions near it in memory, where the z-major order puts
the cells above and below a whole layer away; that is why particle codes use them for locality.  One
thread; 100 steps to settle the rows, then ``--blocks`` blocks of ``--steps`` steps each, the three orders
alternating, the best and the median block of each; ns per particle-step over every grain (the fixed base
included).  What the orders do to the rows, read from the state after the blocks: each listed pair's
distance in storage |i - j| (median and 90th percentile, slots), and the entries per owner row (the lower
slot of a pair evaluates it, ``kernels/rows.py``: its mean and standard deviation over the rows, and the
longest).  The contacts are the same in every order (checked: the total of ``contact_count`` after the
first step; later the orders' sums, equal to round-off, part a few touching pairs).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pile_order import pile_model  # noqa: E402


def row_shape(solver) -> dict:
    """Storage distance of the listed pairs and the owner rows' fill, from the state's rows."""
    from rollsim.kernels.primitives import SLOT_FREE

    ids = solver.state.contact_id.numpy()
    i = np.repeat(np.arange(ids.shape[0]), ids.shape[1]).reshape(ids.shape)
    pair = ids >= 0  # a partner particle's slot (walls and free slots are negative)
    gap = np.abs(ids[pair] - i[pair])
    fill = np.count_nonzero(ids != SLOT_FREE, axis=1)
    return {"median_gap": float(np.median(gap)), "p90_gap": float(np.percentile(gap, 90)),
            "fill_mean": float(fill.mean()), "fill_std": float(fill.std()), "fill_max": int(fill.max())}


def curve_row(d: Path, blocks: int, steps: int) -> dict:
    from rollsim.engine.builder import SORT_CURVES

    solvers, contacts = {}, {}
    for curve in SORT_CURVES:
        solvers[curve], _ = pile_model(d, curve)
        solvers[curve].run(steps=1)  # the contacts of the pile as read, before the orders' round-off parts them
        contacts[curve] = int(solvers[curve].state.contact_count.numpy().sum())
        solvers[curve].run(steps=99)
    times = {c: [] for c in solvers}
    for _ in range(blocks):
        for c, s in solvers.items():
            t = time.perf_counter()
            s.run(steps=steps)
            times[c].append(time.perf_counter() - t)
    n = solvers["zyx"].model.particle_count
    out = {"pile": str(d), "n": n, "blocks": blocks, "steps": steps}
    for c, s in solvers.items():
        out[c] = {"best_ns": min(times[c]) / steps / n * 1e9, "median_ns": float(np.median(times[c])) / steps / n * 1e9,
                  **row_shape(s), "contacts": contacts[c]}
    return out


def page(rows, command: str) -> str:
    from rollsim.engine.builder import SORT_CURVES

    md = [f"# Storage along space-filling curves (`{command}`)", "", (__doc__ or "").split("\n\n", 2)[2].strip(), "",
          "## The step", "",
          "| pile | grains | order | best block [ns per particle-step] | median block [ns] | best over zyx's "
          "| median over zyx's | pair distance in storage, median (90 %) [slots] | owner row entries: mean ± sd "
          "(longest) | contacts |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        z = r["zyx"]
        for c in SORT_CURVES:
            v = r[c]
            md.append(f"| {r['pile']} | {r['n']} | {c} | {v['best_ns']:.1f} | {v['median_ns']:.1f} | "
                      f"{v['best_ns'] / z['best_ns']:.2f} | {v['median_ns'] / z['median_ns']:.2f} | "
                      f"{v['median_gap']:.0f} ({v['p90_gap']:.0f}) | {v['fill_mean']:.2f} ± {v['fill_std']:.2f} "
                      f"({v['fill_max']}) | {v['contacts']} |")
    # a curve pays on a pile where its best and its median block both beat zyx's; where they disagree, the
    # difference is within the blocks' spread
    verdict = {}
    for r in rows:
        for c in SORT_CURVES[1:]:
            b, m = r[c]["best_ns"] / r["zyx"]["best_ns"], r[c]["median_ns"] / r["zyx"]["median_ns"]
            verdict[(r["pile"], c)] = "faster" if b < 1 and m < 1 else "slower" if b > 1 and m > 1 else "within spread"
    label = {"faster": "Faster than zyx (best and median block alike)", "slower": "Slower than zyx (best and median "
             "block alike)", "within spread": "Within the blocks' spread of zyx (best and median block disagree)"}
    for kind, text in label.items():
        hits = [f"{c} on {p}" for (p, c), v in verdict.items() if v == kind]
        if hits:
            md += ["", f"{text}: {', '.join(hits)}."]
    pays = [c for c in SORT_CURVES[1:] if all(verdict[(r["pile"], c)] == "faster" for r in rows)]
    md += ["", f"A curve faster on every pile: {', '.join(pays)}." if pays
           else "No curve is faster on every pile: the solver's re-sorts keep zyx."]
    near = [r["zyx"]["median_gap"] / max(r[c]["median_gap"], 1.0) for r in rows for c in SORT_CURVES[1:]]
    if near and min(near) > 1 and not pays:
        md += ["", f"The curves keep a pair's partners {min(near):.0f}-{max(near):.0f}x nearer in storage (median "
               "distance) on every pile, and the step is not faster for it: the distance in storage alone does not set "
               "the step's time here."]
    same = all(len({r[c]["contacts"] for c in SORT_CURVES}) == 1 for r in rows)
    md += ["", "Every pile's contacts are the same in the three orders." if same
           else "**The contacts differ between orders on some pile.**"]
    return "\n".join(md) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--piles", type=Path, nargs="*",
                    default=[Path(f"out/pile-large/n{n}-sort1000") for n in (4000, 32000, 200000)])
    ap.add_argument("--blocks", type=int, default=5)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--doc", help="write the page")
    a = ap.parse_args(argv)
    for d in a.piles:
        if not (d / "final.vtu").exists():
            raise SystemExit(f"{d}/final.vtu is missing: make the piles with python bench/pile_large.py "
                             "--counts 4000 32000 200000 --sort-every 1000")
    rows = []
    for d in a.piles:
        rows.append(curve_row(d, a.blocks, a.steps))
        print(rows[-1], flush=True)
    text = page(rows, "python bench/pile_curves.py " + " ".join(argv if argv is not None else sys.argv[1:]))
    print(text)
    if a.doc:
        Path(a.doc).write_text(text)


if __name__ == "__main__":
    main()
