"""End to end through the command line: outputs, VTK read back with meshio, clear errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import meshio
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def rollsim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "rollsim", *args], capture_output=True, text=True, cwd=cwd,
                          env=os.environ | {"PYTHONWARNINGS": "ignore"}, timeout=300)


def test_list_names_every_paper_case():
    p = rollsim("list")
    assert p.returncode == 0
    for case in ("fig5", "fig6", "fig7", "fig8", "fig9", "fig10", "fig12", "fig12-cs", "fig14", "fig16"):
        assert f"--case {case} " in p.stdout


def test_show_lists_keys_units_and_ranges():
    p = rollsim("show", "ball-on-plate", "--case", "fig16")
    assert p.returncode == 0
    line = next(ln for ln in p.stdout.splitlines() if ln.startswith("rolling.zeta_r"))
    assert " 0.3 " in line and "(or inf)" in line


@pytest.mark.slow
def test_run_writes_complete_outputs(tmp_path):
    out = tmp_path / "fig6"
    p = rollsim("run", "ball-on-plate", "--case", "fig6", "--set", "time.t_end=0.1", "--set", "output.frames=7",
                "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert str(out.resolve()) in p.stdout
    s = json.loads((out / "summary.json").read_text())
    for key in ("final_velocity", "final_angular_velocity", "time_to_pure_rolling", "max_displacement",
                "final_displacement", "stop_time", "direction_reversals", "dt", "steps", "wall_time_s", "config"):
        assert key in s
    assert s["config"]["time.t_end"] == 0.1
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header == "t,x,v,omega,slip,slip_r"
    data = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert data.shape[1] == 6 and data[0, 2] == 1.0
    for png in ("velocity.png", "displacement.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    frames = sorted((out / "frames").glob("*.vtu"))
    assert len(frames) == 7
    last = meshio.read(frames[-1])
    assert last.points.shape == (1, 3)
    assert set(last.point_data) >= {"radius", "velocity", "angular_velocity", "id"}
    assert abs(last.point_data["velocity"][0, 0] - s["final_velocity"]) < 1e-9
    assert "timestep=" in (out / "ball.pvd").read_text()
    assert meshio.read(out / "plate.vtu").cells[0].type == "quad"
    # the stored configuration reproduces the run exactly
    again = tmp_path / "again"
    p = rollsim("run", "ball-on-plate", "--config", str(out / "config.toml"), "--out", str(again))
    assert p.returncode == 0, p.stderr
    s2 = json.loads((again / "summary.json").read_text())
    assert s2["final_velocity"] == s["final_velocity"] and s2["config"] == s["config"]


SLOW = pytest.mark.slow  # a process start each: two in the fast tier, all in the full suite


@pytest.mark.parametrize("args,needle", [
    (["--set", "contact.mu=-0.1"], "contact.mu"),
    pytest.param(["--set", "contact.muu=0.1"], "did you mean 'contact.mu'", marks=SLOW),
    pytest.param(["--set", "rolling.model=magic"], "rolling.model", marks=SLOW),
    (["--set", "time.dt=0.01"], "stability limit"),
    pytest.param(["--case", "fig99"], "--case", marks=SLOW),
    pytest.param(["--set", "ball.radius=abc"], "ball.radius", marks=SLOW),
    pytest.param(["--set", "rolling.width=-1"], "rolling.width", marks=SLOW),
])
def test_bad_input_is_one_line_exit_2(tmp_path, args, needle):
    p = rollsim("run", "ball-on-plate", *args, "--out", str(tmp_path / "x"))
    assert p.returncode == 2
    assert needle in p.stderr and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x" / "summary.json").exists()


def test_non_empty_out_needs_overwrite(tmp_path):
    (tmp_path / "keep.txt").write_text("x")
    p = rollsim("run", "ball-on-plate", "--out", str(tmp_path))
    assert p.returncode == 2 and "--overwrite" in p.stderr
    assert (tmp_path / "keep.txt").exists()
