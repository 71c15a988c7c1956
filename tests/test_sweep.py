"""rollsim sweep on Dask: a 2 x 2 sweep of a few-second pile on a local cluster of 2 workers (CSV, plots,
Ctrl-C then rerun: no finished point reruns, the interrupted one resumes), a failed point recorded
without stopping the sweep, a scheduler and two workers started as separate processes on loopback, the
calibration and the paper-study report on known numbers, bad sweep input."""

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rollsim.app.cli import main
from rollsim.studies.paper_study import paper_pile_report
from rollsim.studies.sweep_results import calibrate_over, crossing
from runs import dask_cluster

TINY = ["--set", "pour.count=60", "--set", "base.radius=0.015", "--set", "settle.max_time=0.15",
        "--set", "output.frame_interval=0", "--set", "output.render=false"]
GRID = ["--grid", "rolling.mu_r=0,0.3", "--grid", "particles.radius=0.002,0.0025"]


def _rows(d: Path):
    with open(d / "sweep.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_two_by_two_sweep_on_two_local_workers_resumes_after_ctrl_c(tmp_path):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "rollsim", "sweep", "poured-pile", *GRID, *TINY, "--workers", "2",
           "--checkpoint-every", "200steps", "--out", str(out)]
    cmd = [c if c != "settle.max_time=0.15" else "settle.max_time=0.6" for c in cmd]  # points of a few seconds
    cmd[-2:-2] = ["--set", "settle.ke=1e-30"]  # each settles the whole 0.6 s: none ends between check and Ctrl-C
    # SIGINT as a terminal delivers it, even when this test itself runs as a background job (a shell
    # starts those with SIGINT ignored, and an ignored SIGINT is inherited: Ctrl-C would never arrive)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()

    def midway(before: int | None = None):
        """Points with a checkpoint but no summary yet; with ``before``, only those whose newest checkpoint is
        at an earlier step: far enough from their end (63 000 steps: 0.63 s at 1e-5 s) that no machine load
        lets them finish before the signal arrives (a state, not a time, decides when to send it)."""
        found = []
        for d in out.glob("points/p*"):
            steps = [int(p.stem.split("-")[1]) for p in d.glob("checkpoints/ckpt-*.npz")]
            if steps and not (d / "summary.json").exists() and (before is None or max(steps) < before):
                found.append(d)
        return found

    while time.time() - t0 < 600:  # Ctrl-C once a point has finished and another is early in its run
        if list(out.glob("points/*/summary.json")) and midway(before=20_000) or proc.poll() is not None:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    so, se = proc.communicate(timeout=120)
    assert proc.returncode == 130, so + se
    assert "interrupted" in se and "Traceback" not in se
    finished = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("points/*/summary.json")}
    assert 1 <= len(finished) < 4
    partial = [d.name for d in midway()]
    assert partial
    # rerun the same command: only the unfinished points run
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert f"({len(finished)} finished earlier, {4 - len(finished)} to run)" in p.stdout
    for name, mtime in finished.items():
        assert (out / "points" / name / "summary.json").stat().st_mtime_ns == mtime  # never rerun
    rows = _rows(out)
    assert len(rows) == 4 and {r["status"] for r in rows} == {"done"}
    assert {(r["rolling.mu_r"], r["particles.radius"]) for r in rows} == {
        ("0", "0.002"), ("0", "0.0025"), ("0.3", "0.002"), ("0.3", "0.0025")}
    for r in rows:
        assert float(r["wall_time_s"]) > 0 and r["angle_of_repose_deg"] != "" and int(r["n_in_pile"]) > 0
        s = json.loads((out / "points" / r["id"] / "summary.json").read_text())
        assert s["config"]["rolling.mu_r"] == float(r["rolling.mu_r"])
        assert s["provenance"]["command_line"][:3] == ["rollsim", "run", "poured-pile"]
    for name in ("angle_vs_rolling.mu_r.png", "angle_vs_particles.radius.png"):
        assert (out / name).stat().st_size > 10_000
    # a point interrupted mid-run resumed from its checkpoint (or restarted when it had none)
    for name in partial:
        assert "resuming poured-pile from ckpt-" in (out / "points" / name / "run.log").read_text()


@pytest.mark.slow
def test_a_failed_point_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    """A point whose values pass every input rule but whose run is refused when its model is built (a dt
    above the stability limit of its particles) is recorded failed; the other point completes."""
    out = tmp_path / "s"
    rc = main(["sweep", "poured-pile", "--grid", "time.dt=1e-5,1e-3", *TINY, "--workers", "1", "--out", str(out)])
    assert rc == 1
    rows = _rows(out)
    by = {r["time.dt"]: r for r in rows}
    assert by["1e-5"]["status"] == "done" and float(by["1e-5"]["angle_of_repose_deg"]) == float(
        json.loads((out / "points" / by["1e-5"]["id"] / "summary.json").read_text())["angle_of_repose_deg"])
    assert by["1e-3"]["status"] == "failed" and "time.dt" in by["1e-3"]["error"] and "stability limit" in \
        by["1e-3"]["error"]
    assert "failed: bad input: time.dt" in capsys.readouterr().out
    # the same command again: the finished point is not rerun, the failed one is tried again
    mtime = (out / "points" / by["1e-5"]["id"] / "summary.json").stat().st_mtime_ns
    assert main(["sweep", "poured-pile", "--grid", "time.dt=1e-5,1e-3", *TINY, "--workers", "1",
                 "--out", str(out)]) == 1
    assert (out / "points" / by["1e-5"]["id"] / "summary.json").stat().st_mtime_ns == mtime
    # a failed point left by a version without one of today's settings starts again (it cannot resume)
    # (its config.toml as an older version would have written it: the good point's, at its dt, less a key)
    good = (out / "points" / by["1e-5"]["id"] / "config.toml").read_text().splitlines()
    old = [line.replace("1e-05", "0.001") if line.startswith('"time.dt"') else line for line in good
           if not line.startswith('"protocol"')]
    (out / "points" / by["1e-3"]["id"]).mkdir(exist_ok=True)
    (out / "points" / by["1e-3"]["id"] / "config.toml").write_text("\n".join(old) + "\n")
    assert main(["sweep", "poured-pile", "--grid", "time.dt=1e-5,1e-3", *TINY, "--workers", "1",
                 "--out", str(out)]) == 1
    again = {r["time.dt"]: r for r in _rows(out)}["1e-3"]
    assert "stability limit" in again["error"] and "holds every setting" not in again["error"]


@pytest.mark.slow
def test_a_scheduler_and_two_workers_started_as_separate_processes(tmp_path):
    with dask_cluster(tmp_path, 2) as address:
        assert address.startswith("tcp://127.0.0.1:")
        out = tmp_path / "s"
        p = subprocess.run([sys.executable, "-m", "rollsim", "sweep", "poured-pile", "--grid",
                            "rolling.mu_r=0,0.3", *TINY, "--scheduler", address, "--out", str(out)],
                           capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stdout + p.stderr
        rows = _rows(out)
        assert [r["status"] for r in rows] == ["done", "done"]


def test_calibration_interpolates_with_its_interval():
    assert crossing([0, 1, 2], [10, 20, 30], 25) == pytest.approx(1.5)
    assert crossing([0, 1], [10, 20], 40) is None
    rows = [{"id": f"p{k}", "rolling.mu_r": str(m), "status": "done", "angle_of_repose_deg": a,
             "sector_std_deg": 1.0} for k, (m, a) in enumerate([(0.0, 10.0), (0.1, 20.0), (0.2, 30.0)])]
    defn = {"grid": {"rolling.mu_r": ["0", "0.1", "0.2"]}, "zip": {}}
    cal = calibrate_over(rows, "angle_of_repose_deg", 25.0, "rolling.mu_r", defn, "sector_std_deg")
    res = cal["results"][0]
    assert res["reached"] and res["rolling.mu_r"] == pytest.approx(0.15)
    assert res["interval"] == [pytest.approx(0.14), pytest.approx(0.16)]  # 25 -+ 1 deg on a 100 deg/unit slope
    cal = calibrate_over(rows, "angle_of_repose_deg", 45.0, "rolling.mu_r", defn, "sector_std_deg")
    assert not cal["results"][0]["reached"]


def _study(angle, seeds=4, noise=1.0):
    """Runs of the paper study with known angles plus normal noise of ``noise`` degrees."""
    import numpy as np

    rng = np.random.default_rng(0)
    rows = []
    for m in ("0", "0.1", "0.2", "0.3", "0.4"):
        for r in ("0.0015", "0.002", "0.003"):
            for k in range(seeds):
                rows.append({"id": "x", "rolling.mu_r": m, "particles.radius": r, "pour.count": "1", "seed": str(k),
                             "base.radius": str(25 * float(r)), "pour.rate": str(4463 * (0.002 / float(r)) ** 0.5),
                             "status": "done", "sector_std_deg": 1.0,
                             "angle_of_repose_deg": angle(float(m), float(r)) + noise * rng.normal()})
    return rows


def test_the_paper_study_report_tests_the_conclusions_at_95_percent():
    def part(md, k):
        return md.split("## ")[k]

    # rises with mu_r, no size effect: 1 confirmed, limited influence confirmed, Zhou's trend not supported
    good = paper_pile_report(_study(lambda m, r: 15 + 30 * m), {"seeds": 4}, 1.0)
    assert "**Confirmed at 95 %**" in part(good, 1) and "**Limited influence: confirmed at 95 %**" in part(good, 2)
    assert "size: supported" not in good and "| 0.4 |" in good and "(n = 4)" in good
    assert "| r [mm] | base radius [mm] | pour rate [1/s] |" in good and "| 3 | 75 | 3644 |" in good
    # the angle falls with size by 8 deg over 1.5-3 mm and does not change with mu_r
    size = paper_pile_report(_study(lambda m, r: 30 - 8 * (r - 0.0015) / 0.0015), {"seeds": 4}, 1.0)
    assert "**Undecided at 95 %**" in part(size, 1)
    assert "**Limited influence: refuted at 95 %**" in part(size, 2) and "size: supported" in part(size, 2)
    # falls with mu_r: refuted; noisy and small effects: undecided
    assert "**Refuted at 95 %**" in part(paper_pile_report(_study(lambda m, r: 30 - 20 * m), {}, 1.0), 1)
    noisy = paper_pile_report(_study(lambda m, r: 20 + 2 * m, seeds=2, noise=8.0), {"seeds": 2}, 1.0)
    assert "**Undecided at 95 %**" in part(noisy, 1)
    # the exponents of the power law are recovered: phi = 40 mu_r^0.1 d^-0.3 (d in mm)
    law = paper_pile_report(_study(lambda m, r: 40 * max(m, 1e-9) ** 0.1 * (2e3 * r) ** -0.3, noise=0.0),
                            {"seeds": 4}, 1.0)
    assert "alpha = 0.100" in law and "beta = -0.300" in law
    assert "beta - alpha = -0.400" in law and "the angle falls with size at 95 %" in law  # as a length: -0.3 - 0.1


@pytest.mark.parametrize("args,needle", [
    (["--grid", "rolling.mu_r"], "KEY=V1,V2"),
    (["--grid", "rolling.muu=0,1"], "did you mean 'rolling.mu_r'"),
    (["--grid", "rolling.mu_r=0,,1"], "comma-separated"),
    (["--zip", "particles.radius=0.002,0.003", "--zip", "pour.count=1"], "one length"),
    (["--grid", "rolling.mu_r=0,1", "--calibrate", "angle=30", "--over", "rolling.mu_r"], "--calibrate"),
    (["--grid", "rolling.mu_r=0,1", "--calibrate", "angle_of_repose_deg=30", "--over", "contact.mu"], "--over"),
    (["--preset", "paper-pile-study", "--grid", "contact.mu=0.1"], "--preset"),
    (["--preset", "nonsense"], "--preset"),
    (["--set", "contact.mu=-1", "--grid", "rolling.mu_r=0,1"], "contact.mu"),
    ([], "--grid"),
    # every point is checked before the first one runs, with the message its run would give
    (["--grid", "rolling.mu_r=0.1,abc"], "rolling.mu_r = 'abc' is not allowed: a number >= 0 and <= 1"),
    (["--grid", "rolling.mu_r=0.1,7"], "rolling.mu_r = 7.0 is not allowed: a number >= 0 and <= 1"),
    (["--grid", "rolling.mu_r=0.1,0.2", "--grid", "pour.count=60,1e3"], "pour.count = '1e3' is not allowed: an integer"),
    (["--grid", "pour.radius=0.015,0.001"], "pour.radius = 0.001 is not allowed: an insertion cylinder"),
    (["--zip", "pour.count=600,nan", "--zip", "base.radius=0.05,0.06"], "pour.count = 'nan'"),
    (["--grid", "particles.radius=0.002,inf", "--seeds", "2"], "particles.radius = inf is not allowed"),
])
def test_bad_sweep_input_exits_2_before_anything_runs(tmp_path, capsys, args, needle):
    out = tmp_path / "s"
    assert main(["sweep", "poured-pile", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def _points(d: Path):
    with open(d / "points.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_seeds_are_replicates_with_a_mean_and_a_confidence_half_width_and_resume_after_a_kill(tmp_path):
    """--seeds 3: three runs per point (seeds 4, 5, 6 from --set seed=4), points.csv with n, mean, std and
    the 95 % half-width (Student t) computed from sweep.csv; a sweep killed with SIGKILL and rerun ends
    with the same points.csv as one that never stopped."""
    import os

    from rollsim.measure.stats import mean_ci

    args = ["sweep", "poured-pile", "--case", "small", "--grid", "rolling.mu_r=0,0.3", "--seeds", "3",
            "--set", "seed=4", *TINY, "--workers", "2", "--checkpoint-every", "200steps"]
    ref = tmp_path / "ref"
    assert main([*args, "--out", str(ref)]) == 0
    runs, points = _rows(ref), _points(ref)
    assert len(runs) == 6 and sorted({r["seed"] for r in runs}) == ["4", "5", "6"]
    assert len(points) == 2 and all(p["n"] == "3" for p in points)
    for p in points:
        angles = [float(r["angle_of_repose_deg"]) for r in runs if r["rolling.mu_r"] == p["rolling.mu_r"]]
        m, sd, hw, n = mean_ci(angles)
        assert float(p["angle_mean"]) == pytest.approx(m, abs=1e-12) and n == 3
        assert float(p["angle_std"]) == pytest.approx(sd, abs=1e-12)
        assert float(p["angle_ci95"]) == pytest.approx(4.302652730 * sd / 3**0.5, rel=1e-9)
        for q in ("pile_height", "pile_base_radius", "n_in_pile"):
            assert f"{q}_mean" in p and f"{q}_ci95" in p
    assert (ref / "angle_vs_rolling.mu_r.png").stat().st_size > 5000
    # killed while running, then the same command again
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "rollsim", *args, "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    t0 = time.time()

    def recorded():  # the sweep has recorded a finished point (and the time it had taken so far)
        try:
            return "wall_time_open_s" in json.loads((out / "sweep.json").read_text())
        except (OSError, ValueError):
            return False

    while time.time() - t0 < 300 and not recorded() and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert len(list(out.glob("points/*/summary.json"))) < 6
    killed_wall = json.loads((out / "sweep.json").read_text())["wall_time_open_s"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert (out / "points.csv").read_text() == (ref / "points.csv").read_text()
    state = json.loads((out / "sweep.json").read_text())  # the killed invocation's time is in the total
    assert state["stopped_invocations"] == 1 and "wall_time_open_s" not in state
    assert state["wall_time_total_s"] == pytest.approx(killed_wall + state["wall_time_s"], rel=1e-12)


def test_seeds_refuse_a_seed_grid_and_a_bad_count(tmp_path, capsys):
    assert main(["sweep", "poured-pile", "--grid", "seed=1,2", "--seeds", "2", "--out", str(tmp_path / "a")]) == 2
    assert "--seeds" in capsys.readouterr().err
    assert main(["sweep", "poured-pile", "--grid", "rolling.mu_r=0,0.1", "--seeds", "0",
                 "--out", str(tmp_path / "b")]) == 2
    assert "--seeds" in capsys.readouterr().err and not (tmp_path / "b").exists()


def test_seeded_points_are_replicates_of_each_grid_point():
    from rollsim.studies.sweep_design import make_points

    pts = make_points({"rolling.mu_r": ["0", "0.1"]}, {}, seeds=3, base_seed=7)
    assert [p["seed"] for p in pts] == ["7", "8", "9", "7", "8", "9"]
    assert [p["rolling.mu_r"] for p in pts] == ["0"] * 3 + ["0.1"] * 3
    assert make_points({"rolling.mu_r": ["0"]}, {}) == [{"rolling.mu_r": "0"}]


@pytest.mark.slow
def test_seeds_alone_are_an_ensemble_and_status_reads_a_sweep_directory(tmp_path, capsys):
    """--seeds 3 with no grid: three replicates of one configuration, one row in points.csv whose mean and
    half-width the command prints; ``rollsim status SWEEPDIR`` gives each point's state (complete,
    incomplete, not started, running) with the most urgent exit code, and the command it prints to
    continue is this sweep's (rerun, it ends with the same points.csv)."""
    import shlex

    from rollsim.io.lock import RunLock
    from rollsim.measure.stats import mean_ci

    out = tmp_path / "ens"
    args = ["sweep", "poured-pile", "--case", "small", "--seeds", "3", *TINY, "--workers", "1"]
    assert main([*args, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    runs, points = _rows(out), _points(out)
    assert [r["seed"] for r in runs] == ["1", "2", "3"] and len(points) == 1 and points[0]["n"] == "3"
    m, sd, hw, _ = mean_ci([float(r["angle_of_repose_deg"]) for r in runs])
    assert float(points[0]["angle_mean"]) == pytest.approx(m, abs=1e-12)
    assert f"angle_of_repose_deg = {m:.4g} +- {hw:.2g} (std {sd:.2g})" in printed
    ref = (out / "points.csv").read_text()

    assert main(["status", str(out)]) == 0
    assert "3 points: 3 complete" in capsys.readouterr().out
    (out / "points" / "p001" / "summary.json").unlink()  # as if killed before it finished
    import shutil

    shutil.rmtree(out / "points" / "p002")  # as if never started
    assert main(["status", str(out)]) == 1
    text = capsys.readouterr().out
    assert "1 complete, 1 incomplete, 1 not started" in text
    assert "p001 (seed=2): INCOMPLETE" in text and "p002 (seed=3): not started" in text
    with RunLock(out / "points" / "p001").acquire():  # another process computing it
        assert main(["status", str(out)]) == 7
        assert "p001 (seed=2): RUNNING" in capsys.readouterr().out
    assert main(["status", str(out)]) == 1
    cont = capsys.readouterr().out.splitlines()[-1]
    assert cont.startswith("continue with: rollsim sweep poured-pile --case small --set ")
    assert main(shlex.split(cont.removeprefix("continue with: "))[1:]) == 0
    assert (out / "points.csv").read_text() == ref


def test_a_sweep_without_a_grid_needs_seeds(tmp_path, capsys):
    assert main(["sweep", "poured-pile", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "--grid" in err and "--seeds K > 1" in err and not (tmp_path / "a").exists()
    assert main(["sweep", "poured-pile", "--seeds", "1", "--out", str(tmp_path / "a")]) == 2
    assert not (tmp_path / "a").exists()


@pytest.mark.slow
def test_a_point_another_process_finishes_meanwhile_is_done_in_this_sweeps_tables(tmp_path):
    """Two writers on one sweep directory: the point another process holds is recorded busy and left to it;
    when that process finishes it before this sweep ends, this sweep's sweep.csv and points.csv count it
    done (its own run, read from its summary), not busy."""
    import threading

    from rollsim.io.lock import RunLock
    from rollsim.studies.sweep import prepare, run_point
    from rollsim.studies.sweep_design import define

    out = tmp_path / "two"
    sets = [s for s in TINY if s != "--set"]
    args = ["sweep", "poured-pile", "--case", "small", "--grid", "pour.count=30,150", *TINY, "--workers", "2",
            "--out", str(out)]
    # the sweep's directory as the command makes it, then "another process" takes p000 before the sweep runs
    prepare(out, define("poured-pile", "small", {"pour.count": ["30", "150"]}, {}, sets), False)
    (out / "points" / "p000").mkdir(parents=True)
    lock = RunLock(out / "points" / "p000")
    lock.acquire()
    other = {}

    def the_other_process():
        t0 = time.time()
        while time.time() - t0 < 120:  # until the sweep has found p000 busy
            try:
                state = json.loads((out / "sweep.json").read_text())
            except (OSError, ValueError):
                state = {}
            if any(p["id"] == "p000" and p["status"] == "busy" for p in state.get("points", [])):
                break
            time.sleep(0.05)
        lock.release()
        other.update(run_point("poured-pile", "small", [*sets, "pour.count=30"], str(out / "points" / "p000"),
                               None))

    th = threading.Thread(target=the_other_process)
    th.start()
    code = main(args)
    th.join()
    assert other["status"] == "done"
    assert code == 0
    rows = {r["id"]: r for r in _rows(out)}
    assert rows["p000"]["status"] == "done" and rows["p001"]["status"] == "done"
    summary = json.loads((out / "points" / "p000" / "summary.json").read_text())
    assert float(rows["p000"]["angle_of_repose_deg"]) == summary["angle_of_repose_deg"]
