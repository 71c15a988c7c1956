"""The laboratory protocols side by side (docs/protocols.md): the poured pile at its rate and at half of
it, the lifting cylinder, the funnel, and the rotating drum's dynamic angle (the periodic slice, and the
closed drum's wall and bulk views), at mu_r = 0.1 and 0.4 (mu = 0.5), 4 seeds each; the lifting cylinder
against its lifting speed and its diameter (at a fixed fill and at a fixed fill aspect ratio), the drum
against its rotation speed, the funnel at two feed rates, at three outlet heights at a fixed feed, and
scaled whole at three sizes with its feed (its size study; ``--case funnel-large`` the converged one).

    python bench/protocols.py --out out/protocols --doc docs/protocols.md

runs (or resumes: each is a ``rollsim sweep`` directory) the sweeps below and writes the page from them;
``--report-only`` writes the page from what has finished.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
QUIET = ["--set", "output.frame_interval=0", "--set", "output.render=false"]
MU_R = ["--grid", "rolling.mu_r=0.1,0.4"]
SEEDS = 4
SWEEPS = {  # name -> the sweep's arguments (in the order they run: the side by side first)
    "pour": ["poured-pile", "--case", "rough", *MU_R, "--seeds", str(SEEDS)],
    "lifting": ["poured-pile", "--case", "lifting-cylinder", *MU_R, "--seeds", str(SEEDS)],
    "drum": ["drum", "--case", "drum", *MU_R, "--seeds", str(SEEDS)],
    "funnel": ["poured-pile", "--case", "funnel", *MU_R, "--seeds", str(SEEDS)],
    "pour-half": ["poured-pile", "--case", "rough", "--set", "pour.rate=3542", *MU_R, "--seeds", str(SEEDS)],
    "lifting-speed": ["poured-pile", "--case", "lifting-cylinder", "--grid", "cylinder.speed=0.025,0.1",
                      "--seeds", str(SEEDS)],
    "drum-speed": ["drum", "--case", "drum", "--grid", "drum.rpm=5,15", "--seeds", "3"],
    "funnel-slow": ["poured-pile", "--case", "funnel", "--set", "pour.rate=1771", "--seeds", str(SEEDS)],
    # the case's precision said, as the float32 sweep it is compared with (bench/drum_estimators.py) says its own
    "drum-closed": ["drum", "--case", "closed", "--set", "precision=float64", *MU_R, "--seeds", str(SEEDS)],
    # N and the pour scaled with D^3 and D: the fill's aspect ratio H / D that of the 80 mm case
    "lifting-aspect": ["poured-pile", "--case", "lifting-cylinder", "--zip", "cylinder.diameter=0.06,0.1",
                       "--zip", "pour.count=1688,7813", "--zip", "pour.radius=0.0225,0.0375",
                       "--zip", "base.radius=0.0706,0.1176", "--set", "cylinder.height=0.25", "--seeds", str(SEEDS)],
    # the funnel raised: a larger cone under it (pour.count a cap: the feed stops when it reaches the outlet)
    "funnel-size": ["poured-pile", "--case", "funnel", "--zip", "funnel.height=0.03,0.045,0.06",
                    "--zip", "pour.z=0.07,0.085,0.1", *MU_R,
                    "--set", "pour.count=16000", "--set", "base.radius=0.15", "--seeds", str(SEEDS)],
    # the whole funnel scaled by s = 1, 1.5, 2 (outlet, heights, feed cylinder) and its feed by s^2, as the
    # pile-size preset scales the pour: the same feed per area of the cone at every size
    "funnel-scaled": ["poured-pile", "--case", "funnel", "--zip", "funnel.outlet=0.04,0.06,0.08",
                      "--zip", "funnel.height=0.03,0.045,0.06", "--zip", "funnel.length=0.06,0.09,0.12",
                      "--zip", "pour.radius=0.025,0.0375,0.05", "--zip", "pour.z=0.07,0.105,0.14",
                      "--zip", "pour.rate=3542,7970,14168", *MU_R, "--set", "pour.count=20000",
                      "--set", "base.radius=0.15", "--seeds", str(SEEDS)],
    # float64 against the cases' float32 (inherited from the rough pile, where pile-cost showed it equal)
    "funnel-large-float64": ["poured-pile", "--case", "funnel-large", *MU_R, "--set", "precision=float64",
                             "--seeds", str(SEEDS)],  # (the case's own precision: its runs are the case's)
    "lifting-float64": ["poured-pile", "--case", "lifting-cylinder", *MU_R, "--set", "precision=float64",
                        "--seeds", str(SEEDS)],
    "lifting-diameter": ["poured-pile", "--case", "lifting-cylinder", "--zip", "cylinder.diameter=0.06,0.1",
                         "--zip", "pour.radius=0.025,0.03", "--seeds", str(SEEDS)],
}


def run_sweeps(out: Path, only=None, sweeps=None):
    """Run (or resume) each sweep (``sweeps``: name -> arguments, default this page's SWEEPS) as ``rollsim
    sweep`` does, in this process; stop at one that fails."""
    from rollsim.app.cli import main as rollsim

    for name, args in (SWEEPS if sweeps is None else sweeps).items():
        if only and name not in only:
            continue
        argv = ["sweep", *args, *QUIET, "--out", str(out / name)]
        print("rollsim " + " ".join(argv), flush=True)
        if rollsim(argv) != 0:
            raise SystemExit(f"the sweep {name} did not finish (rerun to retry its failed points): {out / name}")


def runs(d: Path) -> list[dict]:
    """Every finished run of sweep ``d``: its sweep.csv row (numbers as floats) with the numbers and flags of
    its summary.json (points/ID/summary.json)."""
    p = d / "sweep.csv"
    if not p.exists():
        return []
    out = []
    with open(p) as f:
        for row in csv.DictReader(f):
            r = {}
            for k, v in row.items():
                try:
                    r[k] = float(v)
                except (TypeError, ValueError):
                    r[k] = v
            summary = d / "points" / str(row.get("id")) / "summary.json"
            if summary.exists():
                import json

                for k, v in json.loads(summary.read_text()).items():
                    if isinstance(v, (bool, int, float)) and k not in r:
                        r[k] = float(v)
            out.append(r)
    return out


def mean_ci(values) -> tuple[float, float, int]:
    from rollsim.measure.stats import mean_ci as mci

    v = [x for x in values if isinstance(x, float) and math.isfinite(x)]
    if len(v) < 2:
        return (v[0] if v else math.nan), math.nan, len(v)
    m, _, half, n = mci(v)  # (mean, sd, 95 % half-width, n)
    return m, half, n


def welch(a, b) -> tuple[float, float]:
    """The difference of the means a - b (finite values) and its Welch 95 % half-width."""
    from rollsim.studies.pile_size import welch as welch_ci

    return welch_ci([x for x in a if math.isfinite(x)], [x for x in b if math.isfinite(x)])


def trend(x, y, what: str, unit: str) -> str:
    """A sentence: the least-squares slope of y against x over every run, with its 95 % interval."""
    from rollsim.measure.stats import slope_ci

    b, h, _ = slope_ci(x, y)
    n = sum(1 for v in y if math.isfinite(v))
    if not math.isfinite(h):
        return f"\n{what}: too few runs for a slope (n = {n}).\n"
    verdict = "no trend at 95 %" if abs(b) <= h else ("it rises" if b > 0 else "it falls")
    return f"\nSlope of {what}: {b:+.4g} ± {h:.2g} {unit} (95 %, n = {n} runs): {verdict}.\n"


def top_fraction(d: Path, r: dict) -> float:
    """A pile run's top radius over its base radius (``rollsim.measure.repose``: a truncated cone above TRUNCATED):
    its summary's, or measured from its final.vtu where the summary predates the measure."""
    if isinstance(r.get("top_radius"), float) and isinstance(r.get("pile_base_radius"), float):
        return r["top_radius"] / r["pile_base_radius"]
    vtu = d / "points" / str(r.get("id")) / "final.vtu"
    if not vtu.exists():
        return math.nan
    import json

    import meshio

    from rollsim.measure.repose import angle_of_repose

    cfg = json.loads((vtu.parent / "summary.json").read_text())["config"]
    m = meshio.read(vtu)
    keep = m.point_data["fixed"] == 0
    rep = angle_of_repose(m.points[keep], m.point_data["radius"][keep], z0=2 * cfg["particles.radius"])
    return rep.top_radius / rep.base_radius


def tops_table(out: Path, data: dict, groups) -> list[str]:
    """Each protocol's top radius over base radius (mean and largest over its runs) and how many runs are
    truncated cones."""
    from rollsim.measure.repose import TRUNCATED

    lines = ["", "## Full cones: the piles' tops", "",
             f"The top radius (where the flank lines reach the pile's height, `rollsim/measure/repose.py`) over the base "
             f"radius; a pile above {TRUNCATED:g} is flagged a truncated cone (summary.json `truncated_cone`, and the "
             f"line `rollsim run` prints).", "",
             "| protocol | mu_r | runs | top / base radius, mean | largest | truncated cones |", "|---|---|---|---|---|---|"]
    for what, sweep, key, value in groups:
        rows = select(data[sweep], key, value) if key else data[sweep]
        # a sweep that does not grid mu_r runs the cases' 0.1
        rows = [r if "rolling.mu_r" in r else r | {"rolling.mu_r": 0.1} for r in rows]
        for mu_r in (0.1, 0.4):
            sel = select(rows, "rolling.mu_r", mu_r)
            if not sel:
                continue
            f = [top_fraction(out / sweep, r) for r in sel]
            ok = [v for v in f if math.isfinite(v)]
            lines.append(f"| {what} | {mu_r:g} | {len(sel)} | {np.mean(ok) if ok else math.nan:.2f} | "
                         f"{max(ok) if ok else math.nan:.2f} | {sum(v > TRUNCATED for v in ok)} of {len(ok)} |")
    return lines


def lifting_table(points, studied: str, unit: str, x_of) -> list[str]:
    """The lifting cylinder's angle at (speed, D, runs) points as a table, and its slope against the setting
    ``x_of(speed, D)`` picks [m or m/s, written in mm or mm/s]."""
    lines = ["", "| lifting speed [mm/s] | D [mm] | D / d | grains | fill aspect ratio h / r | runout (R - r) / r | angle [deg] "
             "| n |", "|---|---|---|---|---|---|---|---|"]
    for v, dd, rows in points:
        m, h, n = mean_ci([r.get("angle_of_repose_deg", math.nan) for r in rows])
        grains = np.nanmean([r.get("n_inserted", math.nan) for r in rows]) if rows else math.nan
        ar = np.nanmean([r.get("aspect_ratio", math.nan) for r in rows]) if rows else math.nan
        ro = np.nanmean([r.get("runout_ratio", math.nan) for r in rows]) if rows else math.nan
        lines.append(f"| {v * 1e3:.0f} | {dd * 1e3:.0f} | {dd / 0.004:.0f} | {grains:.0f} | {ar:.2f} | {ro:.2f} | "
                     f"{fmt(m, h)} | {n} |")
    lines.append(trend([x_of(v, dd) * 1e3 for v, dd, rows in points for _ in rows],
                       [r.get("angle_of_repose_deg", math.nan) for _, _, rows in points for r in rows],
                       f"the angle against {studied}", unit))
    return lines


def select(rows, key, value, tol=1e-12):
    return [r for r in rows if isinstance(r.get(key), float) and abs(r[key] - value) <= tol * max(1.0, abs(value))]


def fmt(m, h):
    return "n/a" if not math.isfinite(m) else (f"{m:.2f} ± {h:.2f}" if math.isfinite(h) else f"{m:.2f}")


SCALES = ((1.0, 0.04, 0.03, 3542.0), (1.5, 0.06, 0.045, 7970.0), (2.0, 0.08, 0.06, 14168.0))  # s, outlet, height, feed


def precision_rows(data) -> list[str]:
    """float32 (the cases' precision, inherited from the rough pile) against float64 on the same seeds: the
    angle's difference with Welch's 95 % interval; shown equal where it holds 0 inside +-0.5 deg."""
    pairs = [("lifting cylinder (D 80 mm; the case: float32)", "lifting", "lifting-float64", None),
             ("fixed funnel scaled 1.5 (its size study's float32; the case funnel-large: float64)", "funnel-scaled",
              "funnel-large-float64", ("funnel.outlet", 0.06))]
    if not any(data.get(hi) for _, _, hi, _ in pairs):
        return []
    lines = ["", "## float32 against float64", "",
             "The lifting cylinder and funnel cases run float32, as the rough pile does (docs/bench/pile-cost.md "
             "measured it equal there, 12 seeds each); here each protocol's float32 - float64 on the same seeds, Welch's 95 % interval (equal: it holds 0 and "
             "lies inside ±0.5 deg; 'holds 0' alone: not yet shown equal).", "",
             "| protocol | mu_r = 0.1 [deg] | mu_r = 0.4 [deg] |", "|---|---|---|"]
    for what, lo, hi, flt in pairs:
        cells = []
        for mu_r in (0.1, 0.4):
            a = select(data.get(lo) or [], "rolling.mu_r", mu_r)
            a = select(a, *flt) if flt else a
            b = select(data.get(hi) or [], "rolling.mu_r", mu_r)
            va, vb = ([r.get("angle_of_repose_deg", math.nan) for r in x] for x in (a, b))
            d, h = welch(va, vb) if len(va) > 1 and len(vb) > 1 else (math.nan, math.nan)
            verdict = ("" if not math.isfinite(d) else " equal" if abs(d) + h <= 0.5 else
                       " holds 0" if abs(d) <= h else " **differs**")
            cells.append((fmt(d, h) + verdict) if math.isfinite(d) else "(not run)")
        lines.append(f"| {what} | {cells[0]} | {cells[1]} |")
    return lines


def funnel_scaled(data) -> list[str]:
    """The funnel scaled whole (outlet, heights and feed cylinder by s, the feed by s^2): its angle at each
    s, each against the largest's with Welch's 95 % interval, and whether the case's size (s = 1) holds it."""
    rows = data.get("funnel-scaled") or []
    if not rows:
        return []
    lines = ["", "## The funnel scaled whole: its size study at the same feed per area", "",
             "Outlet, outlet height, funnel length, feed cylinder and its height scaled by s, the feed by s^2 (the "
             "pile-size preset's scaling of the pour: the same feed per area of the cone); at most 20 000 grains "
             "on a base of radius 150 mm.  Differences from s = 2 with Welch's 95 % interval.", "",
             "| s | outlet [mm] | outlet height [mm] | feed [grains/s] | mu_r | angle [deg] | n | vs s = 2 [deg] | "
             "cone reached the outlet | grains fed |", "|---|---|---|---|---|---|---|---|---|---|"]
    verdicts = []
    for mu_r in (0.1, 0.4):
        by = {sc: select(select(rows, "funnel.outlet", outlet), "rolling.mu_r", mu_r) for sc, outlet, _, _ in SCALES}
        top = [r.get("angle_of_repose_deg", math.nan) for r in by[2.0]]
        for sc, outlet, hgt, feed in SCALES:
            vals = [r.get("angle_of_repose_deg", math.nan) for r in by[sc]]
            m, h, n = mean_ci(vals)
            d = welch(vals, top) if sc != 2.0 else (math.nan, math.nan)
            stopped = sum(r.get("feed_stopped", 0.0) == 1.0 for r in by[sc])
            fed = np.mean([r.get("n_inserted", math.nan) for r in by[sc]]) if by[sc] else math.nan
            lines.append(f"| {sc:g} | {outlet * 1e3:.0f} | {hgt * 1e3:.0f} | {feed:.0f} | {mu_r:g} | {fmt(m, h)} | {n} | "
                         f"{fmt(*d) if sc != 2.0 else ''} | {stopped} of {len(by[sc])} | {fed:.0f} |")
            if sc != 2.0 and math.isfinite(d[0]):
                inside = abs(d[0]) + d[1] <= 1.0
                verdicts.append(f"at mu_r = {mu_r:g} s = {sc:g} reads {d[0]:+.2f} ± {d[1]:.2f} deg against s = 2"
                                + (" (within 1 deg: converged)" if inside else
                                   (" (equal at 95 %, not yet within 1 deg)" if abs(d[0]) <= d[1] else
                                    " (it differs: not converged)")))
    lines += ["", "Scaled whole: " + "; ".join(verdicts) + ".  (Converged, as docs/pile-size.md calls the pile, means "
              "the whole 95 % interval of the difference inside 1 deg.)  Against the fixed feed's study above, the "
              "angle no longer climbs with the cone's size: that climb was the feed's, slower for a larger cone.  "
              "`--case funnel-large` is the s = 1.5 set-up at float64 (the float32 runs here are its runs but for the "
              "precision; the comparison of the two is below)."]
    return lines


def write_doc(out: Path, doc: Path):
    from rollsim.io.plots import _plt

    data = {name: runs(out / name) for name in SWEEPS}
    # a row of the side-by-side tables: (its sweep, the summary's quantity)
    qty = {"pour": ("pour", "angle_of_repose_deg"), "pour-half": ("pour-half", "angle_of_repose_deg"),
           "lifting": ("lifting", "angle_of_repose_deg"), "funnel": ("funnel", "angle_of_repose_deg"),
           "funnel-large": ("funnel-large-float64", "angle_of_repose_deg"),
           "drum": ("drum", "dynamic_angle_deg"), "drum-wall": ("drum-closed", "wall_profile_deg"),
           "drum-bulk": ("drum-closed", "bulk_profile_deg")}
    label = {"pour": "poured pile (7084 /s, the rough case)", "pour-half": "poured pile at half the rate (3542 /s)",
             "lifting": "lifting cylinder (D 80 mm, 50 mm/s)", "funnel": "fixed funnel (outlet 40 mm at 30 mm, 3542 /s)",
             "funnel-large": "fixed funnel scaled 1.5 (outlet 60 mm at 45 mm, 7970 /s, float64: `--case funnel-large`)",
             "drum": "rotating drum, periodic slice, dynamic angle (10 rpm)",
             "drum-wall": "closed drum (end discs), wall view (10 rpm)",
             "drum-bulk": "closed drum (end discs), bulk view (10 rpm)"}
    order = list(qty)
    lines = ["# The angle as a laboratory measures it: the protocols side by side", "",
             "Generated by `python bench/protocols.py --out out/protocols --doc docs/protocols.md` (the sweeps "
             "are `rollsim sweep` directories under out/protocols; each run's settings are in its config.toml).",
             "", "Every case at the converged pile's size and fast settings (4000 spheres of radius 2 mm, dt 4e-5 s, "
             "float32; the periodic drum about 1000 spheres, the closed one 1260 in float64), mu = 0.5, epsd rolling; means "
             "over seeds with their 95 % intervals (Student t), differences with Welch's 95 % interval.  The piles' "
             "angle is the flank fit (`rollsim/measure/repose.py`); the drums' is the dynamic angle of the flowing surface "
             "(`scenes/drum.py`, its profile estimator; both estimators and every view side by side: "
             "[drum-estimators](bench/drum-estimators.md)).  The closed drum's wall view is what a camera sees "
             "through its glass end (the grains within 4 mm of it), its bulk view the grains 8 mm or more from "
             "either end.  The wall times are as each sweep ran, two runs at a time (some beside other jobs on the "
             "same two cores): what a sweep costs here, not a speed measurement.", "",
             "| protocol | mu_r = 0.1 [deg] | n | mu_r = 0.4 [deg] | n | wall per run [s] |", "|---|---|---|---|---|---|"]
    means = {}
    for name in order:
        rows = data[qty[name][0]]
        if len(qty[name]) > 2:  # one set-up of a study's sweep
            rows = select(rows, *qty[name][2])
        cells = []
        for mu_r in (0.1, 0.4):
            sel = select(rows, "rolling.mu_r", mu_r)
            vals = [r.get(qty[name][1], math.nan) for r in sel]
            m, h, n = mean_ci(vals)
            means[(name, mu_r)] = vals
            cells += [fmt(m, h), str(n)]
        wall = [r.get("wall_time_s", math.nan) for r in rows]
        lines.append(f"| {label[name]} | {' | '.join(cells)} | {np.nanmean(wall) if wall else math.nan:.0f} |")
    lines += ["", "## Differences from the poured pile at its rate", "",
              "| protocol | mu_r = 0.1 [deg] | mu_r = 0.4 [deg] | rise 0.1 -> 0.4 [deg] |", "|---|---|---|---|"]
    for name in order:
        cells = []
        for mu_r in (0.1, 0.4):
            d, h = welch(means[(name, mu_r)], means[("pour", mu_r)]) if name != "pour" else (math.nan, math.nan)
            cells.append("" if name == "pour" else fmt(d, h))
        rise, rh = welch(means[(name, 0.4)], means[(name, 0.1)])
        lines.append(f"| {label[name]} | {cells[0]} | {cells[1]} | {fmt(rise, rh)} |")
    lines += ["", "What agrees (each protocol against the poured pile at its rate, Welch's 95 % interval of the "
              "difference):", ""]
    for name in order[1:]:
        said = []
        for mu_r in (0.1, 0.4):
            d, h = welch(means[(name, mu_r)], means[("pour", mu_r)])
            if not math.isfinite(d):
                said.append(f"at mu_r = {mu_r:g}: not measured")
            elif abs(d) <= h:
                said.append(f"at mu_r = {mu_r:g} it agrees ({d:+.2f} ± {h:.2f} deg)")
            else:
                said.append(f"at mu_r = {mu_r:g} it is {'higher' if d > 0 else 'lower'} by {abs(d):.2f} ± {h:.2f} deg")
        lines.append(f"* {label[name]}: " + "; ".join(said) + ".")
    said = []
    for mu_r in (0.1, 0.4):
        d, h = welch(means[("drum-wall", mu_r)], means[("drum-bulk", mu_r)])
        e, g = welch(means[("drum-bulk", mu_r)], means[("drum", mu_r)])
        if math.isfinite(d) and math.isfinite(e):
            said.append(f"at mu_r = {mu_r:g} the wall view reads {d:+.2f} ± {h:.2f} deg against the closed drum's "
                        f"bulk, and that bulk {e:+.2f} ± {g:.2f} deg against the periodic slice")
    if said:
        lines += ["", "The end walls: " + "; ".join(said) + "."]
    lines += ["", "Which to simulate: the protocol of the laboratory's test, since the angles above are not "
              "interchangeable where they differ. A heap poured onto a plate or a bench: `poured-pile --case rough` "
              "at the laboratory's pour rate (`pour.rate`; the rate moves the angle, `docs/pile-size.md`). A "
              "fixed-funnel cone (ISO 4324, ASTM C1444): `--case funnel-large`, the funnel's size study's converged set-up, or "
              "the laboratory's funnel with its feed scaled as that study scales it (`--case funnel` is the size at which "
              "the cone is not yet converged). "
              "A lifting (hollow) cylinder: `--case lifting-cylinder`, with the tube's diameter and lifting speed "
              "(the tables below say how much each moves the angle). A laboratory's rotating drum, closed by glass "
              "ends and filmed through one: `drum --case closed` with its length, the ends' friction "
              "(`drum.end_mu`, `drum.end_mu_r`) and the camera's depth (`drum.view_depth`), its wall view the "
              "measurement to match; the periodic slice (`drum --case drum`) is a long drum's middle. A drum's "
              "dynamic angle is another quantity than a heap's, and the one that calibrates a flow.", ""]
    # the lifting cylinder against speed and diameter, the drum against speed
    lines += ["", "## The lifting cylinder against its lifting speed and its diameter (mu_r = 0.1)"]
    lift_base = select(data["lifting"], "rolling.mu_r", 0.1)
    lines += lifting_table([(0.025, 0.08, select(data["lifting-speed"], "cylinder.speed", 0.025)), (0.05, 0.08, lift_base),
                            (0.1, 0.08, select(data["lifting-speed"], "cylinder.speed", 0.1))],
                           "the lifting speed", "deg per mm/s", lambda v, dd: v)
    lines += lifting_table([(0.05, 0.06, select(data["lifting-diameter"], "cylinder.diameter", 0.06)),
                            (0.05, 0.08, lift_base), (0.05, 0.1, select(data["lifting-diameter"], "cylinder.diameter", 0.1))],
                           "the tube's diameter", "deg per mm", lambda v, dd: dd)
    lines += ["", "At a fixed fill aspect ratio (the grains N, the pour's radius and the base scaled with D^3, D and D "
              "from the 80 mm case, so that the fill stands as high against its width):"]
    lines += lifting_table([(0.05, 0.06, select(data["lifting-aspect"], "cylinder.diameter", 0.06)),
                            (0.05, 0.08, lift_base), (0.05, 0.1, select(data["lifting-aspect"], "cylinder.diameter", 0.1))],
                           "the tube's diameter at a fixed aspect ratio", "deg per mm", lambda v, dd: dd)
    lines += ["At a fixed N the fill's aspect ratio falls as the tube widens, and a low fill runs out less (the runout "
              "column, the case's summary.json `runout_ratio`): more of the pile is the fill's own poured surface, "
              "less of it the collapse.  At a fixed aspect ratio the runout stays put.  The tops table below says "
              "whether any of these piles kept a flat top.", ""]
    lines += ["", "## The funnel against its feed rate (mu_r = 0.1)", "",
              "| feed [grains/s] | angle [deg] | n | cone reached the outlet | grains fed |", "|---|---|---|---|---|"]
    for rate, rows in ((3542.0, select(data["funnel"], "rolling.mu_r", 0.1)), (1771.0, data["funnel-slow"])):
        m, h, n = mean_ci([r.get("angle_of_repose_deg", math.nan) for r in rows])
        stopped = sum(r.get("feed_stopped", 0.0) == 1.0 for r in rows)
        fed = np.mean([r.get("n_inserted", math.nan) for r in rows]) if rows else math.nan
        lines.append(f"| {rate:.0f} | {fmt(m, h)} | {n} | {stopped} of {len(rows)} | {fed:.0f} |")
    lines += ["", "## The funnel against its outlet's height (3542 /s): its size study", "",
              "The outlet raised, the cone under it grows (the feed stops when it reaches the outlet; at most 16 000 "
              "grains, on a base of radius 150 mm).  Differences from the highest outlet with Welch's 95 % interval.",
              "", "| outlet height [mm] | mu_r | angle [deg] | n | vs 60 mm [deg] | cone reached the outlet | grains fed |",
              "|---|---|---|---|---|---|---|"]
    for mu_r in (0.1, 0.4):
        by = {hgt: select(select(data["funnel-size"], "funnel.height", hgt), "rolling.mu_r", mu_r)
              for hgt in (0.03, 0.045, 0.06)}
        top = [r.get("angle_of_repose_deg", math.nan) for r in by[0.06]]
        for hgt, rows in by.items():
            vals = [r.get("angle_of_repose_deg", math.nan) for r in rows]
            m, h, n = mean_ci(vals)
            d = fmt(*welch(vals, top)) if hgt != 0.06 else ""
            stopped = sum(r.get("feed_stopped", 0.0) == 1.0 for r in rows)
            fed = np.mean([r.get("n_inserted", math.nan) for r in rows]) if rows else math.nan
            lines.append(f"| {hgt * 1e3:.0f} | {mu_r:g} | {fmt(m, h)} | {n} | {d} | {stopped} of {len(rows)} | {fed:.0f} |")
    verdicts = []
    for mu_r in (0.1, 0.4):
        by = {hgt: [r.get("angle_of_repose_deg", math.nan) for r in
                    select(select(data["funnel-size"], "funnel.height", hgt), "rolling.mu_r", mu_r)] for hgt in (0.045, 0.06)}
        d, h = welch(by[0.045], by[0.06])
        if math.isfinite(d):
            verdicts.append(f"at mu_r = {mu_r:g} the 45 mm outlet's cone reads {d:+.2f} ± {h:.2f} deg against the 60 mm one's"
                            + (" (equal at 95 %)" if abs(d) <= h else " (it differs: not converged)"))
    if verdicts:
        lines += ["", "Fed at a fixed rate, the cone steepens as it grows (a larger cone fed as fast is fed more slowly "
                  "for its size, and the poured pile at half its rate is steeper too: the likely cause, not measured "
                  "here): " + "; ".join(verdicts) + ".  The "
                  "funnel case (its outlet at 30 mm) is therefore not size-converged; a converged funnel needs its feed "
                  "scaled with its cone, as the pile-size preset scales the pour (docs/pile-size.md)."]
    lines += funnel_scaled(data)
    lines += precision_rows(data)
    lines += tops_table(out, data, [
        ("poured pile", "pour", None, None), ("poured pile at half the rate", "pour-half", None, None),
        ("lifting cylinder, D 80 mm", "lifting", None, None),
        ("lifting cylinder, D 60 mm, 4000 grains", "lifting-diameter", "cylinder.diameter", 0.06),
        ("lifting cylinder, D 100 mm, 4000 grains", "lifting-diameter", "cylinder.diameter", 0.1),
        ("lifting cylinder, D 60 mm, fixed aspect ratio", "lifting-aspect", "cylinder.diameter", 0.06),
        ("lifting cylinder, D 100 mm, fixed aspect ratio", "lifting-aspect", "cylinder.diameter", 0.1),
        ("funnel (the funnel case)", "funnel", None, None),
        ("funnel, outlet at 30 mm", "funnel-size", "funnel.height", 0.03),
        ("funnel, outlet at 45 mm", "funnel-size", "funnel.height", 0.045),
        ("funnel, outlet at 60 mm", "funnel-size", "funnel.height", 0.06),
        ("funnel scaled 1.5 (funnel-large)", "funnel-scaled", "funnel.outlet", 0.06),
        ("funnel scaled 2", "funnel-scaled", "funnel.outlet", 0.08)])
    lines += ["", "## The drum against its rotation speed (mu_r = 0.1)", "",
              "| rpm | Froude number | dynamic angle [deg] | n | wall per run [s] |", "|---|---|---|---|---|"]
    drum_base = select(data["drum"], "rolling.mu_r", 0.1)
    drum_points = []
    for rpm, rows in ((5.0, select(data["drum-speed"], "drum.rpm", 5.0)), (10.0, drum_base),
                      (15.0, select(data["drum-speed"], "drum.rpm", 15.0))):
        m, h, n = mean_ci([r.get("dynamic_angle_deg", math.nan) for r in rows])
        fr = (rpm * 2 * math.pi / 60) ** 2 * 0.04 / 9.81
        wall = np.nanmean([r.get("wall_time_s", math.nan) for r in rows]) if rows else math.nan
        lines.append(f"| {rpm:.0f} | {fr:.4f} | {fmt(m, h)} | {n} | {wall:.0f} |")
        drum_points.append((rpm, rows))
    lines.append(trend([rpm for rpm, rows in drum_points for _ in rows],
                       [r.get("dynamic_angle_deg", math.nan) for _, rows in drum_points for r in rows],
                       "the dynamic angle against the rotation speed", "deg per rpm"))
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for k, name in enumerate(order):
        for j, mu_r in enumerate((0.1, 0.4)):
            m, h, n = mean_ci(means[(name, mu_r)])
            if math.isfinite(m):
                ax.errorbar([mu_r + (k - 3) * 0.012], [m], yerr=[h if math.isfinite(h) else 0], fmt="os^vDPX<>"[k],
                            color=f"C{k}", label=label[name] if j == 0 else None, capsize=3)
    ax.set_xlabel("rolling friction mu_r")
    ax.set_ylabel("angle [deg]")
    ax.set_xticks([0.1, 0.4])
    ax.legend(fontsize=7)
    ax.set_title("the protocols side by side (means, 95 % intervals)")
    fig.tight_layout()
    fig_path = doc.with_name("protocols.png")
    fig.savefig(fig_path, dpi=110)
    plt.close(fig)
    lines += ["", f"![the protocols side by side]({fig_path.name})", ""]
    doc.write_text("\n".join(lines) + "\n")
    print(f"wrote {doc} and {fig_path}")


def sweeps_main(argv, description: str, names, run, write):
    """The command line of a page made from sweeps: --out (the sweeps' folder), --doc, --report-only (the
    page from what has finished), --only NAME ... (run some of them)."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--doc", type=Path)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--only", nargs="*", choices=list(names), help="run only these")
    a = ap.parse_args(argv)
    if not a.report_only:
        run(a.out, a.only)
    if a.doc:
        write(a.out, a.doc)


def main(argv=None):
    sweeps_main(argv, __doc__.splitlines()[0], SWEEPS, run_sweeps, write_doc)


if __name__ == "__main__":
    main()
