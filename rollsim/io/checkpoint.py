"""Checkpoints: the complete state of a run, written atomically, and resume from the newest.

A checkpoint is one ``.npz`` file ``DIR/checkpoints/ckpt-<step>.npz`` holding

* ``state/<field>``: every evolving state array (positions, velocities, spins, orientations,
  contact keys, tangential and rolling springs, flags, the device step counter, the removed
  count, ...): everything a step reads before it writes it.  Not the cell list, which each step
  rebuilds from the positions (``kernels/neighbours.py``);
* ``scene/<name>``: the scene's own arrays (recorder buffers of the ball monitor, ...);
* ``meta.json``: the scene's loop variables (insertion progress, the random generator's state,
  frames written so far, phase), the step counter and dt, the resolved configuration and the
  provenance (``provenance.py``).

Integrity: ``checksum.sha256`` holds the SHA-256 of every array (name, dtype, shape, bytes, in name
order) and of ``meta.json``; ``load`` recomputes it, so a truncated, zeroed or bit-flipped file is
refused (``CorruptCheckpoint``), never half-restored.  ``latest`` then falls back to the previous one.

Writing (``Checkpointer.write``): temporary file in the same folder, fsync, rename, fsync of
the folder; only then are checkpoints older than the previous one deleted, so the two newest
complete ones are kept: a crash at any moment leaves at least one, and a newest one corrupted
afterwards (a disk error, a bad copy) still has a predecessor to resume from.  A checkpoint is taken only between chunks of steps, at a point
where the scene's loop can resume (for the pile: after an insertion batch), so resuming replays
exactly the same launches with the same inputs: on the CPU device the resumed run is bitwise
the uninterrupted one (``tests/test_reliability.py``).

Interrupts: a run's SIGINT / SIGTERM handler (``runs/runner.py``) sets ``Checkpointer.stop``; the next
resumable point then writes a checkpoint whatever the interval and raises ``errors.Interrupted``.

Interval (``--checkpoint-every``), ``parse_interval``:
``0.05`` or ``0.05s`` simulated seconds, ``5000steps`` steps, ``2min`` minutes of wall-clock
time, ``off`` none.  Default ``DEFAULT_INTERVAL`` (wall clock: a run loses at most that much work,
whatever its speed).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..engine.model import State

FORMAT = 2
DEFAULT_INTERVAL = "1min"
KEEP = 2  # complete checkpoints kept
# rebuilt from the positions (the lists' old rows during a rebuild: transient)
NOT_SAVED = State.TRANSIENT


@dataclasses.dataclass(frozen=True)
class Interval:
    kind: str  # "sim" [s simulated] | "steps" | "wall" [s wall clock] | "off"
    value: float = 0.0

    def __str__(self):
        return {"sim": f"{self.value:g}s", "steps": f"{int(self.value)}steps", "wall": f"{self.value / 60:g}min",
                "off": "off"}[self.kind]


def parse_interval(text: str) -> Interval:
    t = str(text).strip().lower()
    allowed = ("a simulated time in s ('0.05' or '0.05s'), a step count ('5000steps'), wall-clock minutes "
               "('2min') or 'off'")
    if t in ("off", "none", "0"):
        return Interval("off")
    m = re.fullmatch(r"([0-9]*\.?[0-9]+(?:e[-+]?[0-9]+)?)\s*(s|steps?|min)?", t)
    if not m:
        raise ConfigError("--checkpoint-every", text, allowed)
    v = float(m.group(1))
    unit = m.group(2) or "s"
    if not (v > 0 and np.isfinite(v)):
        raise ConfigError("--checkpoint-every", text, "> 0: " + allowed)
    if unit.startswith("step"):
        if v != int(v):
            raise ConfigError("--checkpoint-every", text, "a whole number of steps")
        return Interval("steps", float(int(v)))
    if unit == "min":
        return Interval("wall", v * 60.0)
    return Interval("sim", v)


class CorruptCheckpoint(ValueError):
    """A checkpoint file that cannot be read whole or whose checksum does not match (``reason``)."""

    def __init__(self, path: Path, reason: str):
        self.path, self.reason = Path(path), reason
        super().__init__(f"{Path(path).name} is corrupt ({reason})")


def checksum(arrays: dict, meta_blob: np.ndarray) -> str:
    """SHA-256 over every array (name, dtype, shape, bytes; names in order) and the metadata bytes."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    h.update(np.ascontiguousarray(meta_blob).tobytes())
    return h.hexdigest()


def state_arrays(state) -> dict:
    """Host copies of every saved state field (``state/<name>``)."""
    out = {}
    for f in dataclasses.fields(state):
        a = getattr(state, f.name)
        if a is not None and f.name not in NOT_SAVED:
            out[f"state/{f.name}"] = a.numpy().copy()
    return out


def restore_state(state, arrays: dict, model=None):
    """Copy ``state/<name>`` arrays back into the (freshly built) state; shapes and dtypes must match,
    except the row length of an automatic-length model (``model.auto_slots``: the run had widened its
    rows), which is taken from the checkpoint."""
    k = arrays.get("state/contact_id", np.zeros((0, 0))).shape[1:2]
    if model is not None and model.auto_slots and k and k[0] != state.contact_id.shape[1]:
        state.resize_rows(k[0])
    for f in dataclasses.fields(state):
        a = getattr(state, f.name)
        key = f"state/{f.name}"
        if a is None or f.name in NOT_SAVED:
            continue
        if key not in arrays:
            raise ConfigError("checkpoint", key, "a checkpoint written by this version for this configuration")
        src = arrays[key]
        if src.shape != a.numpy().shape or src.dtype != a.numpy().dtype:
            raise ConfigError("checkpoint", f"{key} {src.shape} {src.dtype}",
                              f"{a.numpy().shape} {a.numpy().dtype} (the configuration's model)")
        a.assign(src)
    if model is not None and state.particle_tag is not None:  # a sorting run: the model's arrays in its order
        from ..engine.reorder import apply_order

        apply_order(model, state.particle_tag.numpy())
    state.row_kind = None  # owner or full rows: whichever solver wrote them (Solver._fit_rows)


def _fsync_dir(path: Path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class Checkpointer:
    """Decides when a checkpoint is due and writes it (atomically, keeping the previous one until
    the new one is complete).  ``time_s``/``count``: what checkpointing has cost so far."""

    def __init__(self, out_dir: Path, interval: Interval, meta: dict):
        self.dir = Path(out_dir) / "checkpoints"
        self.interval = interval
        self.meta = meta | {"interval": str(interval)}  # configuration + provenance, stored in every checkpoint
        self.time_s = 0.0
        self.count = 0
        self.bytes = 0
        self.last: Path | None = None  # the newest checkpoint this run wrote
        self.stop: int | None = None  # a signal asked the run to stop: checkpoint at the next chance and raise
        self._last_step = None
        self._last_wall = time.perf_counter()

    def segment(self, dt: float, default: int) -> int:
        """Steps to run between two checks of ``due`` (a steps or simulated-time interval is hit exactly)."""
        iv = self.interval
        if iv.kind == "steps":
            return max(1, min(default, int(iv.value)))
        if iv.kind == "sim":
            return max(1, min(default, int(round(iv.value / dt))))
        return default

    def report(self, wall_time_s: float) -> dict:
        """What checkpointing cost (for summary.json)."""
        return {"interval": str(self.interval), "written": self.count, "time_s": self.time_s,
                "share_of_wall_time": self.time_s / wall_time_s if wall_time_s > 0 else None,
                "last_file_bytes": self.bytes}

    def start(self, step: int):
        self._last_step = step
        self._last_wall = time.perf_counter()

    def due(self, step: int, dt: float) -> bool:
        iv = self.interval
        if self.stop is not None:
            return True
        if iv.kind == "off":
            return False
        if self._last_step is None:
            self.start(step)
        if iv.kind == "steps":
            return step - self._last_step >= iv.value
        if iv.kind == "sim":
            return (step - self._last_step) * dt >= iv.value * (1 - 1e-12)
        return time.perf_counter() - self._last_wall >= iv.value

    def write(self, step: int, arrays: dict, info: dict) -> Path:
        """Write a checkpoint; keep it and its predecessor, delete older ones.  When a signal asked the run
        to stop (``stop``), raise ``errors.Interrupted`` once the checkpoint is complete."""
        from ..errors import Interrupted
        from .output import atomic_path

        t0 = time.perf_counter()
        self.dir.mkdir(parents=True, exist_ok=True)
        meta = {"format": FORMAT, "step": int(step), "written_unix": time.time(), **self.meta, **info}
        blob = np.frombuffer(json.dumps(meta, default=_json_default).encode(), dtype=np.uint8)
        digest = np.frombuffer(checksum(arrays, blob).encode(), dtype=np.uint8)
        path = self.dir / f"ckpt-{int(step):012d}.npz"
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays, **{"meta.json": blob, "checksum.sha256": digest})
        _fsync_dir(self.dir)
        for old in sorted(self.dir.glob("ckpt-*.npz"), reverse=True)[KEEP:]:  # the two newest stay
            old.unlink(missing_ok=True)
        self.bytes = path.stat().st_size
        self.count += 1
        self.time_s += time.perf_counter() - t0
        self.last = path
        self.start(step)
        if self.stop is not None:
            raise Interrupted(self.stop, checkpoint=path, step=int(step), out_dir=self.dir.parent)
        return path


def _json_default(x):
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")


def load(path: Path) -> tuple[dict, dict]:
    """(arrays, meta) of one checkpoint file, its checksum verified; ``CorruptCheckpoint`` if it cannot
    be read whole or does not match; a ConfigError if it is whole but of another format."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k not in ("meta.json", "checksum.sha256")}
            blob = z["meta.json"]
            stored = bytes(z["checksum.sha256"]).decode() if "checksum.sha256" in z.files else None
    except Exception as exc:  # noqa: BLE001 - zipfile, zlib, numpy and OS errors all mean: not readable whole
        raise CorruptCheckpoint(path, f"unreadable: {type(exc).__name__}: {exc}" if str(exc) else
                                f"unreadable: {type(exc).__name__}") from None
    if stored is None:
        raise CorruptCheckpoint(path, "no checksum: not written by this rollsim version")
    if checksum(arrays, blob) != stored:
        raise CorruptCheckpoint(path, "checksum mismatch")
    meta = json.loads(bytes(blob).decode())
    if meta.get("format") != FORMAT:
        raise ConfigError("checkpoint", str(path), f"format {FORMAT} (written by this rollsim version)")
    return arrays, meta


def scan(out_dir: Path) -> tuple[tuple[Path, dict, dict] | None, list[CorruptCheckpoint]]:
    """The newest valid checkpoint in ``out_dir`` (path, arrays, meta) or None, and the corrupt ones
    newer than it (newest first), each verified whole."""
    d = Path(out_dir) / "checkpoints"
    bad = []
    for path in sorted(d.glob("ckpt-*.npz"), reverse=True):
        try:
            arrays, meta = load(path)
        except CorruptCheckpoint as exc:
            bad.append(exc)
            continue
        return (path, arrays, meta), bad
    return None, bad


def latest(out_dir: Path) -> tuple[Path, dict, dict] | None:
    """The newest valid checkpoint in ``out_dir`` (path, arrays, meta), or None."""
    return scan(out_dir)[0]


def latest_meta(out_dir: Path) -> tuple[Path, dict] | None:
    """The path and metadata of the newest valid checkpoint (verified whole), or None."""
    found = latest(out_dir)
    return None if found is None else (found[0], found[2])
