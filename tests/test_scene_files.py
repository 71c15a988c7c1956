"""A scene is a file: a Python file outside the package runs with every command (run, show, list, status,
--resume, render, sweep on local workers and on an external scheduler, calibrate, a joint calibration
beside a built-in scene); its SHA-256 is in the provenance and config.toml, and an edited file refuses a
resume and a sweep's continuation; a broken file is one line and exit 2 with nothing written; scene
files and the built-in scenes run as scripts (``python FILE --out DIR``)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rollsim.app.cli import main
from runs import cli, dask_cluster, outputs, stopped_after

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["--set", "column.fill_height=0.03", "--set", "column.radius=0.015"]  # about 150 grains, 1-2 s a run


@pytest.fixture
def scene(tmp_path):
    """The gallery's column collapse, copied outside the repository (a user's own folder)."""
    d = tmp_path / "rig"
    d.mkdir()
    shutil.copy(ROOT / "examples" / "column_collapse.py", d / "collapse.py")
    return d / "collapse.py"


def test_a_scene_file_runs_shows_lists_renders_and_records_its_version(scene, tmp_path, capsys):
    assert main(["show", str(scene)]) == 0
    shown = capsys.readouterr().out
    assert "column.fill_height" in shown and "output.frame_interval" in shown and str(scene.resolve()) in shown
    assert main(["list", str(scene.parent)]) == 0
    assert "column-collapse" in capsys.readouterr().out
    out = tmp_path / "run"
    assert main(["run", str(scene), *SMALL, "--set", "output.frame_interval=0.2", "--quiet", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["collapsed"] and s["runout_ratio"] > 0.3 and s["n_grains"] > 100
    sha = __import__("hashlib").sha256(scene.read_bytes()).hexdigest()
    assert s["provenance"]["scene_sha256"] == sha and s["provenance"]["scene_file"] == str(scene.resolve())
    assert f'scene_sha256 = "{sha}"' in (out / "config.toml").read_text()
    assert (out / "column-collapse.png").stat().st_size > 10_000
    assert (out / "walls.vtu").is_file() and len(list((out / "frames").glob("walls_*.vtu"))) >= 2
    assert main(["status", str(out)]) == 0
    assert main(["render", str(out), "--frame", "1"]) == 0
    assert (out / "column-collapse-render.png").stat().st_size > 10_000


def test_a_scene_file_resumes_bitwise_and_an_edited_one_is_refused(scene, tmp_path, monkeypatch, capsys):
    ref = tmp_path / "ref"
    assert main(["run", str(scene), *SMALL, "--checkpoint-every", "off", "--quiet", "--out", str(ref)]) == 0
    d = tmp_path / "cut"
    argv = ["run", str(scene), *SMALL, "--checkpoint-every", "2000steps", "--quiet", "--out", str(d)]
    assert stopped_after(argv, 3, monkeypatch) == 130  # after the tube's lift (its motion is replayed)
    assert main(["status", str(d)]) == 1
    edited = tmp_path / "edited"
    shutil.copytree(d, edited)
    assert main(["run", "--resume", str(d), "--quiet"]) == 0
    assert outputs(d) == outputs(ref)
    scene.write_text(scene.read_text() + "\n# edited\n")
    capsys.readouterr()
    assert main(["status", str(edited)]) == 6
    assert "EDITED" in capsys.readouterr().out
    p = cli("run", "--resume", edited)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "scene file" in p.stderr and str(scene.resolve()) in p.stderr


@pytest.mark.parametrize("text, says", [
    ("def run(:\n", "SyntaxError"),
    ("import rollsim\nraise RuntimeError('no rig here')\n", "RuntimeError: no rig here (line 2)"),
    ("PARAMS = []\n", "lacks run(cfg"),
    ("def run(cfg, out, case, **kw):\n    return {}\n", "lacks PARAMS"),
    ("PARAMS = [1]\ndef run(cfg, out, case, **kw):\n    return {}\n", "a list of rollsim.params.Param"),
    ("import sys\nsys.exit(3)\n", "exit(3)"),
])
def test_a_broken_scene_file_is_one_line_exit_2_and_writes_nothing(tmp_path, text, says):
    f = tmp_path / "broken.py"
    f.write_text(text)
    out = tmp_path / "out"
    for args in (["run", f, "--out", out], ["show", f], ["sweep", f, "--seeds", "2", "--out", out]):
        p = cli(*args)
        assert p.returncode == 2, (args, p.stdout, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr, p.stderr
        assert str(f.resolve()) in p.stderr and says.split(" (")[0] in p.stderr, p.stderr
        assert not out.exists()
    p = cli("run", tmp_path / "missing.py", "--out", out)
    assert p.returncode == 2 and "an existing Python scene file" in p.stderr and not out.exists()


def test_a_scene_file_sweeps_on_two_local_workers_and_refuses_to_continue_once_edited(scene, tmp_path):
    out = tmp_path / "sweep"
    p = cli("sweep", scene, *SMALL, "--grid", "rolling.mu_r=0.05,0.3", "--workers", "2", "--out", out)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 3 and all(",done," in r for r in rows[1:])
    head = rows[0].split(",")
    runout = [float(r.split(",")[head.index("runout_ratio")]) for r in rows[1:]]
    assert all(0.2 < r < 3 for r in runout), runout  # each deposit spread past the tube
    scene.write_text(scene.read_text() + "\n# edited\n")
    p = cli("sweep", scene, *SMALL, "--grid", "rolling.mu_r=0.05,0.3", "--workers", "2", "--out", out)
    assert p.returncode == 2 and "edited scene file" in p.stderr and "Traceback" not in p.stderr


def test_a_scene_file_calibrates(tmp_path):
    out = tmp_path / "cal"
    p = cli("calibrate", ROOT / "examples" / "incline.py", "--target", "acceleration=0.30+-0.005", "--over",
            "incline.tilt_ratio=1.1,2.0", "--tolerance", "0.02", "--budget", "14", "--workers", "1", "--out", out)
    assert p.returncode == 0, p.stdout + p.stderr
    res = json.loads((out / "calibration.json").read_text())
    # a = (5/7) g (sin t - mu_r cos t) = 0.30 at mu_r 0.1: tan t = 0.14331, tilt_ratio 1.4331
    lo, hi = res["interval"]
    assert lo <= 1.4331 <= hi and hi - lo < 0.05


@pytest.mark.slow
def test_a_joint_calibration_over_a_scene_file_and_a_built_in_scene(tmp_path):
    """Two laboratory tests, one of them the user's rig: the incline's acceleration (mu_r alone) beside the
    poured pile's angle; every design point runs both."""
    out = tmp_path / "joint"
    inc = ROOT / "examples" / "incline.py"
    p = cli("calibrate", "poured-pile", "--case", "small", "--set", "pour.count=150", "--set", "base.radius=0.025",
            "--set", "output.frame_interval=0", "--set", "output.render=false",
            "--target", "angle_of_repose_deg=20+-2", "--target", f"{inc}:acceleration=0.17+-0.01",
            "--over", "contact.mu=0.3,0.7", "--over", "rolling.mu_r=0.05,0.2", "--budget", "18", "--workers", "2",
            "--out", out, timeout=1500)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr
    res = json.loads((out / "calibration.json").read_text())
    assert res["runs"] == 18
    run = next((out / "runs").iterdir())
    assert {q.name for q in run.iterdir() if q.is_dir()} >= {"poured-pile-small"} and len(list(run.iterdir())) == 2


@pytest.mark.slow
def test_a_scene_file_sweeps_on_an_external_scheduler_and_worker(scene, tmp_path):
    with dask_cluster(tmp_path, 1) as address:
        out = tmp_path / "s"
        p = cli("sweep", scene, *SMALL, "--seeds", "2", "--scheduler", address, "--out", out, timeout=600)
        assert p.returncode == 0, p.stdout + p.stderr
        rows = (out / "sweep.csv").read_text().splitlines()
        assert len(rows) == 3 and all(",done," in r for r in rows[1:])
        assert "runout_ratio" in p.stdout  # the ensemble's lines


def test_scene_files_and_built_in_scenes_run_as_scripts(tmp_path):
    out = tmp_path / "incline"
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "incline.py"), "--set", "incline.tilt_ratio=0.8",
                        "--set", "output.render=false", "--out", str(out)], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads((out / "summary.json").read_text())["distance"] < 1e-4  # below the critical tilt: it holds
    pile = tmp_path / "pile"
    p = subprocess.run([sys.executable, str(ROOT / "scenes" / "poured_pile.py"), "--case", "small", "--set",
                        "pour.count=100", "--set", "output.render=false", "--set", "output.frame_interval=0",
                        "--out", str(pile)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    s = json.loads((pile / "summary.json").read_text())
    assert s["scene"] == "poured-pile" and s["case"] == "small" and s["n_in_pile"] > 50
    p = subprocess.run([sys.executable, str(ROOT / "scenes" / "poured_pile.py"), "--set", "pour.count=-1", "--out",
                        str(tmp_path / "bad")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "pour.count" in p.stderr and "Traceback" not in p.stderr
