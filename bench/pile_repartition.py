"""Two threads on a pour: the partition made anew at every list rebuild against kept through partial rebuilds.

    python bench/pile_repartition.py [--count 10000] [--every 0 8] [--rounds 3] [--doc docs/bench/pile-repartition.md]

The pour is the converged pile's set-up scaled to ``--count`` grains as ``bench/pile_large.py`` scales it
(``poured-pile --case rough``, its defaults: partial rebuilds at 0.25 of the skin), run with two threads in
this process's children, one at a time, with ``ThreadDriver.REPARTITION_EVERY`` set to each ``--every``
(0: a new partition at every rebuild; k: a partial rebuild keeps the partition, a full rebuild and every
k-th partial one make it anew: ``rollsim/engine/threads.py``); the rounds interleave the settings. The wall time is
the simulation's (the summary's). Any partition gives the same bits: every run must end with the same angle,
to the last digit.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pile_large import settings  # noqa: E402

CHILD = """
import json, sys
from rollsim.engine.threads import ThreadDriver
ThreadDriver.REPARTITION_EVERY = int(sys.argv[1])
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp
cfg = resolve(pp.PARAMS, pp.CASES, "rough", sets=sys.argv[3:])
s = pp.simulate(cfg, threads=int(sys.argv[2]))[0]
print(json.dumps({"wall": s["wall_time_s"], "rebuilds": s["list_rebuilds"], "angle": s["angle_of_repose_deg"]}))
"""


def run(every: int, threads: int, n: int) -> dict:
    sets = [f"{k}={v:g}" for k, v in settings(n).items()] + ["output.frame_interval=0", "output.render=false"]
    out = subprocess.run([sys.executable, "-c", CHILD, str(every), str(threads), *sets], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--count", type=int, default=10000)
    ap.add_argument("--every", type=int, nargs="+", default=[0, 8])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--doc", help="write the page here")
    a = ap.parse_args(argv)
    res = {}
    for r in range(a.rounds):
        res[("one", r)] = run(0, 1, a.count)
        print(f"round {r}, one thread: {res[('one', r)]['wall']:.2f} s", flush=True)
        for e in a.every:
            res[(e, r)] = run(e, 2, a.count)
            print(f"round {r}, two threads, REPARTITION_EVERY {e}: {res[(e, r)]['wall']:.2f} s", flush=True)
    angles = {v["angle"] for v in res.values()}
    e0 = a.every[0]
    md = [f"# Two threads: the partition kept through partial rebuilds (`python bench/pile_repartition.py "
          f"{' '.join(argv if argv is not None else sys.argv[1:])}`)", "", (__doc__ or "").split("\n\n", 2)[2].strip(), "",
          f"{a.count} grains poured, {res[(e0, 0)]['rebuilds']} list rebuilds; every run's angle the same to the last "
          f"digit: {'yes' if len(angles) == 1 else 'NO'}.", "",
          "| setting | wall [s] (each round) | median [s] | one thread / this (each round) | median |"
          f" REPARTITION_EVERY {e0} / this (each round) |", "|---|---|---|---|---|---|"]
    one = [res[("one", r)]["wall"] for r in range(a.rounds)]
    md.append(f"| one thread | {', '.join(f'{w:.2f}' for w in one)} | {statistics.median(one):.2f} | - | - | - |")
    for e in a.every:
        w = [res[(e, r)]["wall"] for r in range(a.rounds)]
        q = [x / y for x, y in zip(one, w)]
        b = [res[(e0, r)]["wall"] / y for r, y in enumerate(w)]
        md.append(f"| two threads, REPARTITION_EVERY {e} | {', '.join(f'{x:.2f}' for x in w)} | "
                  f"{statistics.median(w):.2f} | {', '.join(f'{x:.3f}' for x in q)} | {statistics.median(q):.3f} | "
                  f"{', '.join(f'{x:.3f}' for x in b)} |")
    text = "\n".join(md) + "\n"
    print(text)
    if a.doc:
        Path(a.doc).write_text(text)


if __name__ == "__main__":
    main()
