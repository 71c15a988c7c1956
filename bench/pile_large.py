"""Scale on one machine: the default pile poured at a large N beside the converged 4000, one thread.

    python bench/pile_large.py [--counts 4000 200000] [--sort-every 0 1000] [--out DIR] [--doc docs/bench/pile-large.md]

Each count is the converged pile's set-up (``docs/pile-size.md``: 4000 spheres, base radius 94.1 mm, pour
cylinder 28.2 mm, 7084 spheres/s) scaled as the pile-size preset scales it: lengths as N^(1/3), the pour
rate as N^(2/3) (the same pour height per second over a base of area ~ N^(2/3)); every other setting the
case's default (``poured-pile --case rough``: dt 4e-5 s, float32, the settle stop), with each re-sort
interval asked for (``neighbours.sort_every``, steps; 0: the grains stay in the slots they were poured
into, in the order they arrived; ``rollsim/engine/reorder.py``). One run at a time,
``rollsim run`` in a child process: its wall time and particle-steps per second from summary.json (the
simulation alone), its peak resident memory (``getrusage`` of the child: the whole process, Python, Warp
and the host copies included), and the device arrays per particle (``Model.bytes_per_particle`` with the cell table: as the run ended,
in its summary, the rows widened as the pile grew, and as the same configuration's model is allocated
before the pour, built apart), and what they are made of as the run ended: the entries per row (each row
as wide as the longest, ``Solver._widen_rows``) and the places per cell slot (``builder.cell_places``), with
the times each was widened. An existing run is reused (its memory is then not measured), a stopped one
resumed; ``--partial`` reports a run that has not ended from its last checkpoint instead: its steps,
particle-steps and wall time so far.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
from pathlib import Path

BASE = {"pour.count": 4000, "base.radius": 0.0941, "pour.radius": 0.02823, "pour.rate": 7084.0}
QUIET = ["--set", "output.frame_interval=0", "--set", "output.render=false"]


def settings(n: int) -> dict:
    s = n / BASE["pour.count"]
    return {"pour.count": n, "base.radius": round(BASE["base.radius"] * s ** (1 / 3), 5),
            "pour.radius": round(BASE["pour.radius"] * s ** (1 / 3), 5),
            "pour.rate": round(BASE["pour.rate"] * s ** (2 / 3), 1)}


def so_far(out: Path) -> dict | None:
    """A run stopped before its end (no summary.json), from its last checkpoint's meta: the steps, the
    particle-steps and the wall time so far, and where the pour was; None without a checkpoint."""
    from rollsim.io.checkpoint import latest_meta

    found = latest_meta(out)  # the newest checkpoint that verifies whole
    if found is None:
        return None
    meta = found[1]
    loop = meta["loop"]
    return {"partial": meta["progress"], "steps": meta["steps_done"], "wall_time_s": loop["wall_time_s"],
            "particle_steps_per_s": loop["particle_steps"] / loop["wall_time_s"], "n_inserted": meta["pour"]["inserted"],
            "angle_of_repose_deg": float("nan"), "settled": False, "peak_rss_bytes": None,
            "device_bytes_per_particle": float("nan")}


def run(n: int, out: Path, case: str, partial: bool = False, sort_every: int | None = None) -> dict:
    sets = [a for k, v in settings(n).items() for a in ("--set", f"{k}={v:g}")]
    if sort_every is not None:
        sets += ["--set", f"neighbours.sort_every={sort_every}"]
    rss = None
    if not (out / "summary.json").exists() and partial and so_far(out) is not None:
        return so_far(out) | {"device_bytes_at_start": device_bytes(n, case)}
    if not (out / "summary.json").exists():
        before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        # a run stopped partway (its checkpoints kept) is resumed, bitwise the uninterrupted one
        cmd = ["run", "--resume", str(out)] if (out / "checkpoints").is_dir() and any((out / "checkpoints").iterdir()) \
            else ["run", "poured-pile", "--case", case, *QUIET, *sets, "--out", str(out)]
        subprocess.run([sys.executable, "-m", "rollsim", *cmd], check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        rss = after * 1024 if after > before else None  # KB on Linux; only a new maximum is this child's
    s = json.loads((out / "summary.json").read_text())
    return s | {"peak_rss_bytes": rss, "device_bytes_at_start": device_bytes(n, case)}


def device_bytes(n: int, case: str) -> float:
    """The device arrays per particle of the run's configuration, its model built apart (not run)."""
    from rollsim.params import configure
    from rollsim.scenes import poured_pile

    sets = [f"{k}={v:g}" for k, v in settings(n).items()] + [q for q in QUIET[1::2]]
    solver = poured_pile.build(configure(poured_pile, case, sets=sets), 1)[0]
    return solver.model.bytes_per_particle(solver.state, cells=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[4000, 200000])
    ap.add_argument("--case", default="rough")
    ap.add_argument("--sort-every", type=int, nargs="+", default=[None],
                    help="re-sort intervals (neighbours.sort_every, steps): a row per count and interval")
    ap.add_argument("--out", type=Path, default=Path("out/pile-large"))
    ap.add_argument("--doc", help="write the table as a markdown page")
    ap.add_argument("--partial", action="store_true", help="report a run that has not ended from its last "
                    "checkpoint (its rate so far) instead of resuming it")
    a = ap.parse_args(argv)
    rows = []
    for n, every in ((n, e) for n in a.counts for e in a.sort_every):
        s = run(n, a.out / (f"n{n}" if every is None else f"n{n}-sort{every}"), a.case, a.partial, every)
        rows.append((n, every, s))
        print(f"N {n}, sort every {every}: {s['wall_time_s']:.1f} s, {s['steps']} steps, "
              f"{s['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s, angle {s['angle_of_repose_deg']:.2f} deg" + (
                  f" (not ended: {s['partial']})" if s.get("partial") else ""), flush=True)
    ref = rows[0][2]["particle_steps_per_s"]
    md = [f"# Scale on one machine (`python bench/pile_large.py {' '.join(argv if argv is not None else sys.argv[1:])}`)",
          "", (__doc__ or "").split("\n\n", 2)[2].strip(), "",
          "| N poured | settings | grains in all (with the base) | steps | wall [s] | M particle-steps/s | over the "
          f"first row | peak resident memory [MB] | device arrays per particle at the end (at the start) [B] | "
          "entries per row (widenings) | places per cell slot (widenings), slots | angle [deg] | settled |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, every, s in rows:
        st = ", ".join(f"{k} {v:g}" for k, v in settings(n).items() if k != "pour.count")
        st += "" if every is None else f", neighbours.sort_every {every}"
        rss = "not measured (an existing or unfinished run)" if s["peak_rss_bytes"] is None else f"{s['peak_rss_bytes'] / 2 ** 20:.0f}"
        grains = f"{s['n_inserted'] + s['n_base_particles']}" if "n_base_particles" in s else \
            f"not ended: {s['partial']} (its last checkpoint)"
        md.append(f"| {n} | {st} | {grains} | {s['steps']} | {s['wall_time_s']:.1f} | "
                  f"{s['particle_steps_per_s'] / 1e6:.2f} | {s['particle_steps_per_s'] / ref:.2f} | {rss} | "
                  + ("- " if s.get("partial") else f"{s['device_bytes_per_particle']:.0f} ")
                  + f"({s['device_bytes_at_start']:.0f}) | "
                  + (f"{s['contact_slots']} ({s['row_widenings']}) | {s['cell_places']} ({s['cell_widenings']}), "
                     f"{s['cell_slots']} | " if "contact_slots" in s else "- | - | ")
                  + ("- | - |" if s.get("partial") else f"{s['angle_of_repose_deg']:.2f} | {s['settled']} |"))
    text = "\n".join(md) + "\n"
    print(text)
    if a.doc:
        Path(a.doc).write_text(text)


if __name__ == "__main__":
    main()
