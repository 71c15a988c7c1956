"""Everyday use: usage on a bare command, --version, messages without Python reprs and with hints that
exist, exact bounds, progress a person can read (terminal line with total and ETA; plain lines in a log;
--quiet), outputs that honour the umask, the blow-up message naming the mode that blew up, and the
ball's slip measured at the contact point."""

import io
import itertools
import json
import os
import stat
import subprocess
import sys
import time

import pytest

from rollsim.app.cli import main
from rollsim.params import exact
from rollsim.progress import Progress, duration


def _cli(*args, timeout=300, **kw):
    return subprocess.run([sys.executable, "-m", "rollsim", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, **kw)


def test_bare_commands_print_usage_and_version_is_there():
    p = _cli()
    assert p.returncode == 2 and "usage: rollsim" in p.stderr and "run" in p.stderr and "Traceback" not in p.stderr
    p = _cli("run")
    assert p.returncode == 2 and "usage: rollsim run" in p.stderr and "--resume" in p.stderr
    assert "None" not in p.stderr
    p = _cli("--version")
    assert p.returncode == 0 and p.stdout.startswith("rollsim ")


def test_messages_name_what_exists_and_print_no_python_reprs(capsys):
    assert main(["run", "--out", "x"]) == 2
    err = capsys.readouterr().err
    assert "SCENE" in err and "None" not in err
    assert main(["run", "ball-on-plate"]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "None" not in err
    # the dt refusal names the setting that forces it
    assert main(["run", "ball-on-plate", "--case", "fig6", "--set", "time.dt=0.0016", "--out", "never"]) == 2
    err = capsys.readouterr().err
    assert "--set time.force_dt=true" in err and "--force-dt" not in err
    assert not os.path.exists("never")


def test_bounds_are_printed_exactly(capsys):
    assert exact(0.05) == "0.05" and exact(1e12) == "1e+12" and exact(2 / 7) == repr(2 / 7) and exact(3) == "3"
    assert exact(0.049999999999999996) == "0.049999999999999996"
    assert main(["run", "poured-pile", "--set", "particles.radius_spread=0.5000001", "--out", "never"]) == 2
    assert "<= 0.5" in capsys.readouterr().err


def test_an_unwritable_out_is_called_not_writable(capsys):
    assert main(["run", "ball-on-plate", "--case", "fig6", "--out", "/proc/rollsim-test/x"]) == 2
    err = capsys.readouterr().err
    assert "not writable" in err and "GiB" not in err


def test_a_memory_refusal_names_the_parameters_that_drive_it(capsys):
    assert main(["run", "poured-pile", "--set", "pour.count=10000000", "--set", "base.radius=100",
                 "--set", "pour.radius=50", "--set", "output.frame_interval=0", "--out", "never"]) == 2
    err = capsys.readouterr().err
    assert "pour.count" in err and "base.radius" in err and "Traceback" not in err


def test_progress_on_a_terminal_has_the_total_rate_and_eta():
    buf = io.StringIO()
    p = Progress(stream=buf, tty=True)
    p.phase("pour", 4000, "particles")
    time.sleep(0.02)
    p.update(1000, "3.40 M particle-steps/s")
    line = buf.getvalue()
    assert line.startswith("\r") and "1000/4000 particles" in line and "25 %" in line and "ETA" in line
    assert "M particle-steps/s" in line
    p.phase("settle", 2.0, "s simulated", bound=True)
    time.sleep(0.02)
    p.update(0.5)
    assert "ETA <= " in buf.getvalue()  # the settle phase may end early: its ETA is a bound
    p.close()


def test_durations_are_printed_as_people_write_them(tmp_path, capsys):
    assert [duration(x) for x in (1.4400000000000002, 0.0125, 59.4, 59.7, 125.2, 4000.0)] == \
        ["1.44 s", "0.0125 s", "59.4 s", "59.7 s", "2 min 05 s", "1 h 06 min"]
    assert duration(float("nan")) == duration(None) == duration(float("inf")) == "?"
    d = tmp_path / "done"  # a finished run whose other files were cleared: status reads its summary
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({"scene": "poured-pile", "steps": 144000, "sim_time": 1.44 + 2e-16,
                                                "wall_time_s": 83.25, "provenance": {"rollsim_version": "0.1.0"}}))
    assert main(["status", str(d)]) == 0
    out = capsys.readouterr().out
    assert "144000 steps, 1.44 s simulated in 1 min 23 s wall" in out, out


def test_progress_without_a_terminal_is_a_plain_line_every_interval(monkeypatch):
    import rollsim.progress as progress

    clock = (0.012 * k for k in itertools.count())  # the clock, not the machine's speed: 12 ms a reading
    monkeypatch.setattr(progress.time, "perf_counter", lambda: next(clock))
    buf = io.StringIO()
    p = Progress(stream=buf, tty=False, line_every=0.05)
    p.phase("roll", 100, "steps")
    for k in range(1, 11):
        p.update(10 * k)
    lines = buf.getvalue().splitlines()
    # drawn at once, then when 0.05 s have passed since the last line: the 1st, 5th and 9th of 10 updates
    assert len(lines) == 3 and all(ln.startswith("rollsim: roll ") for ln in lines), lines
    assert [ln.split()[2] for ln in lines] == ["10/100", "50/100", "90/100"]
    assert "\r" not in buf.getvalue()


def test_a_run_in_a_log_prints_progress_lines_and_quiet_prints_none(tmp_path):
    args = ["run", "poured-pile", "--set", "pour.count=60", "--set", "base.radius=0.015", "--set",
            "settle.max_time=0.05", "--set", "output.frame_interval=0", "--set", "output.render=false"]
    p = _cli(*args, "--out", tmp_path / "a")
    assert p.returncode == 0 and "rollsim: pour " in p.stderr and "/60 particles" in p.stderr, p.stderr
    p = _cli(*args, "--quiet", "--out", tmp_path / "b")
    assert p.returncode == 0 and "rollsim: pour" not in p.stderr


def test_outputs_honour_the_umask(tmp_path):
    d = tmp_path / "run"
    p = _cli("run", "ball-on-plate", "--case", "fig6", "--set", "output.render=false", "--set", "output.frames=3",
             "--quiet", "--out", d, preexec_fn=lambda: os.umask(0o022))
    assert p.returncode == 0, p.stderr
    modes = {f.name: stat.S_IMODE(f.stat().st_mode) for f in d.rglob("*") if f.is_file()}
    assert modes and all(m == 0o644 for m in modes.values()), modes


def test_the_blow_up_message_names_the_mode_that_blew_up():
    from rollsim.errors import SimulationError
    from rollsim.studies.stability import ball_solver

    probe, _, _ = ball_solver(["ball.v0=0", "output.samples=10"])
    assert probe.limit.mode == "ball-plate/tangential"  # the preset's limit is the tangential one
    normal = probe.limit.modes["ball-plate/normal"]
    solver, _, _ = ball_solver(["ball.v0=0", "output.samples=10", f"time.dt={1.2 * normal!r}", "time.force_dt=true",
                                "ball.drop_height=1e-5"])
    with pytest.raises(SimulationError) as exc:
        solver.run(steps=2000, chunk=50)
    msg = str(exc.value)
    assert "motion that tripped the guard is in the ball-plate/normal mode" in msg, msg
    assert f"{normal:.4g} s" in msg


def test_a_small_slip_reaches_pure_rolling_at_the_rigid_body_time(tmp_path):
    """fig6's ball with v0 = 0.1 m/s, omega0 = 0.5 rad/s (u0 = v0 - omega0 R = 0.05 m/s): the contact
    point comes to rest after 2 u0 / (7 mu g) (rigid body); the tangential spring's ramp to the Coulomb
    limit, mu F_n / k_t / u0 = 0.12 ms, is the floor of the difference (6.5 %)."""
    d = tmp_path / "run"
    assert main(["run", "ball-on-plate", "--case", "fig6", "--set", "ball.v0=0.1", "--set", "ball.omega0=0.5",
                 "--set", "output.render=false", "--set", "output.frames=2", "--quiet", "--out", str(d)]) == 0
    s = json.loads((d / "summary.json").read_text())
    cfg = s["config"]
    R, mu, g = cfg["ball.radius"], cfg["contact.mu"], cfg["gravity"]
    u0 = 0.1 - 0.5 * R
    t_rigid = 2 * u0 / (7 * mu * g)
    assert abs(s["time_to_pure_rolling"] - t_rigid) < 0.10 * t_rigid, (s["time_to_pure_rolling"], t_rigid)
    # the time series has both slips: they differ by omega d / 2 (the lever arm R - d/2 against R)
    import numpy as np

    ts = np.genfromtxt(d / "timeseries.csv", delimiter=",", names=True)
    late = ts["t"] > 0.25
    d_static = cfg["ball.density"] * 4 / 3 * np.pi * R**3 * g / cfg["contact.kn"]
    assert np.allclose(ts["slip"][late] - ts["slip_r"][late], ts["omega"][late] * d_static / 2, rtol=0.05)


def test_render_all_uses_one_colour_range_and_writes_the_gif(tmp_path, capsys):
    d = tmp_path / "run"
    assert main(["run", "poured-pile", "--set", "pour.count=60", "--set", "base.radius=0.015", "--set",
                 "settle.max_time=0.05", "--set", "output.frame_interval=0.02", "--set", "output.render=false",
                 "--quiet", "--out", str(d)]) == 0
    capsys.readouterr()
    assert main(["render", str(d), "--all"]) == 0
    out = capsys.readouterr().out
    assert "colour range for every frame: height" in out
    pngs = sorted((d / "renders").glob("frame_*.png"))
    assert len(pngs) >= 3 and (d / "renders" / "pour.gif").stat().st_size > 0
    from PIL import Image

    with Image.open(d / "renders" / "pour.gif") as gif:
        assert 2 <= gif.n_frames <= len(pngs)  # (Pillow merges identical consecutive frames)


def test_a_pour_onto_a_6_m_floor_runs(tmp_path):
    """A 6 m x 6 m floor has about 50 million cells of 4.4 mm: a dense cell list would be refused; the
    hashed table holds the particles in slots sized by their count."""
    d = tmp_path / "run"
    assert main(["run", "poured-pile", "--case", "flat", "--set", "base.radius=3", "--set", "pour.count=40",
                 "--set", "settle.max_time=0.02", "--set", "output.render=false", "--set", "output.frame_interval=0",
                 "--quiet", "--out", str(d)]) == 0
    assert json.loads((d / "summary.json").read_text())["n_inserted"] == 40


def test_a_disk_refusal_names_the_settings_that_drive_it(tmp_path, monkeypatch, capsys):
    import rollsim.engine.resources as res

    monkeypatch.setattr(res, "free_disk", lambda path: 1000)  # a nearly full disk
    assert main(["run", "poured-pile", "--set", "output.render=false", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "output.frame_interval" in err and "GiB" in err and not (tmp_path / "x").exists()
