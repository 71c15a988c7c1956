"""Partial list rebuilds on whole pours: every row at every rebuild against only the rows around the grains
that moved, side by side.

    python bench/pile_partial.py [--counts 4000 32000] [--fractions 0 0.25 0.375] [--rounds 3] [--out DIR]
                                 [--pair 200000] [--threads 20000] [--doc docs/bench/pile-partial.md]

Each count is the converged pile's set-up scaled as ``bench/pile_large.py`` scales it (``poured-pile --case
rough``: dt 4e-5 s, float32, the settle stop, re-sorted every 1000 steps), run with each
``neighbours.partial`` fraction (0: every row at every rebuild; f: the rows of the grains that moved more than
f x skin since their rows were built, and of those whose rows list them or come into their reach:
``kernels/neighbours.py``). A round runs every fraction once, one run at a time, ``rollsim run`` in a child
process (the wall time is summary.json's, the simulation alone); the rounds interleave the fractions, so a
ratio is of runs made minutes apart. ``--pair N`` runs the first two fractions at N at the same time, one core
each (the 2-core machine's two cores: a ratio under the same load; the one that ends first leaves the other
its last minutes alone, a little faster, so the pair's ratio understates the gain). ``--threads N`` pours N with one thread
and with two (``--threads 2``), for the first two fractions, in the same rounds. An existing run is reused. Every
fraction's final pile is compared with the first's, byte for byte (final.vtu): the rows list what is within
reach of their reference positions, so a partial rebuild changes no contact and no bit.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pile_large import QUIET, settings  # noqa: E402


def command(n: int, frac: float, out: Path, case: str, threads: int = 1) -> list[str]:
    sets = [a for k, v in settings(n).items() for a in ("--set", f"{k}={v:g}")]
    return [sys.executable, "-m", "rollsim", "run", "poured-pile", "--case", case, *QUIET, *sets, "--set",
            f"neighbours.partial={frac:g}", "--threads", str(threads), "--out", str(out), "--quiet"]


def summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def run(n: int, frac: float, out: Path, case: str, threads: int = 1) -> dict:
    if not (out / "summary.json").exists():
        subprocess.run(command(n, frac, out, case, threads), check=True, stdout=subprocess.DEVNULL)
    return summary(out)


def run_pair(n: int, fracs: list[float], outs: list[Path], case: str) -> list[dict]:
    """The fractions' runs at the same time, one process each."""
    procs = [subprocess.Popen(command(n, f, o, case), stdout=subprocess.DEVNULL)
             for f, o in zip(fracs, outs) if not (o / "summary.json").exists()]
    for p in procs:
        if p.wait() != 0:
            raise SystemExit(f"a run failed: {p.args}")
    return [summary(o) for o in outs]


def same_bits(a: Path, b: Path) -> bool:
    return (a / "final.vtu").read_bytes() == (b / "final.vtu").read_bytes()


def row_share(s: dict) -> str:
    """Rows rebuilt per rebuild, over the grains poured."""
    rows = s.get("list_rows_rebuilt")
    if rows is None:
        return "every moving grain's"
    return f"{rows / s['list_rebuilds'] / s['n_inserted']:.3f} ({s['list_partial_rebuilds']} of {s['list_rebuilds']} partial)"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[4000, 32000])
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.0, 0.25, 0.375])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--case", default="rough")
    ap.add_argument("--pair", type=int, nargs="*", default=[], help="counts run as one pair of simultaneous runs")
    ap.add_argument("--threads", type=int, nargs="*", default=[], help="counts poured on one thread and on two")
    ap.add_argument("--thread-rounds", type=int, default=None, help="rounds of those (default: --rounds)")
    ap.add_argument("--out", type=Path, default=Path("out/pile-partial"))
    ap.add_argument("--doc", help="write the page here")
    a = ap.parse_args(argv)
    res = {}
    t_rounds = a.rounds if a.thread_rounds is None else a.thread_rounds
    for rnd in range(max(a.rounds, t_rounds)):
        for n in a.counts if rnd < a.rounds else []:
            for f in a.fractions:
                out = a.out / f"n{n}-p{f:g}-r{rnd}"
                res[(n, f, rnd)] = (out, run(n, f, out, a.case))
                print(f"round {rnd}, N {n}, partial {f:g}: {res[(n, f, rnd)][1]['wall_time_s']:.1f} s", flush=True)
        for n in a.threads if rnd < t_rounds else []:
            for f in a.fractions[:2]:
                for t in (1, 2):
                    out = a.out / f"n{n}-p{f:g}-t{t}-r{rnd}"
                    res[(n, f, t, rnd)] = (out, run(n, f, out, a.case, t))
                    print(f"round {rnd}, N {n}, partial {f:g}, {t} threads: {res[(n, f, t, rnd)][1]['wall_time_s']:.1f} s",
                          flush=True)
    pairs = {}
    for n in a.pair:
        outs = [a.out / f"n{n}-p{f:g}-pair" for f in a.fractions[:2]]
        pairs[n] = list(zip(outs, run_pair(n, a.fractions[:2], outs, a.case)))
        print(f"pair N {n}: " + ", ".join(f"{s['wall_time_s']:.0f} s" for _, s in pairs[n]), flush=True)
    f0 = a.fractions[0]
    md = [f"# Partial list rebuilds on whole pours (`python bench/pile_partial.py {' '.join(argv if argv is not None else sys.argv[1:])}`)",
          "", (__doc__ or "").split("\n\n", 2)[2].strip(), "",
          "Machine: the 2-core machine these pages are measured on; the rounds' spread shows its noise.", "",
          f"| N poured | neighbours.partial | rounds | wall per round [s] | median [s] | partial {f0:g} / this, per round "
          "| median ratio | rebuilds | rows rebuilt per rebuild, over the grains poured | M particle-steps/s (median) "
          "| final pile bitwise that of partial 0 |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n in a.counts:
        for f in a.fractions:
            runs = [res[(n, f, r)] for r in range(a.rounds)]
            walls = [s["wall_time_s"] for _, s in runs]
            ratios = [res[(n, f0, r)][1]["wall_time_s"] / s["wall_time_s"] for r, (_, s) in enumerate(runs)]
            same = all(same_bits(res[(n, f0, r)][0], o) for r, (o, _) in enumerate(runs))
            s = runs[0][1]
            rate = statistics.median(x["particle_steps_per_s"] for _, x in runs) / 1e6
            md.append(f"| {n} | {f:g} | {a.rounds} | {', '.join(f'{w:.1f}' for w in walls)} | "
                      f"{statistics.median(walls):.1f} | {', '.join(f'{q:.3f}' for q in ratios)} | "
                      f"{statistics.median(ratios):.3f} | {s['list_rebuilds']} | {row_share(s)} | {rate:.2f} | "
                      f"{'yes' if same else 'NO'} |")
    for n, runs in pairs.items():
        (o0, s0), (o1, s1) = runs
        md.append(f"| {n} (the pair, at the same time) | {a.fractions[0]:g}, {a.fractions[1]:g} | 1 | "
                  f"{s0['wall_time_s']:.0f}, {s1['wall_time_s']:.0f} | - | {s0['wall_time_s'] / s1['wall_time_s']:.3f} | - | "
                  f"{s0['list_rebuilds']}, {s1['list_rebuilds']} | {row_share(s1)} | "
                  f"{s0['particle_steps_per_s'] / 1e6:.2f}, {s1['particle_steps_per_s'] / 1e6:.2f} | "
                  f"{'yes' if same_bits(o0, o1) else 'NO'} |")
    if a.threads:
        md += ["", "## One thread and two on a whole pour", "",
               "| N poured | neighbours.partial | one thread [s] (each round) | two threads [s] (each round) | one / two "
               "(each round) | median | over partial 0, one thread (median) | final piles bitwise: two threads, and "
               "partial 0's |", "|---|---|---|---|---|---|---|---|"]
        for n in a.threads:
            for f in a.fractions[:2]:
                w = {t: [res[(n, f, t, r)][1]["wall_time_s"] for r in range(t_rounds)] for t in (1, 2)}
                q = [x / y for x, y in zip(w[1], w[2])]
                base = [res[(n, f0, 1, r)][1]["wall_time_s"] / res[(n, f, 2, r)][1]["wall_time_s"] for r in range(t_rounds)]
                same = all(same_bits(res[(n, f0, 1, r)][0], res[(n, f, t, r)][0]) for r in range(t_rounds) for t in (1, 2))
                md.append(f"| {n} | {f:g} | {', '.join(f'{x:.1f}' for x in w[1])} | {', '.join(f'{x:.1f}' for x in w[2])} | "
                          f"{', '.join(f'{x:.3f}' for x in q)} | {statistics.median(q):.3f} | "
                          f"{statistics.median(base):.3f} | {'yes' if same else 'NO'} |")
    text = "\n".join(md) + "\n"
    print(text)
    if a.doc:
        Path(a.doc).write_text(text)


if __name__ == "__main__":
    main()
