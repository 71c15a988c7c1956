"""Parameter sweeps on Dask: ``rollsim sweep SCENE --grid KEY=V1,V2 ... --out DIR``.

Points: the Cartesian product of the ``--grid`` lists, times the ``--zip`` lists taken together
(all of one length: paired values such as a radius and the particle count that keeps the pile
volume); with ``--seeds K``, each point K times (seeds S, S + 1, ...), and ``--seeds K`` alone is an
ensemble of K replicates of one configuration.  Each point is a normal ``rollsim run`` in
``DIR/points/<id>/`` (its own config.toml, checkpoints, outputs and summary.json), executed as one Dask
task on a worker process with one thread (the Warp CPU kernels are single-threaded): a ``distributed.LocalCluster`` with one worker per
core by default, or the cluster at ``--scheduler ADDRESS`` (its workers must see DIR: a shared file
system).

Resumable: rerunning the same command finds ``DIR/sweep.json`` (the sweep's definition and the state
of every point) and runs only what is not finished: a point with a summary.json is never rerun, an
interrupted point (config.toml, no summary) resumes from its newest checkpoint, a failed point runs
again.  A failed point (bad value, blow-up) is recorded with its error and the sweep goes on.  Ctrl-C
cancels the queued tasks, kills the local worker processes (their running points keep their last
checkpoint), closes the cluster, writes the tables and exits 130; rerun to continue.  (With
``--scheduler`` the remote workers finish the points they are running; the queued ones are cancelled.)

Results: ``DIR/sweep.csv`` (one row per point: id, every swept key, status, wall time, the scene's
key numbers, how many times the run was resumed from a checkpoint, error), ``DIR/<quantity>_vs_<key>.png`` per swept key (one curve per value of the next
swept key, error bars from the scene's scatter column), ``--calibrate QTY=TARGET --over KEY`` writes
``DIR/calibration.json`` (KEY where QTY reaches TARGET, by linear interpolation, with the interval
from QTY +- its scatter), and a preset may write ``DIR/report.md``.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import math
import os
import sys
import time
from pathlib import Path

from ..errors import ConfigError
from ..stats import to_float as _num

# scene -> (key numbers for sweep.csv, (quantity, scatter column, short name) for the plots)
SCENE_RESULTS = {
    "poured-pile": (["angle_of_repose_deg", "sector_std_deg", "height_diameter_angle_deg", "silhouette_angle_deg",
                     "pile_height", "pile_base_radius", "n_in_pile", "n_removed", "settled", "sim_time", "steps"],
                    ("angle_of_repose_deg", "sector_std_deg", "angle")),
    "ball-on-plate": (["final_velocity", "time_to_pure_rolling", "max_displacement", "final_displacement",
                       "stop_time", "steps"], ("max_displacement", None, "max_displacement")),
}
# scene -> (summary key, column prefix in points.csv) of the quantities averaged over a point's seeds
SCENE_AGGREGATES = {
    "poured-pile": [("angle_of_repose_deg", "angle"), ("pile_height", "pile_height"),
                    ("pile_base_radius", "pile_base_radius"), ("n_in_pile", "n_in_pile"),
                    ("height_diameter_angle_deg", "angle_2h_d"), ("silhouette_angle_deg", "angle_silhouette")],
    "ball-on-plate": [("max_displacement", "max_displacement"), ("final_velocity", "final_velocity")],
}

PILE_SIZES = (20000, 10000, 4000, 2000, 600)  # spheres poured, the pile-size preset

PAPER_RADII = (0.0015, 0.002, 0.003)  # the paper-pile-study's particle radii [m]
PAPER_N = 4000  # its spheres per pile: the converged size of docs/pile-size.md


def _froude(r: float, ref: float = 0.002, n: int = PAPER_N) -> dict:
    """The rough pour of ``n`` spheres of radius ``r``, Froude-similar to the pile-size preset's pour of
    ``n`` spheres of radius ``ref``: every length scales as r (base disc, cylinder, gap), every time as
    sqrt(r / g) (batch interval, settling hold and limit), speeds as sqrt(g r), the rate as 1 / time and the
    settling energy as m g d (r^4).  The only dimensionless numbers that change with r are then the ones
    that hold the physics of size: the stiffness k_n / (rho g d^2) and the damping time against the fall
    time."""
    q, s = r / ref, (n / 600) ** (1 / 3)  # s: pile-size's scaling of the 600-sphere rough pour to n
    t = math.sqrt(q)
    vals = {"particles.radius": r, "base.radius": 0.05 * s * q, "pour.radius": 0.015 * s * q,
            "pour.height": 0.02 * q, "pour.gap": 0.02 * q, "pour.rate": 2000 * s**2 / t, "pour.interval": 0.01 * t,
            "pour.speed": 0.3 * t, "settle.ke": 1e-10 * q**4, "settle.hold": 0.05 * t, "settle.max_time": 2.0 * t}
    return {k: f"{v:.4g}" for k, v in vals.items()}


PRESETS = {
    # the source paper's pile study: angle of repose vs rolling resistance and particle size, 4 seeds per
    # point, on the converged pile (4000 spheres: docs/pile-size.md finds its mean within 1 deg of the
    # 20 000-sphere pile's at mu_r = 0.1 and 0.4, with 10 seeds and the whole 95 % interval; 2000 reads
    # 1.1 deg low at mu_r = 0.4).  The same N for every radius, poured Froude-similar
    # (``_froude``): then the pile has the same shape in diameters, covers its base alike and is as far
    # from the size-converged regime at every radius, so only the physics that depends on size (gravity
    # against stiffness, the time scales of damping) can change its angle -- the paper's claim under test.
    # The same pile height in diameters would be the same N here; the same feed rate for every radius
    # (not Froude-similar) would make the pour rate, which moves the angle (docs/pile-size.md), a hidden
    # second variable of the size effect.
    "paper-pile-study": {
        "scene": "poured-pile", "case": "rough",
        "grid": {"rolling.mu_r": ["0", "0.1", "0.2", "0.3", "0.4"]},
        "zip": {k: [_froude(r)[k] for r in PAPER_RADII] for k in _froude(PAPER_RADII[0])},
        # dt = 2e-5 s: 0.29 of the stability limit at r = 1.5 mm, and the angle there moves by less than
        # the 1e-5 s ensemble's 95 % half-width (docs/pile-dt.md: bench/pile_dt.py); about x1.5 faster
        "sets": [f"pour.count={PAPER_N}", "time.dt=2e-5", "output.frame_interval=0", "output.render=false"],
        "seeds": 4,
        "report": "paper_study:paper_pile_report",
        "calibrate": None,
    },
    # pile-size convergence (docs/pile-size.md): the rough case's pour scaled with the pile.  With
    # s = (N / 600)^(1/3) the base disc and the insertion cylinder grow as s, so the pile covers its base as
    # the 600-sphere pile covers its own; the rate grows as s^2, so the cylinder feeds the same number of
    # particles per area per second (the same feed density; the drop height, pour.gap, is kept).  The
    # cheapest points first: a 20 000-sphere run takes most of an hour on one core, and a sweep cut short
    # then leaves the small sizes complete rather than a few large piles (studies/pile_size.py).
    "pile-size": {
        "scene": "poured-pile", "case": "rough",
        "grid": {"rolling.mu_r": ["0.1", "0.4"]},
        "zip": {"pour.count": [str(n) for n in PILE_SIZES],
                "base.radius": [f"{0.05 * (n / 600) ** (1 / 3):.4g}" for n in PILE_SIZES],
                "pour.radius": [f"{0.015 * (n / 600) ** (1 / 3):.4g}" for n in PILE_SIZES],
                "pour.rate": [f"{2000 * (n / 600) ** (2 / 3):.0f}" for n in PILE_SIZES]},
        "sets": ["output.frame_interval=0", "output.render=false"],
        "seeds": 3,
        "report": "pile_size:pile_size_report",
        "figure": ("pile_size", "plot_pile_size", "pile-size.png"),
        "order": "cheapest-first",
        "calibrate": None,
    },
}


def parse_lists(items: list[str], flag: str, specs: dict) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(flag, item, "KEY=V1,V2,... (comma-separated values)")
        k, text = item.split("=", 1)
        k = k.strip()
        if k not in specs:
            from ..params import unknown_key

            raise unknown_key(k, specs)
        if k in out:
            raise ConfigError(flag, k, "each key once")
        vals = [v.strip() for v in text.split(",")]
        if not vals or any(v == "" for v in vals):
            raise ConfigError(f"{flag} {k}", text, "one or more comma-separated values")
        out[k] = vals
    return out


def make_points(grid: dict, zipped: dict, seeds: int = 1, base_seed: int | None = None) -> list[dict]:
    """The Cartesian product of the grid lists times the zipped tuples: a list of {key: value text}; with
    ``seeds`` K > 1, each point K times, with ``seed`` = base_seed, base_seed + 1, ... (each an ordinary,
    resumable point: replicate realisations of the same configuration)."""
    if zipped:
        lens = {k: len(v) for k, v in zipped.items()}
        if len(set(lens.values())) != 1:
            raise ConfigError("--zip", lens, "lists of one length (their values are taken together)")
    keys = list(grid)
    combos = list(itertools.product(*[grid[k] for k in keys])) if keys else [()]
    ztuples = list(zip(*zipped.values())) if zipped else [()]
    points = []
    for combo in combos:
        for zt in ztuples:
            p = dict(zip(keys, combo)) | dict(zip(zipped, zt))
            if seeds > 1:
                points += [p | {"seed": str(base_seed + k)} for k in range(seeds)]
            else:
                points.append(p)
    return points


def swept_keys(defn: dict) -> list[str]:
    return list(defn["grid"]) + list(defn["zip"])


# ---- one point, on a worker ---------------------------------------------------------------------

def run_point(scene: str, case: str | None, sets: list[str], out_dir: str, checkpoint_every: str | None) -> dict:
    """Run (or resume) one point into out_dir; never raises: returns status, error, wall time."""
    from ..app.runner import resume, run_scene
    from ..errors import OutputError, SimulationError
    from ..app.registry import get_scene
    from ..io.lock import DirectoryBusy

    d = Path(out_dir)
    t0 = time.perf_counter()
    log = io.StringIO()
    # provenance: the equivalent single command
    command_line = ["rollsim", "run", scene, *(["--case", case] if case else []),
                        *[a for kv in sets for a in ("--set", kv)], "--out", str(d)]
    status, error = "done", None
    try:
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            if (d / "summary.json").is_file():
                return {"status": "done", "error": None, "wall_time_s": read_summary(d).get("wall_time_s"),
                        "reused": True}
            if (d / "config.toml").is_file():
                resume(d, [], checkpoint_every, command_line=command_line, progress=False)
            else:  # new, or killed before its config.toml was written: the directory is this point's own
                run_scene(get_scene(scene), case, None, sets, d, d.exists(), False, checkpoint_every,
                          command_line=command_line)
    except DirectoryBusy as exc:  # another sweep (or run) is computing this point now: leave it to that one
        status, error = "busy", f"running elsewhere (PID {exc.pid or '?'})"
    except ConfigError as exc:
        status, error = "failed", f"bad input: {exc}"
    except SimulationError as exc:
        status, error = "failed", f"simulation stopped: {exc}"
    except OutputError as exc:
        status, error = "failed", f"output error: {exc}"
    except Exception as exc:  # noqa: BLE001 - a point's failure must not stop the sweep
        status, error = "failed", f"{type(exc).__name__}: {exc}"
    if d.is_dir() and status != "busy":  # (a busy point's directory is the other process's)
        from ..io.output import write_text

        write_text(d / "run.log", log.getvalue())
    return {"status": status, "error": error, "wall_time_s": time.perf_counter() - t0, "reused": False}


def read_summary(d: Path) -> dict:
    """A run directory's summary.json, {} when it is missing or unreadable."""
    try:
        s = json.loads((d / "summary.json").read_text())
    except (OSError, ValueError):
        return {}
    return s if isinstance(s, dict) else {}


# ---- the sweep, on the client -------------------------------------------------------------------

def _cluster(workers: int | None, scheduler: str | None):
    from distributed import Client, LocalCluster

    import logging

    # Dask's own log lines (connections closing when a sweep ends or is interrupted) are not the user's
    # business; errors of a point are reported by the sweep itself
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    if scheduler:
        return Client(scheduler, timeout="20s"), None
    n = workers or os.cpu_count() or 1
    # no dashboard; the scheduler's HTTP server (health routes) still starts, on a free port rather than
    # 8787, so that a second sweep on the machine does not warn that the port is taken
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, silence_logs=50)
    return Client(cluster), cluster


def define(scene: str, case, grid, zipped, sets, preset=None, seeds: int = 1) -> dict:
    """A sweep's definition (stored in DIR/sweep.json; a rerun must give the same one)."""
    defn = {"scene": scene, "case": case, "grid": grid, "zip": zipped, "sets": list(sets), "preset": preset}
    if seeds > 1:
        defn["seeds"] = seeds
    return defn


def base_seed(defn: dict) -> int:
    """The first seed of the replicates: the common --set seed=S, else the scene's (case's) default."""
    from ..app.registry import get_scene
    from ..params import configure

    return int(configure(get_scene(defn["scene"]), defn["case"], None, defn["sets"])["seed"])


def prepare(out: Path, defn: dict, overwrite: bool) -> dict:
    """Create DIR, or reopen the same sweep in it (its state); refuse a different one."""
    from ..io.output import prepare_out_dir, write_json

    state_path = out / "sweep.json"
    if state_path.is_file() and not overwrite:
        state = json.loads(state_path.read_text())
        if {k: state.get(k) for k in defn} != defn:
            raise ConfigError("--out", str(out), "a new directory, or one holding this same sweep (it holds a "
                              "different one: another --out, or --overwrite)")
        return state
    prepare_out_dir(out, overwrite)
    points = make_points(defn["grid"], defn["zip"], defn.get("seeds", 1),
                         base_seed(defn) if defn.get("seeds", 1) > 1 else None)
    state = defn | {"points": [{"id": f"p{k:03d}", "values": p, "status": "pending", "error": None,
                                "wall_time_s": None} for k, p in enumerate(points)]}
    write_json(state_path, state)
    return state


def run(defn: dict, out: Path, *, workers=None, scheduler=None, overwrite=False, checkpoint_every=None,
        calibrate=None, over=None, log=print, progress=True, report_only=False) -> dict:
    from distributed import as_completed

    from ..io.output import write_json
    from ..params import configure
    from ..app.registry import get_scene

    mod = get_scene(defn["scene"])
    if calibrate:
        qty, target = _parse_calibrate(calibrate, defn, over)
    configure(mod, defn["case"], None, defn["sets"])  # the common settings must be valid before any point runs
    make_points(defn["grid"], defn["zip"])  # (and the lists must combine) before DIR is created
    if defn.get("seeds", 1) > 1 and any(k == "seed" for k in swept_keys(defn)):
        raise ConfigError("--seeds", defn["seeds"], "without seed among the --grid / --zip keys")
    state = prepare(out, defn, overwrite)
    if "wall_time_open_s" in state and not report_only:
        # an invocation that was killed: its time up to its last finished point (all that it could record)
        state["wall_time_total_s"] = state.get("wall_time_total_s", 0.0) + state.pop("wall_time_open_s")
        state["stopped_invocations"] = state.get("stopped_invocations", 0) + 1
    (out / "points").mkdir(exist_ok=True)
    todo = []
    for p in state["points"]:
        if (out / "points" / p["id"] / "summary.json").is_file():
            p["status"] = "done"
        else:
            todo.append(p)
    reused = len(state["points"]) - len(todo)
    # the costliest points first (where the scene estimates a point's cost), so that the cheap ones fill
    # the workers at the end, unless the preset asks for the cheapest first; the ETA weighs the points
    # by the same estimate
    cost = {p["id"]: _point_cost(mod, defn, p) for p in state["points"]}
    cheap_first = PRESETS.get(defn.get("preset") or "", {}).get("order") == "cheapest-first"
    todo.sort(key=lambda p: cost[p["id"]] if cheap_first else -cost[p["id"]])
    if report_only:
        log(f"sweep: {len(state['points'])} points, {reused} finished: tables and report of those, nothing run")
    else:
        log(f"sweep: {len(state['points'])} points ({reused} finished earlier, {len(todo)} to run)")
    interrupted = False
    t_start = time.perf_counter()
    if todo and not report_only:
        client, cluster = _cluster(workers, scheduler)
        nworkers = len(client.scheduler_info().get("workers", {})) or (workers or 1)
        # the local worker processes, to stop their running points at once on Ctrl-C (a point's files are
        # written atomically and its checkpoint survives a kill: the rerun resumes it)
        pids = list(client.run(os.getpid).values()) if cluster is not None else []
        futures = {}
        bar = None
        try:
            for p in todo:
                sets = [*defn["sets"], *[f"{k}={v}" for k, v in p["values"].items()]]
                fut = client.submit(run_point, defn["scene"], defn["case"], sets, str(out / "points" / p["id"]),
                                    checkpoint_every, key=f"rollsim-{out.name}-{p['id']}-{time.time_ns()}",
                                    pure=False)
                futures[fut] = p
                p["status"] = "queued"
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=len(todo), unit="point", leave=True, file=sys.stderr, mininterval=0.5,
                           disable=not sys.stderr.isatty())
            done = failed = busy = 0
            cost_todo, cost_finished = sum(cost[p["id"]] for p in todo), 0.0
            for fut in as_completed(list(futures)):
                p = futures[fut]
                res = fut.result()
                p.update(status=res["status"], error=res["error"], wall_time_s=res["wall_time_s"])
                done += res["status"] == "done"
                failed += res["status"] == "failed"
                busy += res["status"] == "busy"  # another process is computing it: not this sweep's time
                if res["status"] == "busy":
                    cost_todo -= cost[p["id"]]
                else:
                    cost_finished += cost[p["id"]]
                running = min(nworkers, len(todo) - done - failed - busy)
                state["wall_time_open_s"] = time.perf_counter() - t_start  # kept if this invocation is killed
                write_json(out / "sweep.json", state)
                msg = (f"{p['id']} {res['status']}" + (f" ({res['error']})" if res["error"] else "") +
                       f" [{done} done, {running} running, {failed} failed, " +
                       (f"{busy} running elsewhere, " if busy else "") +
                       f"{len(todo) - done - failed - busy - running} queued; "
                       f"ETA {_eta(t_start, cost_finished, cost_todo)}]")
                if bar is not None and not bar.disable:
                    bar.set_postfix_str(f"done {done} running {running} failed {failed}")
                    bar.update(1)
                else:
                    log(msg)
        except KeyboardInterrupt:
            interrupted = True
            for fut, p in futures.items():
                if p["status"] == "queued":
                    p["status"] = "interrupted"
                    fut.cancel()
            import signal

            for pid in pids:
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
        finally:
            if bar is not None:
                bar.close()
            with contextlib.suppress(Exception):
                client.close(timeout=10)
            if cluster is not None:
                with contextlib.suppress(Exception):
                    cluster.close(timeout=10)
    wall = time.perf_counter() - t_start
    for p in state["points"]:  # a point another sweep finished meanwhile (recorded busy here) is done
        if p["status"] != "done" and (out / "points" / p["id"] / "summary.json").is_file():
            p.update(status="done", error=None, wall_time_s=read_summary(out / "points" / p["id"]).get("wall_time_s"))
    if not report_only:
        state.pop("wall_time_open_s", None)
        state["wall_time_s"] = wall  # this invocation
        state["wall_time_total_s"] = state.get("wall_time_total_s", 0.0) + wall  # every invocation of this sweep
        write_json(out / "sweep.json", state)
    rows = write_table(out, state, mod)
    points = write_points(out, state, rows)
    plots = write_plots(out, state, points if state.get("seeds", 1) > 1 else rows)
    result = {"rows": rows, "points": points, "plots": plots, "wall_time_s": wall, "interrupted": interrupted,
              "reused": reused}
    if calibrate and not interrupted:
        if state.get("seeds", 1) > 1:  # on the means, the interval from their 95 % half-widths
            prefix = dict(SCENE_AGGREGATES[defn["scene"]])[qty] if qty in dict(SCENE_AGGREGATES[defn["scene"]]) \
                else None
            if prefix is None:
                raise ConfigError("--calibrate", qty, "a quantity averaged over the seeds: " + ", ".join(
                    k for k, _ in SCENE_AGGREGATES[defn["scene"]]))
            mean_rows = [r | {qty: r[f"{prefix}_mean"], "_ci": r[f"{prefix}_ci95"]} for r in points]
            result["calibration"] = calibrate_over(mean_rows, qty, target, over, defn, "_ci")
            result["calibration"]["interval_from"] = "mean +- 95 % half-width over the seeds"
        else:
            result["calibration"] = calibrate_over(rows, qty, target, over, defn, SCENE_RESULTS[defn["scene"]][1][1])
            result["calibration"]["interval_from"] = "value +- the run's own scatter"
        write_json(out / "calibration.json", result["calibration"])
    if defn.get("preset") and not interrupted:
        write_preset_report(out, defn["preset"], rows, state)
    return result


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


def _point_cost(mod, defn: dict, p: dict) -> float:
    """The scene's estimate of a point's cost (``cost(cfg)``, any unit), 1 where it gives none."""
    if not hasattr(mod, "cost"):
        return 1.0
    from ..params import configure

    try:
        cfg = configure(mod, defn["case"], None, [*defn["sets"], *[f"{k}={v}" for k, v in p["values"].items()]])
    except ConfigError:
        return 1.0  # a point with a bad value: it fails when it runs, and is recorded so
    return float(mod.cost(cfg))


def _eta(t0, finished, total):
    """Time left, from the cost finished so far (the points of this invocation, weighed by their cost)."""
    if finished <= 0:
        return "?"
    left = (time.perf_counter() - t0) / finished * (total - finished)
    return f"{left / 60:.1f} min"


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
    half-width (Student t: ``rollsim.stats.mean_ci``; nan with fewer than two seeds)."""
    from ..io.output import write_text
    from ..stats import mean_ci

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


def _parse_calibrate(text: str, defn: dict, over: str | None):
    if "=" not in text:
        raise ConfigError("--calibrate", text, "QUANTITY=TARGET, e.g. angle_of_repose_deg=32")
    qty, t = text.split("=", 1)
    try:
        target = float(t)
    except ValueError:
        raise ConfigError("--calibrate", text, "a numeric target after '='") from None
    if not math.isfinite(target):
        raise ConfigError("--calibrate", text, "a finite target")
    results = SCENE_RESULTS[defn["scene"]][0]
    if qty not in results:
        raise ConfigError("--calibrate", qty, "one of " + ", ".join(results))
    if over is None or over not in swept_keys(defn):
        raise ConfigError("--over", over, "one of the swept keys: " + ", ".join(swept_keys(defn)))
    return qty, target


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
