"""The Hertz-Mindlin law's speed on the speed pack, side by side with LIGGGHTS 3.8 ``model hertz``, and its
cost over the linear law in each code: rollsim and LIGGGHTS alternate within each round (the machine is
shared and noisy: compare within a round), one core each.

Same pack (``scenes/speed_pack.py``), dt, skin, friction and epsd rolling resistance in all four; the
Hertz rows use E = ``E`` Pa, nu = 0.3, restitution 0.5 for grains and floor.  ``--doc FILE`` writes the page
(``docs/bench/hertz-speed.md``) headed by the command that wrote it.

    python bench/hertz_speed.py [--sizes 4000] [--steps 1000] [--rounds 3] [--doc docs/bench/hertz-speed.md]
"""

import argparse
import statistics
import sys
from pathlib import Path

from rollsim.scenes import speed_pack as sp
from rollsim.solver import Solver
from rollsim.studies.bench_speed import capture_chunks, check_sizes, liggghts_deck, run_liggghts

E, NU, E_REST = sp.E_HZ, sp.NU_HZ, sp.E_REST


def ours(x, k, hertz: bool, steps: int) -> float:
    """Wall seconds of ``steps`` steps (after 200 untimed)."""
    model, state = sp.build(x, k, law="hertz" if hertz else "linear")
    solver = Solver(model, state, dt=sp.DT)
    solver.run(steps=200)
    capture_chunks(solver, steps)  # the step's graphs captured before the timing, as rollsim bench speed does
    return solver.run(steps=steps)


def hertz_deck(x, k, steps, workdir: Path) -> Path:
    """The deck of ``rollsim bench speed``'s Hertz row (``model hertz``, the same rolling and friction)."""
    return liggghts_deck(x, k, steps, 200, workdir, rolling=True, law="hertz")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[4000])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default="out/hertz-speed", help="LIGGGHTS working folders")
    ap.add_argument("--doc")
    a = ap.parse_args()
    check_sizes(a.sizes, False)
    x1 = sp.settled_tile()
    lines = [f"{a.steps} timed steps per run after 200 untimed, {a.rounds} rounds, one core each; M particle-steps/s "
             "(best of the rounds) and ratios (median of the rounds' ratios). Hertz: E = "
             f"{E:g} Pa, nu = {NU}, e = {E_REST}, mu = {sp.MU}, epsd mu_r = {sp.MU_R}; linear: the speed pack's law.", "",
             "| N | rollsim linear | rollsim Hertz | LIGGGHTS hooke | LIGGGHTS hertz | speed rollsim / LIGGGHTS, linear | "
             "speed rollsim / LIGGGHTS, Hertz | Hertz / linear time, rollsim | Hertz / linear time, LIGGGHTS |",
             "|---|---|---|---|---|---|---|---|---|"]
    for n in a.sizes:
        k = sp.tiles(n)
        x = sp.tiled(x1, k)
        t = {key: [] for key in ("ours_lin", "ours_hz", "lg_lin", "lg_hz")}
        for r in range(a.rounds):
            t["ours_lin"].append(ours(x, k, False, a.steps))
            t["ours_hz"].append(ours(x, k, True, a.steps))
            wd = Path(a.out) / f"n{n}"
            liggghts_deck(x, k, a.steps, 200, wd / "hooke", rolling=True)
            t["lg_lin"].append(run_liggghts(wd / "hooke")["loop_s"])
            hertz_deck(x, k, a.steps, wd / "hertz")
            t["lg_hz"].append(run_liggghts(wd / "hertz")["loop_s"])
        rate = {key: n * a.steps / min(v) / 1e6 for key, v in t.items()}
        med = lambda num, den: statistics.median(p / q for p, q in zip(t[num], t[den]))  # noqa: E731
        lines.append(f"| {n} | {rate['ours_lin']:.2f} | {rate['ours_hz']:.2f} | {rate['lg_lin']:.2f} | "
                     f"{rate['lg_hz']:.2f} | x{med('lg_lin', 'ours_lin'):.2f} | x{med('lg_hz', 'ours_hz'):.2f} | "
                     f"x{med('ours_hz', 'ours_lin'):.2f} | x{med('lg_hz', 'lg_lin'):.2f} |")
        print(lines[-1], flush=True)
    if a.doc:
        from rollsim.io.output import write_text

        cmd = "python bench/hertz_speed.py " + " ".join(sys.argv[1:])
        write_text(a.doc, f"# Hertz-Mindlin speed, side by side with LIGGGHTS 3.8 (`{cmd}`)\n\n" + "\n".join(lines)
                   + "\n")
        print(f"wrote {a.doc}")


if __name__ == "__main__":
    main()
