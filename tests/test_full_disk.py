"""A full disk: a run and a sweep that run out of space mid-write stop with one line (exit 4), the last good
checkpoint intact; once space is freed, ``rollsim run --resume`` (a sweep: the same command again) gives
the bits of an uninterrupted run.

Where the test may mount a file system (root), the disk is a real tmpfs of a few MB, filled by the test
the moment the run has written its first checkpoint (a state, not a time: the run has most of its steps
still to go, and the fill takes a millisecond), so that the run's next write fails part-way through with
the kernel's own ENOSPC.  Elsewhere an injected ENOSPC stands in (here for the sweep; for a run,
tests/test_reliability.py)."""

import contextlib
import errno
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from runs import outputs

# a small pile that runs about a second after its first checkpoint (2000 steps)
SMALL = ["--set", "pour.count=60", "--set", "base.radius=0.015", "--set", "settle.max_time=1.0",
         "--set", "output.frame_interval=0", "--set", "output.render=false"]


@contextlib.contextmanager
def tmpfs(path: Path, size: str = "8m"):
    """A tmpfs of ``size`` mounted at ``path`` (None where this process may not mount one)."""
    path.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        yield None
        return
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    if p.returncode != 0:  # a container without the right to mount
        yield None
        return
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def fill(disk: Path, leave: int = 4096) -> Path:
    """Fill the disk to ``leave`` free bytes; the filler file (delete it to free the space)."""
    filler = disk / "filler"
    # unbuffered: the run beside it may take some of the space between the measure and the write, and a
    # buffered file would then keep the bytes that did not fit and fail again when it is closed
    with open(filler, "wb", buffering=0) as fh:
        free = shutil.disk_usage(disk).free
        with contextlib.suppress(OSError):
            fh.write(b"\0" * max(free - leave, 0))
    return filler


def fill_at_first_checkpoint(proc, ckpt_dirs, disk: Path) -> Path:
    while proc.poll() is None and not any(list(Path(d).glob("ckpt-*.npz")) for d in ckpt_dirs()):
        time.sleep(0.005)
    assert proc.poll() is None, "the run ended before its first checkpoint was seen"
    return fill(disk)



def test_fill_ends_short_without_failing_when_another_writer_took_space(tmp_path, monkeypatch):
    """The run beside ``fill`` may take some of the space between its measure and its write (here 5000
    bytes: fewer than a file buffer's): the filler ends short of the measure and closing it raises nothing."""
    with tmpfs(tmp_path / "disk", "1m") as disk:
        if disk is None:
            pytest.skip("needs a tmpfs (root)")
        real = shutil.disk_usage
        monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=real(p).free + 5000))
        filler = fill(disk)
        monkeypatch.undo()
        assert filler.exists() and shutil.disk_usage(disk).free < 4096

def rollsim(*args):
    return [sys.executable, "-m", "rollsim", *map(str, args)]


def test_a_run_out_of_space_mid_write_stops_in_one_line_and_resumes_to_the_same_bits(tmp_path):
    ref = tmp_path / "ref"
    assert subprocess.run(rollsim("run", "poured-pile", *SMALL, "--checkpoint-every", "off", "--out", ref,
                                  "--quiet"), capture_output=True).returncode == 0
    with tmpfs(tmp_path / "disk") as disk:
        if disk is None:
            pytest.skip("needs a tmpfs (root); the injected ENOSPC is tests/test_reliability.py's")
        d = disk / "run"
        proc = subprocess.Popen(rollsim("run", "poured-pile", *SMALL, "--checkpoint-every", "2000steps", "--out",
                                        d, "--quiet"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        filler = fill_at_first_checkpoint(proc, lambda: [d / "checkpoints"], disk)
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 4, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("rollsim: output error: the disk is full"), err
        assert "No space left on device" in err and "--resume" in err and "Traceback" not in err
        from rollsim.io.checkpoint import latest

        step = latest(d)[2]["step"]  # the newest checkpoint loads (its checksum holds)
        assert step >= 2000 and f"step {step}" in err
        assert not (d / "summary.json").exists()
        assert not [p.name for p in d.rglob("*.partial.*")], "a half-written temporary file was left"
        filler.unlink()
        p = subprocess.run(rollsim("run", "--resume", d, "--quiet"), capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        assert outputs(d) == outputs(ref)


def _sweep(out, *extra):
    return rollsim("sweep", "poured-pile", "--grid", "rolling.mu_r=0,0.3", *SMALL, "--workers", "1",
                   "--checkpoint-every", "2000steps", "--out", out, *extra)


def _points(out: Path) -> dict:
    """Each point's outputs (its run.log says whether it was resumed: not an output)."""
    return {d.name: {k: v for k, v in outputs(d).items() if k != "run.log"} for d in sorted((out / "points").iterdir())}


@pytest.mark.slow
def test_a_sweep_out_of_space_stops_in_one_line_and_the_same_command_continues_to_the_same_bits(tmp_path,
                                                                                              monkeypatch):
    ref = tmp_path / "ref"
    assert subprocess.run(_sweep(ref), capture_output=True).returncode == 0
    with tmpfs(tmp_path / "disk") as disk:
        if disk is None:
            return _injected_sweep(tmp_path, ref, monkeypatch)
        out = disk / "sweep"
        proc = subprocess.Popen(_sweep(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        filler = fill_at_first_checkpoint(proc, lambda: list(out.glob("points/p*/checkpoints")), disk)
        stdout, err = proc.communicate(timeout=600)
        assert proc.returncode == 4, err
        assert err.strip().startswith("rollsim: output error: the disk is full") and "Traceback" not in err, err
        assert "the sweep stopped with 0 of 2 points done" in err and "rollsim sweep poured-pile" in err, err
        state = json.loads((out / "sweep.json").read_text())
        assert [p["status"] for p in state["points"]].count("done") == 0
        started = [d for d in (out / "points").iterdir() if (d / "checkpoints").is_dir()]
        assert started and not any((d / "summary.json").exists() for d in started)
        from rollsim.io.checkpoint import latest

        assert all(latest(d)[2]["step"] >= 2000 for d in started)  # each one's last checkpoint loads
        filler.unlink()
        p = subprocess.run(_sweep(out), capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        assert "resuming poured-pile from ckpt-" in (started[0] / "run.log").read_text()
        assert _points(out) == _points(ref)


def _injected_sweep(tmp_path, ref, monkeypatch):
    """No tmpfs: the sweep's own state file meets a full disk once its first point has finished (the
    client's write, in this process); a point's run that meets one reports where (run_point, in this
    process: a worker runs the same function)."""
    import rollsim.io.output as output
    import rollsim.studies.sweep as sweep
    from rollsim.app.cli import main

    real = output.write_json

    def full(path, data):
        if Path(path).name == "sweep.json" and any(p["status"] == "done" for p in data["points"]):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, data)

    monkeypatch.setattr(sweep, "write_json", full, raising=False)
    monkeypatch.setattr(output, "write_json", full)
    out = tmp_path / "sweep"
    assert main(_sweep(out)[3:]) == 4
    monkeypatch.setattr(output, "write_json", real)
    assert main(_sweep(out)[3:]) == 0
    assert _points(out) == _points(ref)
    d = tmp_path / "point"
    real_atomic = output.atomic_path

    def no_space(path, suffix=None):
        if Path(path).name == "summary.json":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real_atomic(path, suffix)

    monkeypatch.setattr(output, "atomic_path", no_space)
    res = sweep.run_point("poured-pile", None, [kv for kv in SMALL if kv != "--set"], str(d), "2000steps")
    assert res["status"] == "failed" and res["disk_full"].startswith("No space left on device")
