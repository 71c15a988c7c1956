"""The report of the paper-pile-study sweep preset (``studies/sweep.py``): the source paper's two
conclusions about poured piles tested at 95 % confidence on every run of the sweep, and the exponents of
Zhou, Xu, Yu & Zulli's (2002) correlation fitted with their intervals."""

from __future__ import annotations

import math

from ..measure.stats import mean_ci, ols, slope_ci
from ..measure.stats import to_float as _num
from .pile_size import sweep_wall


SIZE_TOLERANCE_DEG = 2.0  # "limited influence": the size effect over the studied range is within +-2 deg


def _verdict(lo: float, hi: float, positive_means_yes: bool = True) -> str:
    """'confirmed' / 'refuted' / 'undecided' for a claim that an effect is positive (interval lo..hi)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "undecided"
    if lo > 0:
        return "confirmed" if positive_means_yes else "refuted"
    if hi < 0:
        return "refuted" if positive_means_yes else "confirmed"
    return "undecided"


DESIGN_KEYS = [("base.radius", "base radius [mm]", 1e3), ("pour.radius", "cylinder radius [mm]", 1e3),
               ("pour.gap", "drop gap [mm]", 1e3), ("pour.rate", "pour rate [1/s]", 1.0),
               ("pour.interval", "batch interval [ms]", 1e3), ("pour.speed", "insertion speed [m/s]", 1.0),
               ("settle.ke", "settled below [J]", 1.0)]


def _design(rows, radii) -> list[str]:
    """The pour of each radius, as the sweep ran it (the keys swept with the radius)."""
    keys = [k for k in DESIGN_KEYS if rows and k[0] in rows[0]]
    if not keys:
        return []
    md = ["How each radius is poured (swept with it):", "", "| r [mm] | " + " | ".join(k[1] for k in keys) + " |",
          "|---|" + "---|" * len(keys)]
    for rad in radii:
        r0 = next(r for r in rows if r["particles.radius"] == rad)
        md.append(f"| {_num(rad) * 1e3:g} | " + " | ".join(f"{_num(r0[k]) * f:.4g}" for k, _, f in keys) + " |")
    return md + [""]


def paper_pile_report(rows, state, wall) -> str:
    """report.md of the paper-pile-study preset: each of the paper's two conclusions tested at 95 %
    confidence on every run of the sweep (all seeds).

    1. Rolling resistance raises the angle: per radius, the least-squares slope of the angle against mu_r
       with its 95 % interval (``stats.slope_ci``); confirmed where the interval lies above 0 for every
       radius, refuted where it lies below 0 for one, else undecided.
    2. Particle size has limited influence (the paper) against the angle decreasing with size (Zhou, Xu,
       Yu & Zulli, Phys. Rev. E 64, 021301, 2001): the multiple regression angle = a + b mu_r + c d over
       every run gives c with its 95 % interval; the size effect over the studied range is c (d_max - d_min).
       Limited influence is confirmed when that effect's interval lies within +-``SIZE_TOLERANCE_DEG``,
       refuted when it lies wholly outside, else undecided; Zhou et al.'s trend is supported when c's
       interval lies below 0.
    3. Zhou, Xu, Yu & Zulli (Powder Technol. 125, 45, 2002) give phi = 68.61 mu_pp^0.27 mu_pw^0.22
       mu_r,pp^0.06 mu_r,pw^0.12 d^-0.2 with rolling friction as a length and d in mm: the fit
       ln phi = ln A + alpha ln mu_r + beta ln d over the runs with mu_r > 0 gives the exponents with their
       95 % intervals (mu_r here is dimensionless, the torque limit mu_r R* F_n: as a length it is
       mu_r R, so Zhou's d exponent corresponds to beta - alpha)."""
    done = [r for r in rows if r["status"] == "done" and math.isfinite(_num(r["angle_of_repose_deg"]))]
    mus = sorted({r["rolling.mu_r"] for r in rows}, key=_num)
    radii = sorted({r["particles.radius"] for r in rows}, key=_num)
    seeds = state.get("seeds", 1)
    cell = {}
    for r in done:
        cell.setdefault((r["rolling.mu_r"], r["particles.radius"]), []).append(_num(r["angle_of_repose_deg"]))
    counts = ", ".join(f"{_num(rad) * 1e3:g} mm: {_num(next((r['pour.count'] for r in rows if r['particles.radius'] == rad), 0)):.0f}"
                       for rad in radii) if "pour.count" in (rows[0] if rows else {}) else ""
    md = ["# Paper pile study: angle of repose vs rolling resistance and particle size", "",
          f"`rollsim sweep poured-pile --preset paper-pile-study` ({len(done)} of {len(rows)} runs done, {seeds} "
          f"seed(s) per point; {sweep_wall(wall, done, state.get('stopped_invocations', 0))}; the runs' own wall times add "
          f"up to {sum(_num(r.get('wall_time_s')) for r in done):.0f} s; rough base, epsd rolling resistance"
          + (f"; spheres per radius {counts}" if counts else "")
          + (f"; common settings {', '.join(state['sets'])}" if state.get("sets") else "") + ").", "",
          *_design(rows, radii),
          "Angle of repose [deg]: mean over the seeds ± 95 % confidence half-width (Student t).", "",
          "| mu_r | " + " | ".join(f"r = {_num(r) * 1e3:g} mm" for r in radii) + " |",
          "|---|" + "---|" * len(radii)]
    for m in mus:
        cells = []
        for rad in radii:
            v = cell.get((m, rad), [])
            mean, _, hw, n = mean_ci(v)
            cells.append("failed" if n == 0 else (f"{mean:.1f} ± {hw:.1f} (n = {n})" if n > 1 else f"{mean:.1f} (n = 1)"))
        md.append(f"| {m} | " + " | ".join(cells) + " |")
    # conclusion 1
    md += ["", "## Conclusion 1: rolling resistance raises the angle of repose", "",
           "| r [mm] | slope [deg per unit mu_r] | 95 % interval | runs | verdict |", "|---|---|---|---|---|"]
    verdicts = []
    for rad in radii:
        pts = [(_num(r["rolling.mu_r"]), _num(r["angle_of_repose_deg"])) for r in done if r["particles.radius"] == rad]
        b, hw, _ = slope_ci(*zip(*pts)) if len(pts) >= 2 else (math.nan, math.nan, math.nan)
        v = _verdict(b - hw, b + hw)
        verdicts.append(v)
        md.append(f"| {_num(rad) * 1e3:g} | {b:.1f} | {b - hw:.1f} … {b + hw:.1f} | {len(pts)} | {v} |")
    v1 = ("refuted" if "refuted" in verdicts else "confirmed" if verdicts and all(v == "confirmed" for v in verdicts)
          else "undecided")
    md += ["", f"**{v1.capitalize()} at 95 %** (confirmed: the slope's interval above 0 for every radius; refuted: "
           "below 0 for one)."]
    # conclusion 2
    md += ["", "## Conclusion 2: particle size has limited influence", ""]
    X = [(1.0, _num(r["rolling.mu_r"]), 2e3 * _num(r["particles.radius"])) for r in done]
    y = [_num(r["angle_of_repose_deg"]) for r in done]
    if len(radii) >= 2 and len(done) > 3:
        beta, hw, dof = ols(X, y)
        span = 2e3 * (_num(radii[-1]) - _num(radii[0]))
        eff, eff_hw = beta[2] * span, hw[2] * span
        lo, hi = eff - eff_hw, eff + eff_hw
        if -SIZE_TOLERANCE_DEG <= lo and hi <= SIZE_TOLERANCE_DEG:
            v2 = "confirmed"
        elif lo > SIZE_TOLERANCE_DEG or hi < -SIZE_TOLERANCE_DEG:
            v2 = "refuted"
        else:
            v2 = "undecided"
        zhou = "supported" if beta[2] + hw[2] < 0 else ("contradicted" if beta[2] - hw[2] > 0 else "undecided")
        md += [f"Regression over {len(done)} runs, angle = a + b mu_r + c d (d the diameter in mm): b = {beta[1]:.1f} "
               f"± {hw[1]:.1f} deg per unit mu_r, c = {beta[2]:.2f} ± {hw[2]:.2f} deg per mm ({dof} degrees of "
               f"freedom). Size effect over d = {2e3 * _num(radii[0]):g} … {2e3 * _num(radii[-1]):g} mm: "
               f"{eff:.1f} ± {eff_hw:.1f}° (95 %).", "",
               f"**Limited influence: {v2} at 95 %** (confirmed: the size effect's interval within "
               f"±{SIZE_TOLERANCE_DEG:g}°; refuted: wholly outside). **Zhou et al. 2001, the angle decreases with "
               f"size: {zhou}** (supported: c's interval below 0)."]
    # the power law
    pl = [(r, _num(r["rolling.mu_r"]), 2e3 * _num(r["particles.radius"]), _num(r["angle_of_repose_deg"]))
          for r in done if _num(r["rolling.mu_r"]) > 0 and _num(r["angle_of_repose_deg"]) > 0]
    md += ["", "## Exponents of the correlation of Zhou, Xu, Yu & Zulli (2002)", ""]
    if len(pl) > 3 and len({p[1] for p in pl}) > 1 and len({p[2] for p in pl}) > 1:
        Xp = [(1.0, math.log(p[1]), math.log(p[2])) for p in pl]
        beta, hw, dof = ols(Xp, [math.log(p[3]) for p in pl])
        # the same fit with rolling friction as a length (mu_r R = mu_r d / 2): ln phi = ln A' + alpha
        # ln(mu_r d) + (beta - alpha) ln d, so the last coefficient is Zhou's d exponent, with its interval
        Xl = [(1.0, math.log(p[1] * p[2]), math.log(p[2])) for p in pl]
        bl, hl, _ = ols(Xl, [math.log(p[3]) for p in pl])
        md += [f"ln phi = ln A + alpha ln mu_r + beta ln d over the {len(pl)} runs with mu_r > 0: alpha = "
               f"{beta[1]:.3f} ± {hw[1]:.3f}, beta = {beta[2]:.3f} ± {hw[2]:.3f} (95 %); with rolling friction as a "
               f"length (mu_r R), as Zhou et al. write it, the d exponent is beta - alpha = {bl[2]:.3f} ± {hl[2]:.3f} "
               "(95 %, the fit on ln(mu_r d) and ln d). "
               "Theirs: mu_r,pp^0.06 mu_r,pw^0.12 (0.18 together for one rolling coefficient on particles and "
               "base) and d^-0.2. Their set-up differs (piles formed in a container between two walls, whose "
               "spacing also changes the angle, other friction coefficients and sizes), so the exponents "
               "compare in sign and order, not digit for digit."]
        zhou_d = ("falls with size" if bl[2] + hl[2] < 0 else "rises with size" if bl[2] - hl[2] > 0 else
                  "does not change with size")
        md += ["", "The two conclusions about size answer different questions. At a fixed dimensionless mu_r (the "
               "torque limit mu_r R* F_n, the paper's and rollsim's law) the exponent of d is beta = "
               f"{beta[2]:.3f} ± {hw[2]:.3f}. At a fixed rolling friction length (Zhou et al.'s law: the torque limit "
               f"a length times F_n), a larger sphere has a smaller mu_r, so the angle {zhou_d} at 95 %: d exponent "
               f"{bl[2]:.3f} ± {hl[2]:.3f}, against Zhou et al.'s -0.2."]
    return "\n".join(md) + "\n"
