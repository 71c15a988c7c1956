"""What the reliability tests share: a small pile, the CLI in a subprocess, a run's outputs as the
bytes (and summary numbers) that a bitwise-equal run must reproduce, a run stopped as a signal would stop
it, and a Dask scheduler with workers started as separate processes."""

import contextlib
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

PILE = ["poured-pile", "--set", "pour.count=100", "--set", "base.radius=0.02", "--set", "settle.max_time=0.05",
        "--set", "output.frame_interval=0.01", "--set", "output.render=false"]
# numbers that depend on the wall clock or on how the run was started (a resumed run allocates its arrays for
# the state it restores, not for the widest they grew to before, and lists its neighbours afresh: the same
# rows, so the same bits, and a rebuild more at each resume)
NOT_COMPARED = {"wall_time_s", "pour_wall_s", "particle_steps_per_s", "steps_per_s", "provenance", "resumed", "checkpoints",
                "device_bytes_per_particle", "list_rebuilds", "list_rows_rebuilt", "list_partial_rebuilds",
                "contact_slots", "row_widenings", "cell_slots", "cell_places", "cell_widenings"}


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "rollsim", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def outputs(d: Path) -> dict:
    """Every output file's bytes (summary.json: the numbers that must agree)."""
    files = {}
    for p in sorted(Path(d).rglob("*")):
        if p.is_file() and p.name != "config.toml" and "checkpoints" not in p.parts:
            rel = str(p.relative_to(d))
            if rel == "summary.json":
                s = json.loads(p.read_text())
                files[rel] = {k: v for k, v in s.items() if k not in NOT_COMPARED}
            else:
                files[rel] = p.read_bytes()
    return files


def stopped_after(argv: list, writes: int, monkeypatch) -> int:
    """``rollsim`` ``argv`` run in this process and stopped as a signal would stop it, at its ``writes``-th
    checkpoint; the exit code."""
    from rollsim.app.cli import main
    from rollsim.io.checkpoint import Checkpointer

    real = Checkpointer.write
    count = {"n": 0}

    def write(self, step, arrays, info):
        count["n"] += 1
        if count["n"] == writes:
            self.stop = signal.SIGINT
        return real(self, step, arrays, info)

    monkeypatch.setattr(Checkpointer, "write", write)
    rc = main(argv)
    monkeypatch.setattr(Checkpointer, "write", real)
    return rc


@contextlib.contextmanager
def dask_cluster(tmp_path: Path, workers: int):
    """A ``dask scheduler`` and ``workers`` ``dask worker`` processes on loopback, one thread each; yields the
    scheduler's address once every worker has joined, and stops them all on the way out."""
    dask = Path(sys.executable).parent / "dask"
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        t0 = time.time()
        while not sched_file.exists() and time.time() - t0 < 60:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(workers):
            procs.append(subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--no-dashboard",
                                           "--host", "127.0.0.1"], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(workers, timeout=120)
        yield address
    finally:
        for pr in procs:
            pr.terminate()
        for pr in procs:
            try:
                pr.wait(timeout=20)
            except subprocess.TimeoutExpired:
                pr.kill()
