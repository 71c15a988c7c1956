"""The report of the pile-size sweep preset (``studies/sweep.py``): how the angle of repose of the rough
pile depends on the number of spheres, and the smallest pile whose angle is the largest pile's.

Design (the preset's comment says the same): r = 2 mm, mu_r = 0.1 and 0.4, N from about 600 to 20 000
spheres, each N poured as the 600-sphere ``rough`` case scaled by s = (N / 600)^(1/3): the base disc and
the insertion cylinder grow as s, so the pile covers its base as the 600-sphere pile covers its own (the
spheres that roll over the rim are removed, in the same proportion); the rate grows as s^2, the same
feed of particles per area of the cylinder per second; the drop height (pour.gap) stays.  A base large
enough that nothing leaves it would instead let the large piles spread into a wider, flatter foot than
the small ones: the base would then set part of the size effect.

Convergence: the smallest N whose mean lies within ``TOLERANCE_DEG`` of the largest pile's mean for every
mu_r (the criterion on the means), reported with the difference's 95 % interval (Welch) so that a reader
sees how sharply the data decides it.  The reference is the largest N measured at every mu_r.
"""

from __future__ import annotations

import math

from ..measure.stats import mean_ci, t_quantile
from ..measure.stats import to_float as _num

TOLERANCE_DEG = 1.0
KEY_N = "pour.count"
KEY_MU = "rolling.mu_r"


def welch(a: list[float], b: list[float], level: float = 0.95) -> tuple[float, float]:
    """mean(a) - mean(b) and the half-width of its confidence interval (Welch 1947: the variances need not
    be equal; degrees of freedom by the Welch-Satterthwaite formula).  nan where either has < 2 values."""
    if len(a) < 2 or len(b) < 2:
        return (sum(a) / len(a) - sum(b) / len(b)) if a and b else math.nan, math.nan
    ma, mb = sum(a) / len(a), sum(b) / len(b)
    va = sum((x - ma) ** 2 for x in a) / (len(a) - 1) / len(a)
    vb = sum((x - mb) ** 2 for x in b) / (len(b) - 1) / len(b)
    se2 = va + vb
    if se2 == 0:
        return ma - mb, 0.0
    dof = se2**2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return ma - mb, t_quantile(0.5 + level / 2, dof) * math.sqrt(se2)


def groups(rows) -> dict:
    """{(mu_r text, N): [angle of each finished run]}"""
    out = {}
    for r in rows:
        a = _num(r.get("angle_of_repose_deg"))
        if r.get("status") == "done" and math.isfinite(a):
            out.setdefault((r[KEY_MU], int(_num(r[KEY_N]))), []).append(a)
    return out


def converged_size(rows) -> tuple[int | None, dict, int | None]:
    """The smallest N whose mean is within ``TOLERANCE_DEG`` of the reference pile's mean for every mu_r,
    per (mu_r, N) the difference to the reference's mean with its 95 % half-width, and the reference: the
    largest N measured at every mu_r (a larger pile measured at some mu_r only is reported beside it, not
    used).  (None, {}, None) without any size measured at every mu_r."""
    g = groups(rows)
    mus = sorted({m for m, _ in g}, key=_num)
    complete = sorted({n for _, n in g if all((m, n) in g for m in mus)})
    if not complete:
        return None, {}, None
    top = complete[-1]
    diffs = {(m, n): welch(g[(m, n)], g[(m, top)]) for (m, n) in g}  # a larger pile measured at some mu_r only too
    for n in complete:
        if all(abs(diffs[(m, n)][0]) <= TOLERANCE_DEG for m in mus):
            return n, diffs, top
    return top, diffs, top


def _fmt(v: float, spec: str) -> str:
    return format(v, spec) if math.isfinite(v) else "–"


def sweep_wall(wall: float, done_rows, stopped: int = 0) -> str:
    """The sweep's wall time as far as it is known, for a report.  ``stopped``: invocations that were killed
    (each recorded its time up to its last finished point, ``sweep.run``); a run resumed from a checkpoint
    where no stopped invocation is recorded shows an older one that recorded nothing."""
    resumed = sum(1 for r in done_rows if _num(r.get("resumed")) > 0)
    if stopped:
        return (f"sweep wall time {wall:.0f} s over every invocation, {stopped} of them killed (each counted to "
                "its last finished point)")
    if wall <= 0:
        return "the sweep's own wall time was not recorded (its invocations were stopped before they ended)"
    if resumed:
        return (f"sweep wall time {wall:.0f} s recorded by the invocations that ran to their end; {resumed} runs "
                "were resumed from a checkpoint after an invocation was stopped, whose time is not in it")
    return f"sweep wall time {wall:.0f} s over every invocation"


def pile_size_report(rows, state, wall) -> str:
    """report.md of the pile-size preset: per N and mu_r the angle's mean and 95 % half-width, the other
    methods' means, the spheres kept, the difference to the largest pile, and the converged size."""
    g = groups(rows)
    mus = sorted({r[KEY_MU] for r in rows}, key=_num)
    sizes = sorted({int(_num(r[KEY_N])) for r in rows})
    done = [r for r in rows if r["status"] == "done"]
    by = {}
    for r in done:
        by.setdefault((r[KEY_MU], int(_num(r[KEY_N]))), []).append(r)
    counts = sorted({len(a) for a in g.values()})
    seeds = (f"{counts[0]}" if counts[0] == counts[-1] else f"{counts[0]}–{counts[-1]}") if counts else \
        f"{state.get('seeds', 1)}"
    n_conv, diffs, top = converged_size(rows)
    ref = top if top is not None else "largest"
    md = ["# Pile size: the angle of repose against the number of spheres", "",
          f"`rollsim sweep poured-pile --preset pile-size` ({len(done)} of {len(rows)} runs done, {seeds} seeds per "
          f"point; " + sweep_wall(wall, done, state.get("stopped_invocations", 0))
          + f"; the runs' own wall times add up to {sum(_num(r.get('wall_time_s')) for r in done):.0f} s; rough base, "
          "r = 2 mm, epsd rolling resistance). "
          "Each N is the 600-sphere rough pour scaled by s = (N/600)^(1/3): base disc and insertion cylinder x s, "
          "rate x s^2 (the same feed per area), drop height kept (rollsim/studies/pile_size.py says why).", "",
          "Angle of repose [deg] (sector fits of the free surface): mean over the seeds ± 95 % confidence "
          "half-width (Student t); beside it the difference to the largest pile's mean ± its 95 % half-width "
          "(Welch).", "",
          "| N | base radius [mm] | " + " | ".join(f"mu_r = {m}: angle | vs N = {ref}" for m in mus)
          + " | 2H/D angle (" + ", ".join(mus) + ") | kept in the pile | settled | wall time per run [s] |",
          "|---|---|" + "---|---|" * len(mus) + "---|---|---|---|"]
    for n in sizes:
        runs = [r for m in mus for r in by.get((m, n), [])]
        base = next((_num(r["base.radius"]) for r in rows if int(_num(r[KEY_N])) == n), math.nan)
        cells = []
        for m in mus:
            mean, _, hw, k = mean_ci(g.get((m, n), []))
            cells.append("not run" if k == 0 else f"{mean:.1f} ± {hw:.1f} (n = {k})" if k > 1 else f"{mean:.1f} (n = 1)")
            d, dh = diffs.get((m, n), (math.nan, math.nan))
            cells.append("reference" if n == top else "" if not math.isfinite(d) else
                         f"{d:+.1f} ± {dh:.1f}" if math.isfinite(dh) else f"{d:+.1f}")
        hd = ", ".join(_fmt(mean_ci([_num(r['height_diameter_angle_deg']) for r in by.get((m, n), [])])[0], ".1f")
                       for m in mus)
        kept = mean_ci([_num(r["n_in_pile"]) / n for r in runs])[0] if runs else math.nan
        settled = sum(str(r.get("settled")).lower() == "true" for r in runs)
        wall_run = mean_ci([_num(r.get("wall_time_s")) for r in runs])[0] if runs else math.nan
        md.append(f"| {n} | {base * 1e3:.1f} | " + " | ".join(cells) + f" | {hd} | {_fmt(100 * kept, '.0f')} % | "
                  f"{settled} of {len(runs)} | {_fmt(wall_run, '.0f')} |")
    md += [""]
    partial = [n for n in sizes if top is not None and n > top and any((m, n) in g for m in mus)]
    if n_conv is None:
        md += ["**Converged size: undecided** (no pile size is measured at every mu_r yet)."]
    else:
        md += [f"**Converged size: N = {n_conv}**, the smallest pile whose mean angle lies within "
               f"{TOLERANCE_DEG:g}° of the {top}-sphere pile's for every mu_r (on the means, as the criterion "
               "asks; the ± columns say how well the seeds pin each difference down)."
               + (f" The reference is the largest pile measured at every mu_r; "
                  f"{', '.join(str(n) for n in partial)} is measured at some mu_r only, shown but not used."
                  if partial else "")]
    if len(done) < len(rows):
        md += ["", f"{len(rows) - len(done)} of {len(rows)} runs are not done: the command without --report-only "
               "runs them (each finished run is kept)."]
    md += ["", "![angle against N](pile-size.png)", ""]
    return "\n".join(md) + "\n"


def plot_pile_size(path, rows):
    """Mean ± 95 % half-width of the angle against N (log axis), one curve per mu_r."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.output import atomic_path

    g = groups(rows)
    mus = sorted({m for m, _ in g}, key=_num)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for m in mus:
        ns = sorted(n for mm, n in g if mm == m)
        stats = [mean_ci(g[(m, n)]) for n in ns]
        ax.errorbar(ns, [s[0] for s in stats], yerr=[0 if not math.isfinite(s[2]) else s[2] for s in stats],
                    marker="o", capsize=4, label=f"mu_r = {m}")
    ax.set_xscale("log")
    ax.set_xlabel("spheres poured N")
    ax.set_ylabel("angle of repose [deg] (mean ± 95 % CI)")
    ax.set_title("rough pile, r = 2 mm: angle against pile size")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def rate_check(chosen: list[float], half: list[float], n: int, mu: str, rate: float) -> str:
    """Markdown: does halving the pour rate move the angle?  The criterion: the difference of the means
    lies within the 95 % half-width of the chosen rate's mean (less than half the width of its interval);
    beside it the difference's own 95 % interval (Welch)."""
    mc, _, hc, kc = mean_ci(chosen)
    mh, _, hh, kh = mean_ci(half)
    d, dh = welch(half, chosen)
    ok = abs(d) < hc
    return "\n".join([
        "## Does the pour rate set the angle?", "",
        f"N = {n}, mu_r = {mu}: the preset's rate {rate:g}/s against half of it, same seeds.", "",
        "| pour rate [1/s] | angle [deg] | n |", "|---|---|---|",
        f"| {rate:g} (the preset's) | {mc:.2f} ± {hc:.2f} | {kc} |",
        f"| {rate / 2:g} | {mh:.2f} ± {hh:.2f} | {kh} |", "",
        f"Half the rate moves the mean by {d:+.2f} ± {dh:.2f}° (Welch, 95 %): "
        + (f"less than the chosen rate's half-width {hc:.2f}°, so the rate does not set the angle at this "
           "resolution." if ok else f"more than the chosen rate's half-width {hc:.2f}°: the pour rate matters, "
           "and the study's piles are poured at the same feed per area so that they compare with each other."),
        ""])


def more_seeds_check(pooled: dict, reference: dict, n_ref: int) -> str:
    """Markdown: the sizes measured with more seeds, each against the largest pile.  ``pooled`` {N: {mu_r
    text: angles of every run at N (the preset's seeds and the extra ones)}}, ``reference`` {mu_r text:
    the largest pile's angles}.  Per N and mu_r the difference of the means with its 95 % interval
    (Welch), whether the means lie within ``TOLERANCE_DEG`` (the preset's criterion) and whether the whole
    interval does (the firm version: the data then exclude a larger gap at 95 %)."""
    md = ["## The sizes with more seeds", "",
          f"Further seeds pooled with the preset's, against the {n_ref}-sphere piles.", "",
          f"| N | mu_r | angle (n) | N = {n_ref}: angle (n) | difference (Welch, 95 %) | means within "
          f"{TOLERANCE_DEG:g}° | interval within ±{TOLERANCE_DEG:g}° |", "|---|---|---|---|---|---|---|"]
    lines = []
    for n in sorted(pooled):
        verdicts = []
        for mu in sorted(pooled[n], key=_num):
            a, b = pooled[n][mu], reference.get(mu, [])
            ma, _, ha, ka = mean_ci(a)
            mb, _, hb, kb = mean_ci(b)
            d, dh = welch(a, b)
            means_ok = abs(d) <= TOLERANCE_DEG
            firm = math.isfinite(dh) and abs(d) + dh <= TOLERANCE_DEG
            verdicts.append((mu, d, dh, means_ok, firm))
            md.append(f"| {n} | {mu} | {ma:.2f} ± {_fmt(ha, '.2f')} ({ka}) | {mb:.2f} ± {_fmt(hb, '.2f')} ({kb}) | "
                      f"{d:+.2f} ± {_fmt(dh, '.2f')} | {'yes' if means_ok else 'no'} | {'yes' if firm else 'no'} |")
        bad = [v for v in verdicts if not v[3]]
        loose = [v for v in verdicts if v[3] and not v[4]]
        if bad:
            lines.append(f"N = {n} is **not** within {TOLERANCE_DEG:g}° of the {n_ref}-sphere pile at mu_r = "
                         + ", ".join(f"{mu} ({d:+.2f} ± {dh:.2f}°)" for mu, d, dh, _, _ in bad) + ".")
        elif loose:
            lines.append(f"N = {n} is within {TOLERANCE_DEG:g}° on the means at every mu_r, but at mu_r = "
                         + ", ".join(f"{mu} ({d:+.2f} ± {dh:.2f}°)" for mu, d, dh, _, _ in loose)
                         + f" the interval reaches past {TOLERANCE_DEG:g}°: the data do not exclude a larger gap there.")
        else:
            lines.append(f"N = {n} is within {TOLERANCE_DEG:g}° of the {n_ref}-sphere pile at every mu_r, with the "
                         "whole 95 % interval.")
    return "\n".join(md + [""] + lines) + "\n"
