"""Steps per captured graph (``Solver.GRAPH_STEPS``) on the default pile: capturing against replaying.

    python bench/graph_steps.py [--graph-steps 1 2 5 10 25] [--rounds 3] [--case rough] [--doc docs/bench/graph-steps.md]

``Solver.run`` replays a chunk of steps as captured graphs of ``GRAPH_STEPS`` steps each
(``wp.ScopedCapture``).  Capturing a step records its launches in Python, which costs about as much as
launching them, and a solver captures its graphs again whenever the rows or the cell slots widen (a pour
widens its rows as the pile grows); replaying a graph costs one call from Python.  So a graph of G steps
costs its captures about G x (captures) x (one step's recording), and its replays (steps / G) x (one
replay): short graphs spend less on capture and more on replay calls.  The launches, and so the bits, are
the same for every G.

The default pile (``poured-pile --case CASE`` at the case's defaults, outputs off) is simulated in this
process once per G in each round, the G interleaved (a warm-up pile of 300 spheres first, so that every
kernel is compiled).  Measured per run: the time spent capturing (``Solver._capture``, wrapped), the
graphs captured, the replays (``wp.capture_launch`` calls), and the run's wall time (summary.json's: the
simulation alone); per G the medians over the rounds and each round's wall time over the default G's, side
by side.  Every run's pile must be the first's to the last digit (angle, height and final positions).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def runs(graph_steps, rounds: int, case: str) -> list[dict]:
    import warp as wp

    import rollsim.engine.solver as S
    from rollsim.params import resolve
    from rollsim.scenes import poured_pile as pp

    cfg = resolve(pp.PARAMS, pp.CASES, case, sets=["output.frame_interval=0", "output.render=false"])
    pp.simulate(dict(cfg, **{"pour.count": 300}))  # every kernel compiled before the first timed run
    capture, replay, rows = S.Solver._capture, wp.capture_launch, []
    count = {"capture_s": 0.0, "captures": 0, "replays": 0}

    def timed_capture(self, steps, outputs=True):
        t = time.perf_counter()
        g = capture(self, steps, outputs)
        count["capture_s"] += time.perf_counter() - t
        count["captures"] += 1
        return g

    def counted_replay(graph):
        count["replays"] += 1
        return replay(graph)

    default = S.Solver.GRAPH_STEPS
    S.Solver._capture, wp.capture_launch = timed_capture, counted_replay
    try:
        for r in range(rounds):
            for g in graph_steps:
                S.Solver.GRAPH_STEPS = g
                count.update(capture_s=0.0, captures=0, replays=0)
                summary, _, solver = pp.simulate(cfg)
                rows.append({"round": r, "graph_steps": g, **count, "wall": summary["wall_time_s"],
                             "steps": summary["steps"], "angle": summary["angle_of_repose_deg"],
                             "height": summary["pile_height"], "x": solver.state.particle_x.numpy().copy()})
                print({k: v for k, v in rows[-1].items() if k != "x"}, flush=True)
    finally:
        S.Solver._capture, wp.capture_launch, S.Solver.GRAPH_STEPS = capture, replay, default
    return rows


def page(rows, default: int, command: str) -> str:
    md = [f"# Steps per captured graph (`{command}`)", "", (__doc__ or "").split("\n\n", 2)[2].strip(), "",
          f"The solver's GRAPH_STEPS: {default}.", "",
          "| G [steps per graph] | runs | graphs captured | capture [s] (median) | replays | wall [s] (median; each round) "
          "| default G's wall / this (median; each round) | capture share of the wall |",
          "|---|---|---|---|---|---|---|---|"]
    gs = list(dict.fromkeys(r["graph_steps"] for r in rows))
    wall = {(r["graph_steps"], r["round"]): r["wall"] for r in rows}
    for g in gs:
        sel = [r for r in rows if r["graph_steps"] == g]
        ratios = [wall[(default, r["round"])] / r["wall"] for r in sel if (default, r["round"]) in wall]
        cap = float(np.median([r["capture_s"] for r in sel]))
        w = float(np.median([r["wall"] for r in sel]))
        walls = ", ".join(f"{r['wall']:.2f}" for r in sel)
        each = ", ".join(f"{v:.3f}" for v in ratios)
        md.append(f"| {g} | {len(sel)} | {sel[0]['captures']} | {cap:.3f} | {sel[0]['replays']} | {w:.2f} ({walls}) | "
                  + (f"{float(np.median(ratios)):.3f} ({each})" if ratios else "-") + f" | {cap / w:.3f} |")
    first = rows[0]
    same = all(r["angle"] == first["angle"] and r["height"] == first["height"] and np.array_equal(r["x"], first["x"])
               for r in rows)
    md += ["", f"Every run's pile: {first['steps']} steps, angle {first['angle']:.4f} deg; "
           + ("every run bitwise the first (angle, height, final positions)." if same
              else "**the runs differ: a graph length changed the result.**")]
    return "\n".join(md) + "\n"


def main(argv=None):
    from rollsim.engine.solver import Solver

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--graph-steps", type=int, nargs="+", default=[1, 2, 5, 10, 25])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--case", default="rough")
    ap.add_argument("--doc", help="write the page")
    a = ap.parse_args(argv)
    if any(g < 1 for g in a.graph_steps) or a.rounds < 1:
        raise SystemExit("--graph-steps and --rounds: integers >= 1")
    default = Solver.GRAPH_STEPS
    gs = list(dict.fromkeys([default, *a.graph_steps]))  # the default's walls are every ratio's reference
    rows = runs(gs, a.rounds, a.case)
    text = page(rows, default, "python bench/graph_steps.py " + " ".join(argv if argv is not None else sys.argv[1:]))
    print(text)
    if a.doc:
        Path(a.doc).write_text(text)


if __name__ == "__main__":
    main()
