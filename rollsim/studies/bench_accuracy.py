"""Speed against error: ``rollsim bench accuracy --out DIR [--quick]``.

For every case with a known answer, the time step is swept as a fraction of the
computed stability limit (0.9 down to 0.01) in float64 and float32, and the error
and the cost are recorded:

* ``impact-clip`` / ``impact-tension``: a normal impact of the Section-1 sphere of
  ``shared/reference/verification.md`` (m = 8.15139 kg, k = 10822786.69 N/m,
  c = 1637.58 N s/m, v0 = 1 m/s, no gravity) on the plate, starting exactly at zero
  overlap (phase 0: the first in-contact position is v0 dt deep).  Coefficient of
  restitution, contact duration (between the overlap's zero crossings, interpolated
  linearly between steps) and maximum overlap
  against the exact solution of m x'' + c x' + k x = 0, x(0) = 0, x'(0) = v0
  (:func:`impact_exact`), without and with the no-tension clip;
* ``hertz-impact``: the elastic Hertz impact of the ball-on-plate preset (R = 10 mm, E = 1e7 Pa,
  nu = 0.3, 1 m/s): contact time and maximum overlap against t_c = 2.868 (m*^2/(R* E*^2 v))^(1/5) and
  d_max = (15 m* v^2/(16 E* sqrt R*))^(2/5), restitution against 1 (the work-precision line of the
  Hertz-Mindlin law beside the linear law's ``impact-*``);
* ``fig5`` ``fig6`` ``fig7``: final velocity and time to pure rolling against
  v_f = (5 v0 + 2 w0 R)/7 and t_s = 2 |u0| / (7 mu g);
* ``cdt`` and ``epsd`` (eta_r = 0): stopping distance against 7 v0^2 / (10 mu_r g);
* ``pile``: the angle of repose of a small poured pile, as an ensemble of ``PILE_SEEDS`` seeds per dt and
  precision (a pile is chaotic: one realisation against another is scatter, not error): the mean
  with its 95 % half-width, against the finest-dt float64 ensemble, and whether the two means differ
  at 95 % (Welch's interval of the difference excludes 0).  With ``--pile-ensembles DIR ...`` the pile
  rows are instead the converged pile's ensembles of ``docs/bench/pile-cost.md`` (the sweeps of
  ``bench/pile_cost.py``): every ensemble that differs from its reference (float64, dt 1e-5 s) only in
  the time step and the precision, against that reference.

Outputs: accuracy.csv, accuracy.png (error against wall time, log-log: a
work-precision diagram) and accuracy.md (the measured convergence orders, the errors
at the default dt, and the reference orders of verification.md section 5).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..engine.solver import DEFAULT_DT_FRACTION

FRACTIONS = (0.9, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01)
QUICK_FRACTIONS = (0.5, 0.05, 0.01)
G = 9.81

# The Section-1 sphere
R_BALL, RHO_BALL, KN, CN = 0.1, 1946.0, 10822786.69, 1637.58


def impact_exact(m, k, c, v0, tension: bool) -> dict:
    """Exact normal impact of a linear spring-dashpot, x(0) = 0, x'(0) = v0 > 0 (x: overlap).

    x(t) = (v0 / w_d) exp(-z w t) sin(w_d t),  w = sqrt(k/m), z = c / (2 sqrt(k m)), w_d = w sqrt(1 - z^2).
    With tension: the contact ends at x = 0, t_c = pi / w_d, e = exp(-z pi / sqrt(1 - z^2)).
    No tension: the force k x + c x' reaches zero at t_f < t_c (found by bisection); the sphere
    then leaves at the constant speed |x'(t_f)| = e v0 and the overlap closes at t_f + x(t_f)/|x'(t_f)|.
    x_max at tan(w_d t) = w_d / (z w) (the same for both).
    """
    w = math.sqrt(k / m)
    z = c / (2 * math.sqrt(k * m))
    wd = w * math.sqrt(1 - z * z)

    def x(t):
        return v0 / wd * math.exp(-z * w * t) * math.sin(wd * t)

    def xd(t):
        return v0 * math.exp(-z * w * t) * (math.cos(wd * t) - z * w / wd * math.sin(wd * t))

    t_max = math.atan2(wd, z * w) / wd
    out = {"x_max": x(t_max)}
    if tension:
        out["t_c"] = math.pi / wd
        out["cor"] = math.exp(-z * math.pi / math.sqrt(1 - z * z))
        return out
    a, b = t_max, math.pi / wd  # k x + c x' > 0 at t_max, < 0 at pi/w_d
    for _ in range(200):
        mid = 0.5 * (a + b)
        if k * x(mid) + c * xd(mid) > 0:
            a = mid
        else:
            b = mid
    t_f = 0.5 * (a + b)
    out["t_force"] = t_f
    out["cor"] = abs(xd(t_f)) / v0
    out["t_c"] = t_f + x(t_f) / abs(xd(t_f))
    return out


def impact_run(frac, precision, tension):
    from ..engine.materials import ContactParams, Material
    from ..engine.builder import ModelBuilder
    from ..engine.monitor import TrackParticle
    from ..engine.solver import Solver

    b = ModelBuilder(precision=precision, normal_tension=tension)
    ball = b.add_material(Material("ball", RHO_BALL))
    plate = b.add_material(Material("plate", RHO_BALL))
    b.set_contact(ball, plate, ContactParams(kn=KN, cn=CN))
    b.add_plane((0, 0, 0), (0, 0, 1), plate)
    b.add_sphere((0, 0, R_BALL), R_BALL, ball, v=(0, 0, -1.0))
    model, state = b.finalize()
    solver = Solver(model, state, dt_fraction=frac, gravity=(0, 0, 0))
    m = model.mass_np[0]
    ex = impact_exact(m, KN, CN, 1.0, tension)
    steps = int(math.ceil(1.3 * ex["t_c"] / solver.dt)) + 2
    mon = solver.add_monitor(TrackParticle(model, state, index=0, record_every=1))
    wall = solver.run(steps=steps)
    ts = mon.timeseries()
    d = R_BALL - np.asarray(ts["z"], dtype=float)
    inside = np.nonzero(d > 0)[0]
    i0, i1 = int(inside[0]), int(inside[-1])
    # contact duration: overlap zero crossings interpolated linearly between steps
    t_in = (i0 - 1 - d[i0 - 1] / (d[i0] - d[i0 - 1])) * solver.dt
    t_out = (i1 + d[i1] / (d[i1] - d[i1 + 1])) * solver.dt
    vals = {"cor": float(ts["vz"][-1]) / 1.0, "t_c": t_out - t_in, "x_max": float(d.max())}
    return solver, wall, steps, [(q, vals[q], ex[q]) for q in ("cor", "t_c", "x_max")]


def _hertz_case(frac, precision):
    from ..engine.materials import hertz_contact_time
    from ..params import resolve
    from ..scenes import ball_on_plate as bp

    # (force_dt: at 0.9 of the limit the ball's first step is 0.105 R, above the initial-speed guard's 0.1 R)
    cfg = resolve(bp.PARAMS, bp.CASES, "hertz-impact", sets=[f"time.dt_fraction={frac}", f"precision={precision}",
                                                           "output.samples=1000000", "output.render=false",
                                                           "time.force_dt=true"])
    summary, _, solver = bp.simulate(cfg)
    R, E, nu = cfg["ball.radius"], cfg["material.youngs_modulus"], cfg["material.poisson_ratio"]
    m = cfg["ball.density"] * 4 / 3 * math.pi * R**3
    e_star = E / (2 * (1 - nu**2))
    v = abs(cfg["ball.vz0"])
    rows = [("t_c", summary["contact_time"], hertz_contact_time(e_star, R, m, v)),
            ("x_max", summary["max_overlap"], (15 * m * v * v / (16 * e_star * math.sqrt(R))) ** 0.4),
            ("cor", summary["restitution"], 1.0)]
    return solver, summary["wall_time_s"], summary["steps"], rows


def _ball_case(case, frac, precision):
    from ..params import resolve
    from ..scenes import ball_on_plate as bp

    cfg = resolve(bp.PARAMS, bp.CASES, case, sets=[f"time.dt_fraction={frac}", f"precision={precision}",
                                                   "output.samples=100"])
    summary, _, solver = bp.simulate(cfg)
    v0, w0, R, mu = cfg["ball.v0"], cfg["ball.omega0"], cfg["ball.radius"], cfg["contact.mu"]
    rows = []
    if case in ("fig5", "fig6", "fig7"):
        sign = 1.0 if cfg["ball.spin_convention"] == "rolling" else -1.0
        u0 = v0 - sign * w0 * R
        vf = (5 * v0 + 2 * sign * w0 * R) / 7
        rows.append(("final_v", summary["final_velocity"], vf))
        rows.append(("t_roll", summary["time_to_pure_rolling"], 2 * abs(u0) / (7 * mu * cfg["gravity"])))
    else:
        rows.append(("stop_distance", summary["max_displacement"], 7 * v0**2 / (10 * cfg["rolling.mu_r"] * cfg["gravity"])))
    return solver, summary["wall_time_s"], summary["steps"], rows


PILE_SEEDS, QUICK_PILE_SEEDS = 4, 2


def _pile(frac, precision, quick, seed=1):
    from ..params import resolve
    from ..scenes import poured_pile as pp

    sets = ["time.dt=auto", f"time.dt_fraction={frac}", f"precision={precision}", "output.render=false",
            "output.frame_interval=0", "rolling.mu_r=0.3", f"seed={seed}"]
    sets += (["pour.count=80", "base.radius=0.02", "settle.max_time=0.3"] if quick else
             ["pour.count=250", "base.radius=0.03", "settle.max_time=0.6"])
    cfg = resolve(pp.PARAMS, pp.CASES, "small", sets=sets)
    summary, rep, solver = pp.simulate(cfg)
    return solver, summary["wall_time_s"], summary, rep.angle_deg


def pile_ensemble_runs(sweeps) -> list:
    """(precision, dt / limit, dt, [summaries]) of the pile-cost sweeps' ensembles that differ from the
    reference only in the time step and the precision, the reference first."""
    from .pile_cost import LEVERS, REFERENCE, ensembles

    groups = ensembles(sweeps)
    rest = [k for k in LEVERS if k not in ("time.dt", "precision")]
    ref_rest = tuple(REFERENCE[k] for k in rest)
    chosen = []
    for key, runs in groups.items():
        c = dict(zip(LEVERS, key))
        if tuple(c[k] for k in rest) == ref_rest:
            limit = runs[0]["dt_limit"]
            chosen.append((c["precision"], c["time.dt"] / limit, c["time.dt"], runs))
    chosen.sort(key=lambda g: (g[0] != REFERENCE["precision"] or g[2] != REFERENCE["time.dt"], g[0], g[2]))
    if not chosen or (chosen[0][0], chosen[0][2]) != (REFERENCE["precision"], REFERENCE["time.dt"]):
        raise ConfigError("--pile-ensembles", " ".join(map(str, sweeps)), "sweeps holding the reference ensemble "
                          "(float64, dt 1e-5 s: bench/pile_cost.py)")
    return chosen


def run(out: Path, quick: bool = False, log=print, pile_ensembles=None) -> list[dict]:
    fracs = QUICK_FRACTIONS if quick else FRACTIONS
    precisions = ("float64",) if quick else ("float64", "float32")
    rows = []

    def add(case, quantity, precision, solver, frac, value, ref, wall, psteps):
        err = None if value is None or ref in (None, 0) else abs(value - ref) / abs(ref)
        rows.append({"case": case, "quantity": quantity, "precision": precision, "dt": solver.dt,
                     "dt_over_limit": frac, "value": value, "reference": ref, "rel_error": err, "wall_s": wall,
                     "particle_steps_per_s": psteps / wall if wall > 0 else None})

    for precision in precisions:
        for tension in (False, True):
            case = "impact-tension" if tension else "impact-clip"
            for f in fracs:
                solver, wall, steps, res = impact_run(f, precision, tension)
                for q, v, ref in res:
                    add(case, q, precision, solver, f, v, ref, wall, steps)
            log(f"{case} {precision}: done")
        for f in fracs:
            solver, wall, steps, res = _hertz_case(f, precision)
            for q, v, ref in res:
                add("hertz-impact", q, precision, solver, f, v, ref, wall, steps)
        log(f"hertz-impact {precision}: done")
        for case in (("fig6", "cdt") if quick else ("fig5", "fig6", "fig7", "cdt", "epsd-elastic")):
            for f in fracs:
                solver, wall, steps, res = _ball_case(case, f, precision)
                for q, v, ref in res:
                    add(case.replace("-elastic", ""), q, precision, solver, f, v, ref, wall, steps)
            log(f"{case} {precision}: done")
    # the pile: ensembles of seeds, against the finest-dt float64 ensemble
    from ..measure.stats import mean_ci
    from .pile_size import welch

    pile = []  # (precision, dt / limit, dt, wall of the runs, [(wall, summary)], angles)
    if pile_ensembles:
        for precision, f, dt, runs in pile_ensemble_runs(pile_ensembles):
            pile.append((precision, f, dt, sum(s["wall_time_s"] for s in runs), [(s["wall_time_s"], s) for s in runs],
                         [s["angle_of_repose_deg"] for s in runs]))
        ref_angles = pile[0][5]
    else:
        pile_fracs = (0.4, 0.1) if quick else (0.5, 0.2, 0.1, 0.05)
        seeds = QUICK_PILE_SEEDS if quick else PILE_SEEDS
        for precision in precisions:
            for f in pile_fracs:
                runs = [_pile(f, precision, quick, seed) for seed in range(1, seeds + 1)]
                angles = [a for *_, a in runs]
                pile.append((precision, f, runs[0][0].dt, sum(r[1] for r in runs), [(r[1], r[2]) for r in runs],
                             angles))
                m, _, hw, _ = mean_ci(angles)
                log(f"pile {precision} dt/limit {f}: {m:.2f} +- {hw:.2f} deg over {seeds} seeds")
        ref_angles = next(a for p, f, *_, a in pile if p == "float64" and f == min(pile_fracs))
    ref = mean_ci(ref_angles)[0]
    for precision, f, dt, wall, runs, angles in pile:
        psteps = sum((s["particle_steps_per_s"] or 0) * w for w, s in runs)
        m, _, hw, n = mean_ci(angles)
        is_ref = angles is ref_angles
        diff, dhw = (0.0, 0.0) if is_ref else welch(angles, ref_angles)
        rows.append({"case": "pile", "quantity": "angle_deg", "precision": precision, "dt": dt,
                     "dt_over_limit": f, "value": m, "reference": ref,
                     "rel_error": abs(m - ref) / abs(ref) if ref else None, "wall_s": wall,
                     "particle_steps_per_s": psteps / wall if wall > 0 else None, "ci95": hw, "n": n,
                     "diff_ci95": dhw, "differs": None if is_ref or dhw != dhw else bool(abs(diff) > dhw)})
    # self-convergence: the error against the finest dt of the same case, quantity and precision
    for r in rows:
        fin = min((q for q in rows if (q["case"], q["quantity"], q["precision"]) == (r["case"], r["quantity"],
                                                                                       r["precision"])),
                  key=lambda q: q["dt_over_limit"])
        ok = r["value"] is not None and fin["value"] not in (None, 0) and fin is not r
        r["rel_error_vs_finest"] = abs(r["value"] - fin["value"]) / abs(fin["value"]) if ok else None
    write(out, rows, quick, pile_ensembles)
    return rows


def convergence_order(rows, case, quantity, precision, key="rel_error"):
    """Least-squares slope of log(error) against log(dt) over dt <= 0.2 x limit (errors above 1e-12)."""
    pts = [(r["dt"], r[key]) for r in rows if r["case"] == case and r["quantity"] == quantity
           and r["precision"] == precision and r[key] and r[key] > 1e-12 and r["dt_over_limit"] <= 0.2]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


MAIN = {"impact-clip": "cor", "impact-tension": "cor", "hertz-impact": "t_c", "fig5": "final_v", "fig6": "final_v",
        "fig7": "final_v", "cdt": "stop_distance", "epsd": "stop_distance", "pile": "angle_deg"}
EXPECTED = {("impact-clip", "cor"): "1 (damped, SE)", ("impact-tension", "cor"): "1 (damped, SE)",
            ("impact-clip", "t_c"): "1 (damped)", ("impact-tension", "t_c"): "1 (damped)",
            ("impact-clip", "x_max"): "1", ("impact-tension", "x_max"): "1"}


def write(out: Path, rows, quick, pile_ensembles=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.output import write_text

    out.mkdir(parents=True, exist_ok=True)
    cols = ["case", "quantity", "precision", "dt", "dt_over_limit", "value", "reference", "rel_error",
            "rel_error_vs_finest", "wall_s", "particle_steps_per_s", "ci95", "n", "diff_ci95", "differs"]
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else (f"{r[c]:.10g}" if isinstance(r[c], float) else r[c]) for c in cols])
    write_text(out / "accuracy.csv", buf.getvalue())
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for k, (case, q) in enumerate(MAIN.items()):
        for prec, style in (("float64", "-o"), ("float32", "--s")):
            sel = [r for r in rows if r["case"] == case and r["quantity"] == q and r["precision"] == prec
                   and r["rel_error"]]
            if sel:
                ax.loglog([r["wall_s"] for r in sel], [r["rel_error"] for r in sel], style, color=f"C{k}",
                          label=f"{case} {q} {prec}", ms=4)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("relative error")
    ax.set_title("work-precision: dt from 0.9 to 0.01 of the stability limit")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    tmp = out / "accuracy.png.tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out / "accuracy.png")
    flags = (" --quick" if quick else "") + (" --pile-ensembles " + " ".join(map(str, pile_ensembles))
                                             if pile_ensembles else "")
    md = ["# Speed against error", "", f"`rollsim bench accuracy{flags}`; relative errors "
          "against the analytic values (pile: against the finest-dt float64 run).  Order = slope of log error against "
          "log dt over dt <= 0.2 x limit, against the reference and (self-convergence) against the finest dt of the "
          "same case; an error that stops falling is a floor set by the model, not by dt (see the notes below).", "",
          "| case | quantity | precision | order vs reference | order vs finest dt | expected (verification.md 5) | "
          f"error at 0.9x | error at default ({DEFAULT_DT_FRACTION:g}x) | error at finest | wall at default [s] |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    keys = sorted({(r["case"], r["quantity"], r["precision"]) for r in rows}, key=lambda k: (list(MAIN).index(k[0]), k[1], k[2]))
    for case, q, prec in keys:
        sel = {r["dt_over_limit"]: r for r in rows if (r["case"], r["quantity"], r["precision"]) == (case, q, prec)}

        def e(f):
            r = sel.get(f)
            return "-" if r is None or r["rel_error"] is None else f"{r['rel_error']:.2e}"

        order = convergence_order(rows, case, q, prec) if case != "pile" else None  # chaotic: no order
        order_f = convergence_order(rows, case, q, prec, "rel_error_vs_finest") if case != "pile" else None
        d = sel.get(DEFAULT_DT_FRACTION)
        wall_d = "-" if d is None else f"{d['wall_s']:.3f}"
        md.append(f"| {case} | {q} | {prec} | {'-' if order is None else f'{order:.2f}'} | "
                  f"{'-' if order_f is None else f'{order_f:.2f}'} | "
                  f"{EXPECTED.get((case, q), '-')} | {e(max(sel))} | {e(DEFAULT_DT_FRACTION)} | {e(min(sel))} | "
                  f"{wall_d} |")
    md += ["", "Notes:", "",
           "- impact: the sphere starts exactly at zero overlap (phase 0), the worst case of verification.md 5, whose "
           "SE columns these runs reproduce (tests/test_accuracy.py). The damped COR error depends on the phase of the "
           "last in-contact step as well, so it is not monotone in dt: the fitted order is that of its envelope.",
           "- fig5-7: the final velocity carries the residual stick oscillation of the finite tangential spring "
           "(mu g / w_t damped over the run, verification.md 1.3) and the lever arm R - d: a model floor near 2e-5, "
           "reached already at 0.9x; t_roll is the contact point's first zero crossing of the slip (interpolated in the "
           "step), about 30 us before the rigid-body t_s (the cap includes the dashpot): a floor near 9e-4.",
           "- cdt / epsd: 7 v0^2/(10 mu_r g) is the rigid-body distance; epsd adds the elastic rolling spring's "
           "rocking (R theta_y, about 0.36 %), so its floor is the model's, not dt's.",
           "- pile: a poured pile is chaotic: runs at different dt are different realisations, so each row is an "
           "ensemble of seeds; its mean ± 95 % half-width and whether it differs from the "
           + ("reference ensemble (float64, dt 1e-5 s) at 95 % (Welch); the ensembles are the converged pile's of "
              "docs/bench/pile-cost.md (its sweeps: the directories above), those that differ from the reference "
              "only in dt and precision:" if pile_ensembles else
              "finest float64 ensemble at 95 % (Welch):")]
    for r in rows:
        if r["case"] == "pile":
            md.append(f"  - {r['precision']} at {r['dt_over_limit']:.3g}x: {r['value']:.2f} ± {r['ci95']:.2f}° "
                      f"(n = {r['n']}), difference {r['value'] - r['reference']:+.2f} ± {r['diff_ci95']:.2f}°: "
                      + ("the reference" if r["differs"] is None and r["diff_ci95"] == 0 else
                         "differs at 95 %" if r["differs"] else "equal at 95 %"))
    write_text(out / "accuracy.md", "\n".join(md) + "\n")
