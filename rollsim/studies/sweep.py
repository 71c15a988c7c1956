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
interrupted point (config.toml, no summary) resumes from its newest checkpoint (one written before a
setting of its scene existed starts again), a failed point runs again.  A failed point (bad value, blow-up) is recorded with its error and the sweep goes on, except
on a full disk, where every other point would fail the same way: the sweep stops as on Ctrl-C and exits 4
in one line (each unfinished point keeps its last checkpoint; the same command, once space is freed,
continues and gives the bits of an uninterrupted sweep).  Ctrl-C
cancels the queued tasks, kills the local worker processes (their running points keep their last
checkpoint), closes the cluster, writes the tables and exits 130; rerun to continue.  (With
``--scheduler`` the remote workers finish the points they are running; the queued ones are cancelled.)

Results: ``DIR/sweep.csv`` (one row per point: id, every swept key, status, wall time, the scene's
key numbers, how many times the run was resumed from a checkpoint, error), ``DIR/<quantity>_vs_<key>.png`` per swept key (one curve per value of the next
swept key, error bars from the scene's scatter column), ``--calibrate QTY=TARGET --over KEY`` writes
``DIR/calibration.json`` (KEY where QTY reaches TARGET, by linear interpolation, with the interval
from QTY +- its scatter), and a preset may write ``DIR/report.md``.

This module runs a sweep (execution: the points on Dask, resumable); which points a sweep has is in
``sweep_design.py``, its tables, plots and calibration in ``sweep_results.py``.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import time
from pathlib import Path

from ..errors import ConfigError, OutputError, is_disk_full
from ..runs.rundir import read_summary
from .sweep_design import (PRESETS, SCENE_AGGREGATES, SCENE_RESULTS, base_seed, check_points, make_points,
                           parse_calibrate, point_sets, swept_keys, sweep_command)
from .sweep_results import calibrate_over, write_plots, write_points, write_preset_report, write_table

# ---- one point, on a worker ---------------------------------------------------------------------

def predates(d: Path, scene: str) -> bool:
    """Whether an unfinished point's config.toml lacks settings its scene has now (it was written before
    they existed, e.g. a failed point of a sweep resumed after an update): such a point cannot resume."""
    from ..params import read_toml
    from ..runs.registry import get_scene
    from ..runs.rundir import missing_settings

    try:
        return bool(missing_settings(read_toml(str(d / "config.toml")), get_scene(scene)))
    except Exception:  # noqa: BLE001 - unreadable: resume says why
        return False


def run_point(scene: str, case: str | None, sets: list[str], out_dir: str, checkpoint_every: str | None) -> dict:
    """Run (or resume) one point into out_dir; never raises: returns status, error, wall time and, when the
    disk was full, where (``disk_full``)."""
    from ..runs.runner import resume, run_scene
    from ..errors import SimulationError
    from ..runs.registry import get_scene
    from ..io.lock import DirectoryBusy

    d = Path(out_dir)
    t0 = time.perf_counter()
    log = io.StringIO()
    # provenance: the equivalent single command
    command_line = ["rollsim", "run", scene, *(["--case", case] if case else []),
                        *[a for kv in sets for a in ("--set", kv)], "--out", str(d)]
    status, error, disk_full = "done", None, None  # disk_full: where the disk was full
    try:
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            if (d / "summary.json").is_file():
                return {"status": "done", "error": None, "wall_time_s": read_summary(d).get("wall_time_s"),
                        "reused": True}
            if (d / "config.toml").is_file() and not predates(d, scene):
                resume(d, [], checkpoint_every, command_line=command_line, progress=False)
            elif (d / "config.toml").is_file():  # unfinished, from before a setting existed: it starts again
                run_scene(get_scene(scene), case, None, sets, d, True, False, checkpoint_every,
                          command_line=command_line, used=False)
            else:  # new, or killed before its config.toml was written: the directory is this point's own
                run_scene(get_scene(scene), case, None, sets, d, d.exists(), False, checkpoint_every,
                          command_line=command_line, used=False)
    except DirectoryBusy as exc:  # another sweep (or run) is computing this point now: leave it to that one
        status, error = "busy", f"running elsewhere (PID {exc.pid or '?'})"
    except ConfigError as exc:
        status, error = "failed", f"bad input: {exc}"
    except SimulationError as exc:
        status, error = "failed", f"simulation stopped: {exc}"
    except OutputError as exc:
        status, error, disk_full = "failed", f"output error: {exc}", exc.disk_full
    except Exception as exc:  # noqa: BLE001 - a point's failure must not stop the sweep
        status, error = "failed", f"{type(exc).__name__}: {exc}"
        disk_full = f"{exc.strerror}: {exc.filename}" if is_disk_full(exc) else None
    if d.is_dir() and status != "busy":  # (a busy point's directory is the other process's)
        from ..io.output import write_text

        try:
            write_text(d / "run.log", log.getvalue())
        except OSError as exc:  # the log is not worth a point: a full disk is reported as such
            if not is_disk_full(exc):
                raise
            disk_full = disk_full or f"{exc.strerror}: {exc.filename}"
            if status == "done":  # its summary.json is written: done it is, the disk is full all the same
                error = None
    return {"status": status, "error": error, "wall_time_s": time.perf_counter() - t0, "reused": False,
            "disk_full": disk_full}


# ---- the sweep, on the client -------------------------------------------------------------------

def _save(out: Path, state: dict):
    """Write the sweep's state (sweep.json); on a full disk, where (a tuple), instead of raising."""
    from ..io.output import write_json

    try:
        write_json(out / "sweep.json", state)
    except OSError as exc:
        if not is_disk_full(exc):
            raise
        return "sweep.json", f"{exc.strerror}: {exc.filename}"
    return None


class _Stop(Exception):
    """The disk is full: stop the sweep as Ctrl-C does."""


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


def prepare(out: Path, defn: dict, overwrite: bool) -> dict:
    """Create DIR, or reopen the same sweep in it (its state); refuse a different one."""
    from ..io.output import prepare_out_dir, write_json

    state_path = out / "sweep.json"
    if state_path.is_file() and not overwrite:
        state = json.loads(state_path.read_text())
        from ..runs.registry import refuse_edited

        refuse_edited(state, defn, out, "sweep")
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
    from ..runs.registry import get_scene

    mod = get_scene(defn["scene"])
    if calibrate:
        qty, target = parse_calibrate(calibrate, defn, over)
    configure(mod, defn["case"], None, defn["sets"], used=False)  # valid before any point runs (used: check_points)
    if defn.get("seeds", 1) > 1 and any(k == "seed" for k in swept_keys(defn)):
        raise ConfigError("--seeds", defn["seeds"], "without seed among the --grid / --zip keys")
    cfgs = check_points(mod, defn)  # and every point, as its run will check it, before DIR is created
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
    cost = {p["id"]: float(mod.cost(c)) if hasattr(mod, "cost") else 1.0
            for p, c in zip(state["points"], cfgs, strict=True)}
    cheap_first = PRESETS.get(defn.get("preset") or "", {}).get("order") == "cheapest-first"
    todo.sort(key=lambda p: cost[p["id"]] if cheap_first else -cost[p["id"]])
    if report_only:
        log(f"sweep: {len(state['points'])} points, {reused} finished: tables and report of those, nothing run")
    else:
        log(f"sweep: {len(state['points'])} points ({reused} finished earlier, {len(todo)} to run)")
    interrupted = False
    disk_full = None  # (the point or file, what failed) once the disk is full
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
                sets = point_sets(defn, p["values"])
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
                if res.get("disk_full"):
                    disk_full = (p["id"], res["disk_full"])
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
                full = _save(out, state)
                disk_full = disk_full or full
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
                if disk_full:
                    raise _Stop
        except (KeyboardInterrupt, _Stop):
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
        full = _save(out, state)
        disk_full = disk_full or full
    if disk_full:
        done = sum(p["status"] == "done" for p in state["points"])
        raise OutputError(f"the disk is full ({disk_full[0]}: {disk_full[1]}); the sweep stopped with {done} of "
                          f"{len(state['points'])} points done, each unfinished one keeping its last checkpoint: "
                          f"free space and run '{sweep_command(out, defn)}' to continue", disk_full=disk_full[1])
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


def _eta(t0, finished, total):
    """Time left, from the cost finished so far (the points of this invocation, weighed by their cost)."""
    if finished <= 0:
        return "?"
    left = (time.perf_counter() - t0) / finished * (total - finished)
    return f"{left / 60:.1f} min"


