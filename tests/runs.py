"""What the reliability tests share: a small pile, the CLI in a subprocess, and a run's outputs as the
bytes (and summary numbers) that a bitwise-equal run must reproduce."""

import json
import subprocess
import sys
from pathlib import Path

PILE = ["poured-pile", "--set", "pour.count=100", "--set", "base.radius=0.02", "--set", "settle.max_time=0.05",
        "--set", "output.frame_interval=0.01", "--set", "output.render=false"]
# numbers that depend on the wall clock or on how the run was started
NOT_COMPARED = {"wall_time_s", "particle_steps_per_s", "steps_per_s", "provenance", "resumed", "checkpoints"}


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
