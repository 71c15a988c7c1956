"""A sweep's results: sweep.csv (one row per run), points.csv (each point's seeds averaged, with 95 %
intervals), the plots of a quantity against each swept key, the preset's report, and the calibration
by interpolation (``--calibrate QTY=TARGET --over KEY``)."""

from __future__ import annotations

import math
from pathlib import Path

from ..runs.rundir import read_summary
from ..measure.stats import to_float as _num
from .sweep_design import PRESETS, SCENE_AGGREGATES, SCENE_RESULTS, swept_keys


def write_table(out: Path, state: dict, mod) -> list[dict]:
    """DIR/sweep.csv: one row per point."""
    from ..io.output import write_text

    keys = swept_keys(state) + (["seed"] if state.get("seeds", 1) > 1 else [])
    results = SCENE_RESULTS.get(state["scene"], ([], None))[0]
    rows = []
    for p in state["points"]:
        s = read_summary(out / "points" / p["id"]) if p["status"] == "done" else {}
        row = {"id": p["id"], **{k: p["values"][k] for k in keys}, "status": p["status"],
               "wall_time_s": s.get("wall_time_s", p.get("wall_time_s"))}
        for r in results:
            row[r] = s.get(r)
        row["resumed"] = len(s.get("resumed") or []) if s else None  # times the run went on from a checkpoint
        row["error"] = p.get("error") or ""
        rows.append(row)
    cols = list(rows[0]) if rows else ["id"]
    write_text(out / "sweep.csv", "\n".join([",".join(cols)] + [",".join(_cell(r[c]) for c in cols) for r in rows])
               + "\n")
    return rows


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)  # the shortest text that reads back as the same float
    text = str(v)
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\n') else text


def write_points(out: Path, state: dict, rows: list[dict]) -> list[dict]:
    """DIR/points.csv: one row per point of the grid (its seeds together): the swept keys, ``n`` (the
    seeds done), and for each averaged quantity its mean, sample standard deviation and 95 % confidence
    half-width (Student t: ``rollsim.measure.stats.mean_ci``; nan with fewer than two seeds)."""
    from ..io.output import write_text
    from ..measure.stats import mean_ci

    keys = swept_keys(state)
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    points = []
    for g, members in groups.items():
        done = [r for r in members if r["status"] == "done"]
        row = dict(zip(keys, g)) | {"n": len(done), "seeds": ";".join(str(r.get("seed", "")) for r in done)}
        for key, prefix in SCENE_AGGREGATES.get(state["scene"], []):
            m, sd, hw, _ = mean_ci([_num(r.get(key)) for r in done])
            row |= {f"{prefix}_mean": m, f"{prefix}_std": sd, f"{prefix}_ci95": hw}
        row["status"] = "done" if done and len(done) == len(members) else ("partial" if done else "failed")
        points.append(row)
    cols = list(points[0]) if points else keys
    write_text(out / "points.csv", "\n".join([",".join(cols)] + [",".join(_cell(r[c]) for c in cols)
                                                                   for r in points]) + "\n")
    return points



def write_plots(out: Path, state: dict, rows: list[dict]) -> list[Path]:
    """<quantity>_vs_<key>.png for each swept key: one curve per value of the next swept key.  With seeds,
    ``rows`` are the points (``write_points``): the means with their 95 % confidence bars; else the runs,
    with the scene's own scatter as the bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.output import atomic_path

    spec = SCENE_RESULTS.get(state["scene"])
    if spec is None:
        return []
    qty, err, short = spec[1]
    label = qty + (f" (error bars: {err})" if err else "")
    if state.get("seeds", 1) > 1:
        prefix = dict(SCENE_AGGREGATES[state["scene"]])[qty]
        qty, err = f"{prefix}_mean", f"{prefix}_ci95"
        label = f"{spec[1][0]}: mean of {state['seeds']} seeds, 95 % confidence bars"
    keys = swept_keys(state)
    done = [r for r in rows if r["status"] in ("done", "partial") and math.isfinite(_num(r.get(qty)))]
    paths = []
    for key in list(state["grid"]) + list(state["zip"])[:1]:  # zipped keys move together: plot the first
        other = next((k for k in keys if k != key and not (k in state["zip"] and key in state["zip"])), None)
        fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=110)
        groups = sorted({r[other] for r in done}, key=_num) if other else [None]
        for g in groups:
            sel = sorted([r for r in done if other is None or r[other] == g], key=lambda r: _num(r[key]))
            if not sel:
                continue
            xs = [_num(r[key]) for r in sel]
            ys = [_num(r[qty]) for r in sel]
            es = [(_num(r.get(err)) if math.isfinite(_num(r.get(err))) else 0.0) if err else 0.0 for r in sel]
            ax.errorbar(xs, ys, yerr=es if err else None, marker="o", capsize=3,
                        label=f"{other} = {g}" if other else None)
        ax.set_xlabel(key)
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
        if other and groups:
            ax.legend(fontsize=8)
        ax.set_title(f"{state['scene']} sweep: {len(done)} of {len(rows)} points done", fontsize=10)
        fig.tight_layout()
        path = out / f"{short}_vs_{key}.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
        plt.close(fig)
        paths.append(path)
    return paths


def write_preset_report(out: Path, preset: str, rows, state):
    """The preset's report.md and figure (``report``: "module:function" of ``rollsim.studies``)."""
    import importlib

    from ..io.output import write_text

    pr = PRESETS[preset]
    if pr.get("report"):
        mod, fn = pr["report"].split(":")
        write_text(out / "report.md", getattr(importlib.import_module(f"{__package__}.{mod}"), fn)(
            rows, state, state.get("wall_time_total_s", 0.0)))
    if pr.get("figure"):
        mod, fn, name = pr["figure"]
        getattr(importlib.import_module(f"{__package__}.{mod}"), fn)(out / name, rows)


def crossing(xs, ys, target):
    """First x where the piecewise-linear y(x) reaches target (None if it does not)."""
    for k in range(len(xs) - 1):
        y0, y1 = ys[k] - target, ys[k + 1] - target
        if y0 == 0:
            return xs[k]
        if y0 * y1 < 0:
            return xs[k] + (xs[k + 1] - xs[k]) * y0 / (y0 - y1)
    if len(ys) and ys[-1] == target:
        return xs[-1]
    return None


def calibrate_over(rows, qty, target, over, defn, err=None) -> dict:
    """Interpolate qty(over) to the target, per combination of the other swept keys; the interval is
    where qty -+ scatter reaches the target."""
    others = [k for k in swept_keys(defn) if k != over and not (k in defn["zip"] and over in defn["zip"])]
    done = [r for r in rows if r["status"] == "done" and math.isfinite(_num(r.get(qty)))]
    groups = {}
    for r in done:
        groups.setdefault(tuple(r[k] for k in others), []).append(r)
    out = []
    for g, sel in sorted(groups.items()):
        sel = sorted(sel, key=lambda r: _num(r[over]))
        xs = [_num(r[over]) for r in sel]
        ys = [_num(r[qty]) for r in sel]
        es = [(_num(r.get(err)) if err and math.isfinite(_num(r.get(err))) else 0.0) for r in sel]
        best = crossing(xs, ys, target)
        lo = crossing(xs, [y + e for y, e in zip(ys, es)], target)
        hi = crossing(xs, [y - e for y, e in zip(ys, es)], target)
        out.append({**dict(zip(others, g)), over: best, "interval": [lo, hi],
                    "reached": best is not None, "swept_range": [min(xs), max(xs)] if xs else None,
                    "values": list(zip(xs, ys, es))})
    return {"quantity": qty, "target": target, "over": over, "results": out}
