"""Work against precision at pile level: what each lever of a pile's cost does to its angle.

    python bench/pile_cost.py --sweeps out/pile-cost [out/... ...] [--timing out/pile-cost-timing [...]]
                              [--sizes out/pile-cost-n] [--ensemble out/pile-ensemble4]
                              [--threads RUN1 RUN2] [--doc docs/bench/pile-cost.md]

Each sweep directory holds ensembles of the default converged pile (``poured-pile --case rough``) that
differ in the levers (time step, precision, settling, the neighbour lists' skin, sleeping grains:
``rollsim/studies/pile_cost.py``), one ensemble per point of the sweep, each of K seeds;
``bench/pile_cost.py`` reads the finished runs of them all.  The reference ensemble is float64, dt = 1e-5
s, the scene's own settling (kinetic energy per particle below settle.ke = 1e-10 J for settle.hold = 0.05
s), the builder's skin (0.2 r) and nothing asleep; an ensemble with exactly 1 s of settling (settle.ke =
1e-30, settle.hold = settle.max_time = 1) validates that criterion.  A setting timed without an ensemble
of its own that differs from one only in the skin takes that one's angles: the skin changes no bit of a
pile.  For every other ensemble the page gives the settings it changes, its angle (mean with its
95 % half-width), the difference of means against the reference with the 95 % interval of Welch's t
(the difference is called *equal* when the interval holds 0, and *within 0.5 deg* when the whole interval
lies inside +-0.5 deg), the same for 2H/D and the pile height, and the mean wall time per run with its
ratio to the reference's.  The wall times come from ``--timing DIR``, one sweep that runs every ensemble's
settings on the same seeds side by side (the same machine load; each run on one core, two at a time, the
machine otherwise idle); without it, from the ensembles' own runs, whose sweeps ran at other times.  The sweeps' own commands are printed at the top, rebuilt from their sweep.json.

``--sizes DIR``: a sweep of the pile-size preset's sizes (``--zip pour.count=... base.radius=...
pour.radius=... pour.rate=...``) with the new defaults: the mean wall time per run at each N and the
exponent of time against N (a least-squares line through log t against log N, with its 95 % interval),
beside the wall times per run that ``docs/pile-size.md`` (float64, dt 1e-5 s) gives for the same N.

``--ensemble DIR``: an ensemble of the default pile (``rollsim sweep poured-pile --case rough --seeds K``),
whose sweep wall time on the machine's cores is the last of the targets the page checks.

``--threads RUN1 RUN2``: one configuration run with ``--threads 1`` and ``--threads 2`` (one after the
other, the machine otherwise idle): both wall times, their ratio, and whether the piles are bitwise equal.
"""

import argparse
import json
import math
import re
import sys
from pathlib import Path

from rollsim.app.status import sweep_command
from rollsim.runs.rundir import read_summary
from rollsim.measure.stats import mean_ci, slope_ci
from rollsim.studies import pile_cost
from rollsim.studies.pile_cost import LEVERS, REFERENCE, key_of
from rollsim.studies.pile_size import welch

ROOT = Path(__file__).resolve().parents[1]

def ensembles(sweeps: list[Path], base: dict | None = None) -> tuple[dict, list[str]]:
    """(levers -> the finished runs' summaries, the sweeps' commands): ``rollsim.studies.pile_cost.ensembles``."""
    return pile_cost.ensembles(sweeps, base), [sweep_command(d, json.loads((d / "sweep.json").read_text()))
                                               for d in sweeps]


def describe(key: tuple) -> str:
    cfg = dict(zip(LEVERS, key))
    parts = []
    if cfg["time.dt"] != REFERENCE["time.dt"]:
        parts.append(f"dt {cfg['time.dt']:g} s")
    if cfg["precision"] != REFERENCE["precision"]:
        parts.append(cfg["precision"])
    if any(cfg[k] != REFERENCE[k] for k in ("settle.ke", "settle.hold", "settle.max_time")):
        parts.append(f"exactly {cfg['settle.max_time']:g} s of settling" if cfg["settle.ke"] < 1e-20 else
                     f"settled at KE < {cfg['settle.ke']:g} J per particle for {cfg['settle.hold']:g} s "
                     f"(at most {cfg['settle.max_time']:g} s)")
    if cfg["neighbours.skin"] != REFERENCE["neighbours.skin"]:
        parts.append(f"skin {cfg['neighbours.skin']:g} r")
    if cfg["sleep.speed"]:
        parts.append(f"asleep when below {cfg['sleep.speed'] * 1e3:g} mm/s for {cfg['sleep.time'] * 1e3:g} ms")
    return ", ".join(parts) or "reference"


def page_walls(page: Path) -> dict:
    """N -> the wall time per run of the pile-size page's table (its last column)."""
    out = {}
    for line in page.read_text().splitlines():
        m = re.match(r"\| (\d+) \|", line)
        if m and line.count("|") > 10:
            out[int(m.group(1))] = float(line.rstrip(" |").rsplit("|", 1)[1])
    return out


def size_runs(d: Path) -> dict:
    """N -> the finished runs' summaries of the ``--sizes`` sweep in d."""
    state = json.loads((d / "sweep.json").read_text())
    by = {}
    for p in state["points"]:
        s = read_summary(d / "points" / p["id"])
        if s:
            by.setdefault(int(s["config"]["pour.count"]), []).append(s)
    return by


def cost_against_n(d: Path, by: dict, before: tuple[Path, dict] | None = None) -> list[str]:
    """The section of ``--sizes``: wall time per run against N (``by``: ``size_runs``), and the fitted
    exponents; ``before``: (DIR, its ``size_runs``) of the same sizes at other settings, as a column."""
    state = json.loads((d / "sweep.json").read_text())
    today = page_walls(ROOT / "docs" / "pile-size.md")
    cfg = next(iter(by.values()))[0]["config"]
    other = ""
    if before:
        ocfg = next(iter(before[1].values()))[0]["config"]
        other = f" {describe(key_of(ocfg))} [s] |"
    rows = [f"| N | runs | wall per run [s] |{other} docs/pile-size.md [s] | ratio to pile-size.md |",
            "|---|---|---|---|---|" + ("---|" if before else "")]
    xs, ys, xt, yt = [], [], [], []
    for n in sorted(by):
        w = mean_ci([s["wall_time_s"] for s in by[n]])[0]
        old = today.get(n)
        was = ""
        if before:
            o = before[1].get(n)
            was = f" {mean_ci([s['wall_time_s'] for s in o])[0]:.1f} |" if o else " - |"
        rows.append(f"| {n} | {len(by[n])} | {w:.1f} |{was} {old if old is not None else '-'} | "
                    f"{f'{old / w:.1f}' if old else '-'} |")
        xs += [math.log(n)] * len(by[n])
        ys += [math.log(s["wall_time_s"]) for s in by[n]]
        if old:
            xt.append(math.log(n))
            yt.append(math.log(old))
    b, hb, _ = slope_ci(xs, ys)
    bt, hbt, _ = slope_ci(xt, yt)
    lines = ["", "## Cost against N", "", f"`{sweep_command(d, state)}`: the pile-size preset's sizes with "
             f"{describe(key_of(cfg))} (rolling.mu_r {cfg['rolling.mu_r']:g}), each run on one core, two at a time"
             + (f"; beside them the same sizes with {describe(key_of(ocfg))} (`{sweep_command(before[0], json.loads((before[0] / 'sweep.json').read_text()))}`)"
                if before else "") + ".", "", *rows, ""]
    if before:
        bx = [math.log(n) for n in sorted(before[1]) for _ in before[1][n]]
        bw = [math.log(s["wall_time_s"]) for n in sorted(before[1]) for s in before[1][n]]
        bb, hbb, _ = slope_ci(bx, bw)
    return [*lines,
            f"Wall time grows as N^{b:.2f} ± {hb:.2f} (95 %, least squares of log t on log N over the runs)"
            + (f"; at the other settings as N^{bb:.2f} ± {hbb:.2f}" if before else "")
            + f"; the pile-size page's times as N^{bt:.2f} ± {hbt:.2f}."]


def threads_section(runs: list[Path]) -> list[str]:
    """``--threads DIR DIR``: one configuration run on one thread and on two (``rollsim run ... --threads``),
    one after the other on the otherwise idle machine: their wall times, the ratio, and whether the final
    piles are bitwise equal."""
    got = []
    for d in runs:
        s = read_summary(d)
        if not s:
            sys.exit(f"{d}: not a finished run")
        got.append((d, s, (d / "final.vtu").read_bytes()))
    cfgs = [{k: v for k, v in s["config"].items() if not k.startswith("output.")} for _, s, _ in got]
    if any(c != cfgs[0] for c in cfgs):
        sys.exit("--threads: the runs must be of one configuration")
    rows = ["| run | threads | particles | wall [s] | one thread / this |", "|---|---|---|---|---|"]
    w1 = next(s["wall_time_s"] for _, s, _ in got if s["thread_steps"] == {"1": s["steps"]})
    for d, s, _ in got:
        t = ", ".join(f"{k} ({v} steps)" for k, v in s["thread_steps"].items())
        rows.append(f"| `{d}` | {t} | {s['n_in_pile']} in the pile | {s['wall_time_s']:.0f} | {w1 / s['wall_time_s']:.2f} |")
    same = all(b == got[0][2] for _, _, b in got)
    c = got[0][1]["config"]
    return ["", "## Two threads on a large pile", "",
            f"The same {c['pour.count']}-sphere pour at the defaults (`rollsim run poured-pile` with the settings "
            f"of each run's config.toml, `--threads 1` and `--threads 2`), one after the other on the otherwise "
            f"idle 2-core machine; final piles {'bitwise equal' if same else '**not** bitwise equal'} "
            f"(final.vtu).", "", *rows]


def targets(groups, timing, ref_key, sizes: dict | None, ensemble: Path | None) -> list[str]:
    """The targets against what the page measured, for the defaults of ``poured-pile --case rough``."""
    from rollsim.params import configure
    from rollsim.runs.registry import get_scene

    default = key_of(configure(get_scene("poured-pile"), "rough"))
    rows = ["", "## Targets", "", "| target | measured | met |", "|---|---|---|"]
    runs = (timing or groups).get(default)
    if runs:
        w = mean_ci([r["wall_time_s"] for r in runs])[0]
        rows.append(f"| the default 4000-sphere pile in <= 30 s on one core | {w:.1f} s a run | "
                    f"{'yes' if w <= 30 else 'no'} |")
    if default in groups and ref_key in groups:
        d, dh = welch([r["angle_of_repose_deg"] for r in groups[default]],
                      [r["angle_of_repose_deg"] for r in groups[ref_key]])
        rows.append(f"| the defaults' ensemble within +-0.5 deg of the reference (interval inside +-0.5 and holding 0) | "
                    f"{d:+.2f} ± {dh:.2f} deg (n = {len(groups[default])} and {len(groups[ref_key])}) | "
                    f"{'yes' if abs(d) <= dh and abs(d) + dh <= 0.5 else 'no'} |")
    big = (sizes or {}).get(20000)
    if big:
        w = mean_ci([s["wall_time_s"] for s in big])[0]
        rows.append(f"| a 20 000-sphere pile in <= 6 min | {w:.0f} s a run ({len(big)} runs) | "
                    f"{'yes' if w <= 360 else 'no'} |")
    if ensemble is not None:
        st = json.loads((ensemble / "sweep.json").read_text())
        w = st.get("wall_time_total_s", st.get("wall_time_s"))
        rows.append(f"| a 4-seed ensemble of the default pile in <= 90 s on 2 cores (`{sweep_command(ensemble, st)}`) | "
                    f"{w:.0f} s for {len(st['points'])} runs (the sweep's wall, Dask's start included) | "
                    f"{'yes' if w <= 90 else 'no'} |")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sweeps", nargs="+", required=True, type=Path)
    ap.add_argument("--timing", nargs="+", type=Path, default=[],
                    help="sweeps of the ensembles' settings side by side with the reference, for the wall times")
    ap.add_argument("--sizes", type=Path, help="a sweep of the pile-size preset's sizes at the new defaults")
    ap.add_argument("--sizes-before", type=Path, help="the same sizes at other settings, as a column beside them")
    ap.add_argument("--ensemble", type=Path, help="an ensemble sweep of the default pile, for its wall time")
    ap.add_argument("--threads", nargs=2, type=Path, metavar="RUN",
                    help="two run directories of one configuration, on one thread and on two")
    ap.add_argument("--doc")
    a = ap.parse_args(argv)
    groups, commands = ensembles(a.sweeps)
    base = next(iter(groups.values()))[0]["config"]
    timings = [ensembles([d], base) for d in a.timing]  # [(key -> runs, [command])], one per sweep
    timing_cmd = [c for _, cmds in timings for c in cmds]
    ref_key = tuple(REFERENCE[k] for k in LEVERS)
    if ref_key not in groups:
        sys.exit("no finished run of the reference ensemble (float64, dt 1e-5 s, the scene's settling)")
    ref = groups[ref_key]

    def col(runs, key):
        return [float(s[key]) for s in runs]

    def wall_of(key):
        """(wall per run, reference's wall / this one): from the last timing sweep that ran this setting
        beside the reference, else from the ensemble's own runs against the reference ensemble's."""
        for t, _ in reversed(timings):
            if key in t and ref_key in t:
                w = mean_ci(col(t[key], "wall_time_s"))[0]
                return w, mean_ci(col(t[ref_key], "wall_time_s"))[0] / w
        w = mean_ci(col(groups[key], "wall_time_s"))[0]
        return w, mean_ci(col(groups[ref_key], "wall_time_s"))[0] / w

    timing = {k: v for t, _ in timings for k, v in t.items()}  # every setting timed side by side
    limit = ref[0]["dt_limit"]
    rows = ["| ensemble | n | angle [deg] | vs reference (Welch 95 %) | 2H/D vs reference | height vs reference "
            "[mm] | settled after pour [s] | wall per run [s] | wall ratio ref / this |",
            "|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(groups, key=lambda k: (k != ref_key, -mean_ci(col(groups[k], "wall_time_s"))[0])):
        runs = groups[key]
        m, _, h, n = mean_ci(col(runs, "angle_of_repose_deg"))
        wall, ratio = wall_of(key)
        settle = mean_ci([s["sim_time"] - s["pour_time"] for s in runs])[0]
        name = describe(key) + (f" ({key[0] / limit:.2f} of the limit)" if key[0] != ref_key[0] else "")
        if key == ref_key:
            rows.append(f"| **reference**: float64, dt 1e-5 s ({1e-5 / limit:.2f} of the limit), settled at KE < 1e-10 J "
                        f"per particle for 0.05 s | "
                        f"{n} | {m:.2f} ± {h:.2f} | | | | {settle:.2f} | {wall:.0f} | 1 |")
            continue
        cells = []
        for q, scale in (("angle_of_repose_deg", 1.0), ("height_diameter_angle_deg", 1.0), ("pile_height", 1e3)):
            d, dh = welch([v * scale for v in col(runs, q)], [v * scale for v in col(ref, q)])
            cells.append(f"{d:+.2f} ± {dh:.2f}")
        d, dh = welch(col(runs, "angle_of_repose_deg"), col(ref, "angle_of_repose_deg"))
        verdict = ("equal" if abs(d) <= dh else "**differ**") + (", within 0.5°" if abs(d) + dh <= 0.5 else "")
        cells[0] += f" ({verdict})"
        rows.append(f"| {name} | {n} | {m:.2f} ± {h:.2f} | {' | '.join(cells)} | {settle:.2f} | {wall:.1f} | "
                    f"{ratio:.2f} |")
    # a timed setting without an ensemble of its own that differs from one only in the skin: the skin changes
    # no bit of a pile (tests/test_pile.py), so that ensemble is its ensemble
    skin_at = LEVERS.index("neighbours.skin")
    for key in timing:
        if key in groups:
            continue
        same = [g for g in groups if g[:skin_at] + g[skin_at + 1:] == key[:skin_at] + key[skin_at + 1:]]
        if not same:
            continue
        wall, ratio = wall_of(key)
        rows.append(f"| {describe(key)} | - | the same bits as \"{describe(same[0])}\" (the skin changes which pairs the "
                    f"rows list, not which touch) | | | | | {wall:.1f} | {ratio:.2f} |")
    cmd = "python bench/pile_cost.py " + " ".join(sys.argv[1:] if argv is None else argv)
    lines = [f"# Work against precision on the converged pile (`{cmd}`)", "",
             f"The default converged pile (`poured-pile --case rough`: {ref[0]['config']['pour.count']} spheres, "
             f"mu_r = {ref[0]['config']['rolling.mu_r']:g}), one ensemble per row, each run on one core, two at a time; "
             f"the stability limit is {limit:.3g} s. The runs:", ""]
    lines += [f"    {c}" for c in commands]
    if timings:
        lines += ["", "The wall times per run: the same seeds of each setting and of the reference, side by side "
                      "in one sweep (a setting's ratio is to the reference of its own sweep; a setting in "
                      "several takes the last):", "", *[f"    {c}" for c in timing_cmd]]
    lines += ["", *rows]
    sizes = size_runs(a.sizes) if a.sizes else None
    if sizes:
        lines += cost_against_n(a.sizes, sizes, (a.sizes_before, size_runs(a.sizes_before)) if a.sizes_before else None)
    if a.threads:
        lines += threads_section(a.threads)
    lines += targets(groups, timing, ref_key, sizes, a.ensemble)
    lines.append("")
    text = "\n".join(lines)
    print(text)
    if a.doc:
        from rollsim.io.output import write_text

        write_text(a.doc, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
