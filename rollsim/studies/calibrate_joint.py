"""``rollsim calibrate`` with two targets and two keys: both parameters from two measurements, with their
joint 95 % region (``rollsim/measure/calibration_joint.py``) and whether the pair is identifiable from them.

    rollsim calibrate poured-pile --case rough --target angle_of_repose_deg=25.6+-0.4 \\
        --target height_diameter_angle_deg=24.9+-0.4 --over contact.mu=0.3,0.7 --over rolling.mu_r=0.05,0.3 \\
        --tolerance 0.05 --budget 60 --out DIR

Two laboratory tests: a target may name the scene (and case) that measures it, SCENE[/CASE]:QTY=VALUE+-U;
each design point then runs in both, with the same key values and seed (DIR/runs/rNNN/SCENE-CASE), a
--set going to each scene that has its key:

    rollsim calibrate poured-pile --case rough --target angle_of_repose_deg=25.1+-0.4 \\
        --target drum/drum:dynamic_angle_deg=39.6+-0.3 --over contact.mu=0.3,0.7 --over rolling.mu_r=0.05,0.3 ...

The design: a 3 x 3 grid over the two brackets, ``calibrate.START_SEEDS`` seeds each; then one batch of a
run per worker at a time.  The first run of a batch goes to the region's probe (``calibration_joint.probe``:
its point inside the box farthest from every run) while that is more than ``PROBE_GAP`` of the box from the
design: the runs then look where the answer is claimed, and the surfaces' lack of fit there enters the
region, as history matching's waves sample the non-implausible set (Vernon, Goldstein & Bower 2010).  Each
other run goes to the candidate (a grid point, or the current estimate and its eight neighbours on a lattice
of a twentieth of each bracket) whose run would shrink the region most: its area on the grid, the surfaces
and scatter as now, the design matrix grown and, for a point not yet run, its held-out error taken as no
more than its scatter (a run that agrees settles the local discrepancy; a repeat says nothing new of it).
Where runs shrink it alike (a response without scatter), a new point goes before a repeat and the one
nearest the estimate first: a level of each key the design has not seen is what shows a bias.  It stops when the pair is identifiable with both simultaneous half-widths at
most ``--tolerance`` (in each key's own units) and no point of the region is unlooked at, or when
``--budget`` is spent.  The
state file, the resumption and the outputs (calibration.json, runs.csv, report.md with calibration.png:
the region, each target's level line, the runs) are those of ``calibrate.py``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..measure import calibration_joint as cj
from .calibrate import DEFAULT_BUDGET_S, START_SEEDS, RunBook, spent
from .calibrate_input import measure_label, stopping


def define(scene: str, case, sets, targets: list, overs: list, tolerance: float | None, budget: str | None,
           max_runs: int = 300, measures: list | None = None) -> dict:
    """The joint calibration's definition; ``measures``: the (scene, case) measuring each target, where one
    of them is not (scene, case) itself (two laboratory tests: a poured pile and a drum)."""
    from ..errors import ConfigError

    runs, seconds = stopping(tolerance, budget, DEFAULT_BUDGET_S)
    if overs[0][0] == overs[1][0]:
        raise ConfigError("--over", overs[1][0], "two different keys")
    measures = [list(m) for m in measures] if measures else [[scene, case]] * 2
    if targets[0][0] == targets[1][0] and measures[0] == measures[1]:
        raise ConfigError("--target", targets[1][0], "two different quantities (or one measured by two scenes or "
                          "cases: SCENE/CASE:QTY=...)")
    defn = {"scene": scene, "case": case, "sets": list(sets), "quantities": [t[0] for t in targets],
            "targets": [t[1] for t in targets], "u95": [t[2] for t in targets], "keys": [o[0] for o in overs],
            "lo": [o[1] for o in overs], "hi": [o[2] for o in overs], "tolerance": tolerance,
            "budget_runs": runs or max_runs, "budget_s": seconds, "budget_default": tolerance is None and budget is None}
    # only a calibration over two measurements records them: one scene's keeps the definition it had
    return defn | ({"measures": measures} if any(m != [scene, case] for m in measures) else {})


def names(defn: dict) -> list[str]:
    """Each target's name in the tables: QTY, or SCENE-CASE:QTY where two measurements give them."""
    if "measures" not in defn:
        return list(defn["quantities"])
    return [f"{measure_label(*m)}:{q}" for m, q in zip(defn["measures"], defn["quantities"])]


def grid_points(defn: dict) -> list[list[float]]:
    return [[a, b] for b in np.linspace(defn["lo"][1], defn["hi"][1], 3).tolist()
            for a in np.linspace(defn["lo"][0], defn["hi"][0], 3).tolist()]


def _area(fit: cj.SurfaceFit, defn: dict) -> float:
    return cj.area(fit, defn["targets"], defn["u95"])


def next_runs(fit: cj.SurfaceFit, reg: cj.Region, defn: dict, k: int) -> list[list[float]]:
    """``k`` runs: the first at the region's probe while the region has a point unlooked at (module
    docstring), the others one after another by the region's area after one more run at each candidate."""
    import dataclasses

    def run_before(f, x):  # a design point already run
        return bool(np.any(np.all(np.abs(f.points - np.asarray(x, dtype=float)) < 1e-9, axis=1)))

    def grow(f, x):
        phi = f.basis(np.array(x[0]), np.array(x[1]))
        f = dataclasses.replace(f, M=np.linalg.inv(np.linalg.inv(f.M) + np.outer(phi, phi)))
        if run_before(f, x):
            return f  # a repeat narrows the scatter's share, and says nothing new of the surfaces' bias there
        # a new point as if it agrees with the surfaces: its held-out error no more than its scatter
        return dataclasses.replace(f, points=np.vstack([f.points, [x]]), held_out=np.vstack([f.held_out, [[0.0, 0.0]]]))

    step = [(h - l) / 20.0 for l, h in zip(defn["lo"], defn["hi"])]
    grid = grid_points(defn)
    options = list(grid)
    for d1 in (-1, 0, 1):  # the estimate and its neighbours on the lattice: where the bias near it is settled
        for d2 in (-1, 0, 1):
            x = [min(max((round(v / s) + d) * s, l), h)
                 for v, s, d, l, h in zip(reg.estimate, step, (d1, d2), defn["lo"], defn["hi"])]
            if x not in options:
                options.append(x)
    out = []
    point, gap = cj.probe(fit, reg)
    if k and point is not None and gap > cj.PROBE_GAP:
        out.append([float(v) for v in point])
        fit = grow(fit, out[-1])
    span = [h - l for l, h in zip(defn["lo"], defn["hi"])]

    def order(f, x):  # among runs that shrink the region alike, a new point before a repeat, then the nearest
        return run_before(f, x), math.hypot((x[0] - reg.estimate[0]) / span[0], (x[1] - reg.estimate[1]) / span[1])

    while len(out) < k:
        best, best_a = None, math.inf
        for x in options:
            a = _area(grow(fit, x), defn)
            if a < best_a - 1e-12 or (a <= best_a + 1e-12 and order(fit, x) < order(fit, best)):
                best, best_a = x, a
        out.append([float(v) for v in best])
        fit = grow(fit, best)
    return out


def status(defn, runs, elapsed):
    x1 = [r["x"][0] for r in runs]
    x2 = [r["x"][1] for r in runs]
    fit = cj.fit_surfaces(x1, x2, [r["y"] for r in runs])
    reg = cj.region(fit, defn["targets"], defn["u95"])
    tol = defn["tolerance"]
    widths = [None if iv is None else 0.5 * (iv[1] - iv[0]) for iv in (reg.interval1, reg.interval2)]
    if tol is not None and reg.identifiable and all(w is not None and w <= tol for w in widths) and \
            cj.probe(fit, reg)[1] <= cj.PROBE_GAP:
        return fit, reg, f"tolerance: half-widths {widths[0]:.4g} and {widths[1]:.4g} <= {tol:g}"
    return fit, reg, spent(defn, len(runs), elapsed)


def calibrate_runs(defn: dict, out: Path, evaluate, workers: int = 1, log=print, elapsed0: float = 0.0) -> dict:
    """The joint design (module docstring) over ``evaluate``, recorded as ``calibrate.calibrate_runs`` does."""
    book = RunBook(defn, out, evaluate, elapsed0)
    runs, elapsed = book.runs, book.elapsed

    def launch(points):
        book.launch(points, convert=lambda x: [float(v) for v in x])

    def finish():
        book.finish(convert=lambda y: [float(v) for v in y])

    if defn.get("budget_default"):
        log(f"calibrate: no --tolerance or --budget: it stops after {defn['budget_s'] / 60:g} min of wall time")
    if not runs:
        launch([x for x in grid_points(defn) for _ in range(START_SEEDS)])
    finish()
    while True:
        fit, reg, reason = status(defn, runs, elapsed())
        k1, k2 = defn["keys"]

        def iv(v):
            return "unbounded" if v is None else f"[{v[0]:.4g}, {v[1]:.4g}]"

        log(f"calibrate: {len(runs)} runs: ({k1}, {k2}) = ({reg.estimate[0]:.4g}, {reg.estimate[1]:.4g}), 95 % "
            f"{k1} {iv(reg.interval1)}, {k2} {iv(reg.interval2)}"
            + ("" if reg.identifiable else " (not identified yet)") + (f"; stop: {reason}" if reason else ""))
        if reason:
            break
        launch(next_runs(fit, reg, defn, min(max(1, workers), defn["budget_runs"] - len(runs))))
        finish()
    return {"quantities": defn["quantities"], "targets": defn["targets"], "u95": defn["u95"], "keys": defn["keys"],
            "brackets": [[a, b] for a, b in zip(defn["lo"], defn["hi"])], "estimate": list(reg.estimate),
            "intervals": [None if v is None else list(v) for v in (reg.interval1, reg.interval2)],
            "identifiable": reg.identifiable, "runs": len(runs), "stopping": reason, "wall_time_s": elapsed(),
            "fit": {"B": fit.B.tolist(), "degree": fit.degree, "centre": list(fit.c), "scale": list(fit.h),
                    "sigma": fit.sigma.tolist(), "dof": fit.nu, "discrepancy": fit.delta.tolist(),
                    "threshold": reg.threshold},
            "each_run": [{k: r[k] for k in ("id", "x", "seed", "y")} for r in runs]} | (
        {"measures": defn["measures"]} if "measures" in defn else {})


def draw_region(ax, fit: cj.SurfaceFit, reg: cj.Region, targets, x1, x2, runs_label=None):
    """The joint region (filled, with its edge), each target's level line on its fitted surface (dashed:
    blue the first quantity, orange the second) and the runs, on matplotlib axes ``ax``."""
    ax.contourf(reg.g1, reg.g2, reg.inside.astype(float), levels=[0.5, 1.5], colors=["C2"], alpha=0.35)
    ax.contour(reg.g1, reg.g2, reg.q, levels=[reg.threshold], colors=["C2"])
    G = np.meshgrid(reg.g1, reg.g2)
    for k, c in enumerate(("C0", "C1")):
        ax.contour(reg.g1, reg.g2, fit.value(*G)[..., k], levels=[targets[k]], colors=[c], linestyles="--")
    ax.plot(x1, x2, "k.", ms=4, label=runs_label)


def measured_by(defn: dict) -> str:
    def one(scene, case):
        return f"scene `{scene}`" + (f", case `{case}`" if case else "")

    if "measures" not in defn:
        return one(defn["scene"], defn["case"])
    sets = "".join(f" `--set {s}`" for s in defn["sets"])
    return (f"{defn['quantities'][0]} measured by {one(*defn['measures'][0])}, {defn['quantities'][1]} by "
            f"{one(*defn['measures'][1])}, every design point run in both with the same seed"
            + (f"; settings{sets} (each to the scenes that have it)" if sets else ""))


def write_outputs(out: Path, defn: dict, res: dict) -> list[Path]:
    from ..io.output import atomic_path, write_json, write_text
    from ..io.plots import _plt

    runs = res["each_run"]
    q1, q2 = names(defn)
    k1, k2 = defn["keys"]
    write_text(out / "runs.csv", "\n".join([f"id,{k1},{k2},seed,{q1},{q2}"] + [
        f"{r['id']},{r['x'][0]!r},{r['x'][1]!r},{'' if r['seed'] is None else r['seed']},{r['y'][0]!r},{r['y'][1]!r}"
        for r in runs]) + "\n")
    fit = cj.fit_surfaces([r["x"][0] for r in runs], [r["x"][1] for r in runs], [r["y"] for r in runs])
    reg = cj.region(fit, defn["targets"], defn["u95"])
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 4.4))
    draw_region(ax, fit, reg, defn["targets"], [r["x"][0] for r in runs], [r["x"][1] for r in runs])
    ax.set_xlabel(k1)
    ax.set_ylabel(k2)
    ax.set_title(f"joint 95 % region; dashed: {q1} (blue), {q2} (orange) at their targets", fontsize=8)
    fig.tight_layout()
    png = out / "calibration.png"
    with atomic_path(png) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)

    def iv(v):
        return "reaches the bracket's edge" if v is None else f"[{v[0]:.4g}, {v[1]:.4g}]"

    md = [f"# Joint calibration of {k1} and {k2}", "",
          f"Targets {q1} = {defn['targets'][0]:g} ± {defn['u95'][0]:g}, {q2} = {defn['targets'][1]:g} ± "
          f"{defn['u95'][1]:g}; " + measured_by(defn) + ".", "",
          f"**({k1}, {k2}) = ({res['estimate'][0]:.4g}, {res['estimate'][1]:.4g}); simultaneous 95 %: {k1} "
          f"{iv(res['intervals'][0])}, {k2} {iv(res['intervals'][1])}; "
          + ("identifiable" if res["identifiable"] else "not identifiable from these two measurements over these "
             "brackets (the region reaches the edge: they fix one combination of the two)") + f".** {res['runs']} "
          f"runs; stopped on {res['stopping']}; {res['wall_time_s']:.0f} s of wall time. Surfaces: "
          f"{ {2: 'quadratic', 3: 'cubic'}[fit.degree]}; scatter at one design point "
          f"{np.sqrt(fit.sigma[0, 0]):.3g} and {np.sqrt(fit.sigma[1, 1]):.3g} ({fit.nu} degrees of freedom); lack of "
          f"fit beyond it (the discrepancy, rms) {np.sqrt(fit.delta[0]):.3g} and {np.sqrt(fit.delta[1]):.3g}. "
          "Method: rollsim/measure/calibration_joint.py.", "", "![joint region](calibration.png)", ""]
    write_json(out / "calibration.json", res)
    write_text(out / "report.md", "\n".join(md))
    return [out / "calibration.json", out / "report.md", png, out / "runs.csv"]
