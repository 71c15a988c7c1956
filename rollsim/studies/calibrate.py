"""``rollsim calibrate``: the value of one scene parameter (e.g. rolling.mu_r) that reproduces a measured
quantity (e.g. the angle of repose T +- U of a laboratory), with a 95 % interval that holds it on any
monotone response, by a sequential design.

    rollsim calibrate poured-pile --case rough --target angle_of_repose_deg=26.5+-0.5 \\
        --over rolling.mu_r=0.05,0.4 --tolerance 0.02 --budget 40 --out DIR

The design (``rollsim/measure/calibration.py``, where the statistics and their argument are).  It starts from
``START_SEEDS`` seeds at the bracket's ends and middle (one run each for a scene without a seed: it is
deterministic; a seeded scene whose seeds give the same bits is found deterministic too).  Then, a batch
of about one run per worker at a time, each new level goes into the gap at an end of the interval (the
highest level called below the target to the lowest called above it), where the secant of the gap
predicts that end's threshold; a noisy scene runs each new level ``START_SEEDS`` times at once (more
once both ends are within the tolerance), a deterministic one once, with a third root-finder for the
estimate.  It stops on the tolerance (a bounded interval of half-width <= ``--tolerance``, with
``MIN_RUNS`` runs at least for a noisy scene), when the root-finders are within it, when the width left
is the laboratory's alone, or on ``--budget`` (runs, or wall time such as 10min; with neither option a
budget of ``DEFAULT_BUDGET_S``, said on the first line); the result says which, and what sets the width
(the laboratory's U, the run-to-run scatter or the levels' resolution).  Its coverage on synthetic
responses of six shapes: docs/bench/calibrate-coverage.md (``bench/calibrate_coverage.py``).

Each run is a run directory, DIR/runs/rNNN (seed = the first seed + NNN), run on Dask workers as a sweep's
points are (``sweep.run_point``).  DIR/calibration-state.json records every run before it starts, so a
calibration killed at any moment and started again with the same command reruns what was unfinished (a
run is deterministic: the same seed gives the same bits) and goes on to the same answer: the design is
a function of the runs done; with a budget in wall time the point where it stops depends on the machine's
speed.  The outputs: calibration.json (value, interval, runs, stopping reason, what sets the width) and
report.md with calibration.png (the runs, each level's mean, the target band and the calibrated
interval), written only once the calibration ends; nothing of them exists before.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..measure import calibration as cb
from ..errors import ConfigError, SimulationError
from ..runs.rundir import read_summary
from .calibrate_input import measure_label, route_sets, stopping

START_SEEDS = 2  # seeds at each of the bracket's ends and its middle before the sequential design
# the fewest runs the tolerance may stop a noisy calibration at: an interval that is narrow enough at once
# rests on a scatter of few degrees of freedom, and stopping on the first narrow one picks those whose
# scatter came out low
MIN_RUNS = 12
DEFAULT_BUDGET_S = 600.0  # with neither --tolerance nor --budget: 10 min of wall time
STATE = "calibration-state.json"


def define(scene: str, case, sets, target: tuple, over: tuple, tolerance: float | None, budget: str | None,
           max_runs: int = 200) -> dict:
    """The calibration's definition (what the state file records and a rerun must match); with neither a
    tolerance nor a budget, a budget of DEFAULT_BUDGET_S (``budget_default``)."""
    runs, seconds = stopping(tolerance, budget, DEFAULT_BUDGET_S)
    qty, value, u95 = target
    key, lo, hi = over
    return {"scene": scene, "case": case, "sets": list(sets), "quantity": qty, "target": value, "u95": u95,
            "key": key, "lo": lo, "hi": hi, "tolerance": tolerance, "budget_runs": runs or max_runs,
            "budget_s": seconds, "budget_default": tolerance is None and budget is None}


def deterministic(defn: dict) -> bool | None:
    """True for a scene without a seed (every run of a level is the same run); else None: the runs tell."""
    return True if defn.get("seed0") is None else None


def spent(defn: dict, runs: int, elapsed: float) -> str | None:
    """The budget's stopping reason, where it is spent."""
    if runs >= defn["budget_runs"]:
        return f"budget: {runs} runs"
    if defn["budget_s"] is not None and elapsed >= defn["budget_s"]:
        return f"budget: {elapsed:.0f} s of wall time (of {defn['budget_s']:.0f} s)"
    return None


def unreachable(defn: dict, bracket) -> str | None:
    """Where the target lies beyond what the bracket reaches once the start design has run (an end of it called
    on the far side of the target): the rule it breaks, else None."""
    lo, hi = defn["lo"], defn["hi"]
    if bracket.side(lo) in (1, 2) and bracket.mean(lo) != defn["target"] or bracket.side(hi) == -1:
        return (f"a value reachable over {defn['key']} in [{lo:g}, {hi:g}], where the runs give "
                f"{bracket.mean(lo):.4g} at {lo:g} and {bracket.mean(hi):.4g} at {hi:g} (widen --over, or check the "
                f"target)")
    return None


class RunBook:
    """A calibration's runs as DIR/calibration-state.json records them: ``launch`` enters new runs (id,
    level x, seed = the first seed + their index, no value yet) and writes the file before any of them
    starts; ``finish`` evaluates those without a value and writes it again.  Reopened, it holds what the
    killed invocation had entered, so the same command goes on with the same runs."""

    def __init__(self, defn: dict, out: Path, evaluate, elapsed0: float = 0.0):
        self.path = out / STATE
        self.state = json.loads(self.path.read_text()) if self.path.is_file() else {"runs": []}
        self.state["definition"] = defn  # a reopened calibration's stopping rules may be new (``prepare``)
        self.runs = self.state["runs"]
        self.seed0 = defn.get("seed0")
        self.evaluate = evaluate
        self.t0, self.elapsed0 = time.perf_counter(), elapsed0

    def elapsed(self) -> float:
        return self.elapsed0 + time.perf_counter() - self.t0

    def _write(self):
        from ..io.output import write_json

        write_json(self.path, self.state | {"elapsed_s": self.elapsed()})

    def launch(self, levels, convert=float):
        for v in levels:
            k = len(self.runs)
            self.runs.append({"id": f"r{k:03d}", "x": convert(v), "seed": None if self.seed0 is None else self.seed0 + k,
                              "y": None})
        self._write()

    def finish(self, convert=lambda y: y):
        todo = [r for r in self.runs if r["y"] is None]
        if todo:
            for r, y in zip(todo, self.evaluate(todo), strict=True):
                r["y"] = convert(y)
            self._write()


def batch(nxt: list, workers: int, room: int) -> list[float]:
    """The levels of the next batch: whole levels (each with its runs) while they fill ``workers`` or fewer
    (one level at least), within the ``room`` the budget leaves."""
    out = []
    for x, k in nxt:
        if out and len(out) + k > max(workers, 1):
            break
        out += [x] * k
    return out[:max(room, 0)]


def calibrate_runs(defn: dict, out: Path, evaluate, workers: int = 1, log=print, elapsed0: float = 0.0) -> dict:
    """The sequential design over ``evaluate(runs) -> values`` (runs: dicts with id, x, seed; values: the
    quantity of each, in order), recorded in DIR/calibration-state.json before each batch starts
    (``RunBook``).  Returns the result (calibration.json's content); raises ConfigError where the target is
    not reachable."""
    book = RunBook(defn, out, evaluate, elapsed0)
    runs, launch, finish, elapsed = book.runs, book.launch, book.finish, book.elapsed
    det = deterministic(defn)
    if defn.get("budget_default"):
        log(f"calibrate: no --tolerance or --budget: it stops after {defn['budget_s'] / 60:g} min of wall time")
    if not runs:
        launch(cb.start_levels(defn["lo"], defn["hi"], bool(det), START_SEEDS))
    finish()
    checked = False
    while True:
        xs = [r["x"] for r in runs]
        ys = [r["y"] for r in runs]
        cal, reason, nxt = cb.step(xs, ys, defn["target"], defn["u95"], defn["lo"], defn["hi"], defn["tolerance"],
                                   deterministic=det, min_runs=MIN_RUNS, k0=START_SEEDS)
        if not checked:
            why = unreachable(defn, cb.Bracket(xs, ys, defn["target"], defn["u95"], defn["lo"], defn["hi"], det))
            if why:
                raise ConfigError("--target", f"{defn['quantity']}={defn['target']:g}", why)
            checked = True
        reason = reason or spent(defn, len(runs), elapsed())
        log(f"calibrate: {len(runs)} runs: {defn['key']} = {cal.x:.4g}, 95 % interval {interval_text(cal)}"
            + (f"; stop: {reason}" if reason else ""))
        if reason:
            break
        launch(batch(nxt, workers, defn["budget_runs"] - len(runs)))
        finish()
    return result(defn, runs, cal, reason, elapsed())


def interval_text(cal) -> str:
    ends = [f"{cal.lo:.4g}" + ("" if cal.bounded_lo else " (the bracket's end)"),
            f"{cal.hi:.4g}" + ("" if cal.bounded_hi else " (the bracket's end)")]
    return f"[{ends[0]}, {ends[1]}] (+-{cal.half_width:.3g})"


def result(defn, runs, cal, reason, elapsed) -> dict:
    levels = {}
    for r in runs:
        levels[r["x"]] = levels.get(r["x"], 0) + 1
    return {
        "quantity": defn["quantity"], "target": defn["target"], "u95": defn["u95"], "key": defn["key"],
        "bracket": [defn["lo"], defn["hi"]], "value": cal.x, "interval": [cal.lo, cal.hi],
        "half_width": cal.half_width, "bounded": cal.bounded, "bounded_lo": cal.bounded_lo,
        "bounded_hi": cal.bounded_hi, "width_by": cal.width_by, "deterministic": cal.deterministic,
        "lab_floor": cal.lab_floor, "runs": len(runs), "levels": [[x, n] for x, n in sorted(levels.items())],
        "stopping": reason, "wall_time_s": elapsed,
        "scatter": {"sd": cal.scatter_sd, "dof": cal.scatter_dof},
        "each_run": [{k: r[k] for k in ("id", "x", "seed", "y")} for r in runs],
    }


def write_outputs(out: Path, defn: dict, res: dict) -> list[Path]:
    """calibration.json, runs.csv, calibration.png and report.md (the figure: the runs, each level's mean
    with the band inside which it is not called (T -+ c), the target band T +- U and the calibrated
    interval)."""
    from ..io.output import atomic_path, write_json, write_text
    from ..io.plots import _plt

    runs = res["each_run"]
    write_text(out / "runs.csv", "\n".join([f"id,{defn['key']},seed,{defn['quantity']}"] + [
        f"{r['id']},{r['x']!r},{'' if r['seed'] is None else r['seed']},{r['y']!r}" for r in runs]) + "\n")
    xs = [r["x"] for r in runs]
    ys = [r["y"] for r in runs]
    b = cb.Bracket(xs, ys, defn["target"], defn["u95"], defn["lo"], defn["hi"], deterministic(defn))
    sides = b.sides()
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(xs, ys, "o", ms=3, color="0.6", label=f"runs (n = {len(xs)})")
    colours = {-1: "C0", 1: "C3", 0: "0.2", 2: "C2"}
    names = {-1: "level below the target", 1: "level above the target", 0: "level not called", 2: "level on it"}
    seen = set()
    for x, side in sides.items():
        ax.plot([x], [b.mean(x)], "s", ms=6, color=colours[side], label=None if side in seen else names[side])
        seen.add(side)
    t, u = defn["target"], defn["u95"]
    ax.axhspan(t - u, t + u, color="C1", alpha=0.25, label=f"target {t:g} +- {u:g}")
    ax.axhline(t, color="C1", lw=1)
    ax.axvspan(*res["interval"], color="C2", alpha=0.2, label="calibrated 95 % interval")
    ax.axvline(res["value"], color="C2", lw=1)
    ax.set_xlabel(defn["key"])
    ax.set_ylabel(defn["quantity"])
    ax.legend(fontsize=7)
    fig.tight_layout()
    png = out / "calibration.png"
    with atomic_path(png) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    lo, hi = res["interval"]
    ends = ("" if res["bounded"] else " (an end is the bracket's: the runs did not call the level there; widen "
            "--over or run more)")
    sc = res["scatter"]
    scatter = "none (a deterministic scene)" if res["deterministic"] else \
        f"{sc['sd']:.3g} (standard deviation of the seeds at a level, {sc['dof']} degrees of freedom)"
    md = [f"# Calibration of {defn['key']} to {defn['quantity']} = {t:g} +- {u:g}", "",
          f"Scene `{defn['scene']}`" + (f", case `{defn['case']}`" if defn["case"] else "") +
          (", settings " + ", ".join(f"`{s}`" for s in defn["sets"]) if defn["sets"] else "") +
          f"; bracket {defn['key']} in [{defn['lo']:g}, {defn['hi']:g}].", "",
          f"**{defn['key']} = {res['value']:.4g}, 95 % interval [{lo:.4g}, {hi:.4g}] (+-{res['half_width']:.3g})"
          f"{ends}.** {res['runs']} runs; stopped on {res['stopping']}; {res['wall_time_s']:.0f} s of wall time.", "",
          f"The width is set by {res['width_by']}; the laboratory's U alone would allow +-{res['lab_floor']:.3g}. "
          f"Run-to-run scatter: {scatter}. The interval holds every level that the runs do not call below or "
          f"above the target (a one-sided test at 2.5 % each side, the laboratory's U in it), by monotonicity "
          f"alone: rollsim/measure/calibration.py.", "",
          "![calibration](calibration.png)", "", f"| level of {defn['key']} | runs | mean | called |", "|---|---|---|---|",
          *[f"| {x:g} | {len(b.levels[x])} | {b.mean(x):.4g} | {names[sides[x]].removeprefix('level ')} |"
            for x in sorted(b.levels)], ""]
    write_json(out / "calibration.json", res)
    write_text(out / "report.md", "\n".join(md))
    return [out / "calibration.json", out / "report.md", png, out / "runs.csv"]


def dask_evaluator(defn: dict, out: Path, workers: int | None, scheduler: str | None, checkpoint_every: str | None):
    """``evaluate(runs)`` for ``calibrate_runs`` (and ``calibrate_joint``): the runs as run directories
    DIR/runs/rNNN on Dask workers (started on first use; ``close()`` stops them), each with the key(s) at
    its level and its seed; the quantity (or the list of quantities) from each summary.  A joint
    calibration over two measurements (``defn['measures']``: the scene and case of each quantity) runs each
    design point in both, as DIR/runs/rNNN/SCENE-CASE, with the same key values and seed and each its share
    of the settings (``route_sets``).  A failed run stops the calibration (SimulationError naming it)."""
    from ..params import specs_of
    from ..runs.registry import get_scene
    from .sweep import _cluster, run_point

    box = {}
    measures = [tuple(m) for m in defn["measures"]] if "measures" in defn else None
    jobs = [(defn["scene"], defn["case"])] if measures is None else list(dict.fromkeys(measures))
    mods = [get_scene(s) for s, _ in jobs]
    routed = [defn["sets"]] if measures is None else route_sets(defn["sets"], mods)
    specs = [specs_of(m) for m in mods]
    # a calibration's runs need their summaries, not pictures or frames (the user's --set, after these, wins)
    fixed = [[kv for kv in ("output.render=false", "output.frame_interval=0") if kv.split("=")[0] in sp] + sets
             for sp, sets in zip(specs, routed)]
    seeded = ["seed" in sp for sp in specs]  # a deterministic scene (the ball on its plate) has no seed to set
    keys = defn["keys"] if "keys" in defn else [defn["key"]]
    quantities = defn["quantities"] if "quantities" in defn else [defn["quantity"]]
    sources = measures or [jobs[0]] * len(quantities)  # the test each quantity is read from

    def where(r, job):
        return out / "runs" / r["id"] if measures is None else out / "runs" / r["id"] / measure_label(*job)

    def evaluate(batch):
        if "client" not in box:
            box["client"], box["cluster"] = _cluster(workers, scheduler)
        client = box["client"]
        futures = []
        for r in batch:
            xs = r["x"] if "keys" in defn else [r["x"]]
            own = [f"{k}={v!r}" for k, v in zip(keys, xs)]
            seed = [f"seed={r['seed']}"] if r["seed"] is not None else []
            futures.append([client.submit(run_point, job[0], job[1], [*fixed[k], *own, *(seed if seeded[k] else [])],
                                          str(where(r, job)), checkpoint_every,
                                          key=f"rollsim-cal-{r['id']}-{k}-{time.time_ns()}", pure=False)
                            for k, job in enumerate(jobs)])
        values = []
        for r, futs in zip(batch, futures, strict=True):
            summaries = {}
            for job, fut in zip(jobs, futs, strict=True):
                res = fut.result()
                if res["status"] != "done":
                    raise SimulationError(f"calibration run {r['id']} ({', '.join(keys)} = {r['x']}) {res['status']}: "
                                          f"{res['error']} (its directory: {where(r, job)})")
                summaries[job] = read_summary(where(r, job))
            ys = [float(summaries[m][q]) for m, q in zip(sources, quantities)]
            values.append(ys if "quantities" in defn else ys[0])
        return values

    def close():
        import contextlib

        if "client" in box:
            with contextlib.suppress(Exception):
                box["client"].close(timeout=10)
            if box["cluster"] is not None:
                with contextlib.suppress(Exception):
                    box["cluster"].close(timeout=10)

    evaluate.close = close
    return evaluate


# what a calibration reopened may change: it goes on
STOPPING = ("tolerance", "budget_runs", "budget_s", "budget_default")


def _but_stopping(defn: dict) -> dict:
    return {k: v for k, v in defn.items() if k not in STOPPING}


def prepare(out: Path, defn: dict, overwrite: bool) -> float:
    """Create DIR for this calibration, or reopen it (the same definition: a calibration cut short; or one
    that differs only in its stopping rules, ``STOPPING``: one stopped on its budget or tolerance goes on
    from its runs to the new rules); returns the wall time its earlier invocations spent."""
    from ..io.output import prepare_out_dir

    state_path = out / STATE
    if state_path.is_file() and not overwrite:
        state = json.loads(state_path.read_text())
        from ..runs.registry import refuse_edited

        refuse_edited(state.get("definition") or {}, defn, out, "calibration")
        if _but_stopping(state.get("definition") or {}) != _but_stopping(defn):
            raise ConfigError("--out", str(out), "a new directory, or one holding this same calibration (it holds "
                              "another: another --out, or --overwrite)")
        return float(state.get("elapsed_s", 0.0))
    prepare_out_dir(out, overwrite)
    return 0.0


def run(defn: dict, out: Path, *, workers: int | None = None, scheduler: str | None = None, overwrite: bool = False,
        checkpoint_every: str | None = None, log=print, evaluate=None, design=None) -> dict:
    """Check every input, then calibrate (module docstring) and write the outputs; ``evaluate``: in place of
    the Dask runs (the synthetic-response tests); ``design``: (calibrate_runs, write_outputs) of another
    design (``calibrate_joint``'s, for two keys)."""
    import os

    from ..params import configure
    from ..runs.registry import get_scene

    if "measures" in defn:  # each measurement's scene and case with its share of the settings
        mods = [get_scene(s) for s, _ in defn["measures"]]
        own = route_sets(defn["sets"], mods)
        cfgs = [configure(m, c, None, o) for m, (_, c), o in zip(mods, defn["measures"], own)]
        base = next((c for c in cfgs if "seed" in c), cfgs[0])  # the seeds start from a seeded scene's
    else:
        base = configure(get_scene(defn["scene"]), defn["case"], None, defn["sets"])
    if "seed" in base:
        defn = defn | {"seed0": int(base["seed"])}
    elapsed0 = prepare(out, defn, overwrite)
    for stale in ("calibration.json", "report.md", "calibration.png", "runs.csv"):  # a new answer replaces them
        (out / stale).unlink(missing_ok=True)
    n_workers = workers or (None if scheduler else os.cpu_count() or 1)
    ev = evaluate or dask_evaluator(defn, out, workers, scheduler, checkpoint_every)
    runs_of, outputs_of = design or (calibrate_runs, write_outputs)
    try:
        res = runs_of(defn, out, ev, n_workers or 1, log, elapsed0)
    finally:
        if hasattr(ev, "close"):
            ev.close()
    outputs_of(out, defn, res)
    return res
