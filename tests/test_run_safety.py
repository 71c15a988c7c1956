"""Runs that survive what happens to them: a corrupt newest checkpoint falls back to the one before (and
the finished run is bitwise the uninterrupted one), no valid checkpoint is one line and exit 2, status
tells corrupt / edited / running / resumable apart; one writer per run directory; SIGINT / SIGTERM write
a checkpoint and exit 130 / 143, and the resume is bitwise the uninterrupted run at the interval it was
started with."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rollsim.app.cli import main
from runs import PILE, cli, outputs, stopped_after


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    ref = tmp_path_factory.mktemp("ref") / "run"
    assert main(["run", *PILE, "--checkpoint-every", "off", "--quiet", "--out", str(ref)]) == 0
    return outputs(ref)


def _stopped_after(d: Path, writes: int, monkeypatch, every="1000steps") -> int:
    """Run PILE into d and stop it as a signal would, at the ``writes``-th checkpoint; the exit code."""
    return stopped_after(["run", *PILE, "--checkpoint-every", every, "--quiet", "--out", str(d)], writes, monkeypatch)


def _truncate(p: Path):
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _zero(p: Path):
    p.write_bytes(bytes(p.stat().st_size))


def _flip(p: Path):
    b = bytearray(p.read_bytes())
    for k in range(len(b) // 3, len(b) // 3 + 8):  # inside the stored arrays
        b[k] ^= 0xFF
    p.write_bytes(bytes(b))


@pytest.mark.slow
@pytest.mark.parametrize("damage", [_truncate, _zero, _flip], ids=["truncated", "zeroed", "flipped"])
def test_a_corrupt_newest_checkpoint_falls_back_to_the_previous_one(tmp_path, monkeypatch, capsys, reference,
                                                                    damage):
    d = tmp_path / "run"
    assert _stopped_after(d, 3, monkeypatch) == 130
    ckpts = sorted((d / "checkpoints").glob("ckpt-*.npz"))
    assert [c.name for c in ckpts] == ["ckpt-000000002000.npz", "ckpt-000000003000.npz"]  # the two newest kept
    damage(ckpts[-1])
    capsys.readouterr()
    assert main(["status", str(d)]) == 1  # still resumable, from the older one
    out = capsys.readouterr().out
    assert "ckpt-000000002000.npz" in out and "corrupt" in out
    assert main(["run", "--resume", str(d), "--quiet"]) == 0
    err = capsys.readouterr().err
    line = [ln for ln in err.splitlines() if "corrupt" in ln]
    assert len(line) == 1 and "ckpt-000000003000.npz" in line[0] and "ckpt-000000002000.npz" in line[0], err
    assert "Traceback" not in err
    assert outputs(d) == reference


def test_every_checkpoint_corrupt_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    d = tmp_path / "run"
    assert _stopped_after(d, 2, monkeypatch) == 130
    for c in (d / "checkpoints").glob("ckpt-*.npz"):
        _flip(c)
    capsys.readouterr()
    assert main(["status", str(d)]) == 5
    assert "CORRUPT" in capsys.readouterr().out
    p = cli("run", "--resume", d)
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "corrupt" in p.stderr and "Traceback" not in p.stderr


def test_status_tells_an_edited_config_from_a_resumable_run(tmp_path, monkeypatch, capsys):
    d = tmp_path / "run"
    assert _stopped_after(d, 1, monkeypatch) == 130
    capsys.readouterr()
    assert main(["status", str(d)]) == 1
    cfg = (d / "config.toml").read_text()
    (d / "config.toml").write_text(cfg.replace('"contact.mu" = 0.5', '"contact.mu" = 0.4'))
    assert main(["status", str(d)]) == 6
    out = capsys.readouterr().out
    assert "EDITED" in out and "contact.mu" in out


def _start(args, out: Path, *extra):
    return subprocess.Popen([sys.executable, "-m", "rollsim", "run", *args, *extra, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(path_glob, d: Path, proc, limit=240):
    t0 = time.time()
    while not list(d.glob(path_glob)) and proc.poll() is None and time.time() - t0 < limit:
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before the test could act on it"


LONGER = ["poured-pile", "--set", "pour.count=100", "--set", "base.radius=0.02", "--set", "settle.max_time=0.4",
          "--set", "output.frame_interval=0.01", "--set", "output.render=false"]


@pytest.mark.slow
def test_a_second_writer_is_refused_while_the_first_finishes_untouched(tmp_path, capsys):
    d = tmp_path / "run"
    first = _start(LONGER, d, "--quiet")
    _wait_for("frames/*.vtu", d, first)
    capsys.readouterr()
    assert main(["run", *LONGER, "--overwrite", "--out", str(d)]) == 2
    err = capsys.readouterr().err
    assert f"PID {first.pid}" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert main(["run", "--resume", str(d)]) == 2
    assert f"PID {first.pid}" in capsys.readouterr().err
    assert main(["status", str(d)]) == 7
    assert "RUNNING" in capsys.readouterr().out
    first.communicate(timeout=300)
    assert first.returncode == 0
    ref = tmp_path / "ref"
    assert main(["run", *LONGER, "--quiet", "--out", str(ref)]) == 0
    assert outputs(d) == outputs(ref)
    assert not (d / ".rollsim.lock").exists()  # a run that ends removes its lock file
    # a holder killed with its lock file left behind: the next run takes the lock over
    (d / ".rollsim.lock").write_text("999999\n")
    assert main(["run", *LONGER, "--quiet", "--overwrite", "--out", str(d)]) == 0


@pytest.mark.slow
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_a_signal_writes_a_checkpoint_and_the_resume_is_bitwise_the_uninterrupted_run(tmp_path, reference, sig,
                                                                                      code):
    d = tmp_path / "run"
    proc = _start(PILE, d, "--checkpoint-every", "700steps")
    _wait_for("frames/pile_00002.vtu", d, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "checkpoint" in err and f"rollsim run --resume {d}" in err and "Traceback" not in err, err
    assert list((d / "checkpoints").glob("ckpt-*.npz")) and not (d / "summary.json").exists()
    res = cli("run", "--resume", d)
    assert res.returncode == 0, res.stderr
    s = json.loads((d / "summary.json").read_text())
    assert s["checkpoints"]["interval"] == "700steps"  # the resumed run kept the interval it was started with
    assert outputs(d) == reference


def test_a_second_signal_stops_at_once(tmp_path):
    d = tmp_path / "run"
    proc = _start(LONGER, d, "--checkpoint-every", "off")
    _wait_for("frames/pile_00001.vtu", d, proc)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "at once" in err and "Traceback" not in err, err


def test_a_sweep_point_held_by_another_process_is_left_to_it(tmp_path):
    from rollsim.io.lock import RunLock
    from rollsim.studies.sweep import run_point

    d = tmp_path / "p000"
    d.mkdir()
    (d / "config.toml").write_text('scene = "poured-pile"\n')
    with RunLock(d).acquire():
        res = run_point("poured-pile", None, [], str(d), None)
    assert res["status"] == "busy" and "running elsewhere" in res["error"]
    assert not (d / "run.log").exists()
