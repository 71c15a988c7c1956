"""Up-front resource checks: a run that cannot fit the machine's memory or the output disk is refused
before anything is allocated or written (estimates; the error says what was estimated)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from ..errors import ConfigError

MEMORY_MARGIN = 0.8  # use at most this share of the available memory
DISK_MARGIN = 0.9


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux MemAvailable), None where unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def free_disk(path: Path) -> int | None:
    """Free bytes on the file system that holds ``path`` (or its nearest existing parent)."""
    p = Path(path).resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def _gib(b: float) -> str:
    return f"{b / 2**30:.3g} GiB"


def device_memory(device: str) -> int | None:
    """Free memory of a CUDA device (Warp), None for the CPU or where unknown."""
    if not str(device).startswith("cuda"):
        return None
    try:
        import warp as wp

        return int(wp.get_device(device).free_memory)
    except Exception:  # noqa: BLE001 - unknown: do not refuse
        return None


def check_memory(need: int, what: str, param: str = "memory", device: str = "cpu"):
    avail = device_memory(device) if str(device).startswith("cuda") else available_memory()
    if avail is not None and need > MEMORY_MARGIN * avail:
        raise ConfigError(param, f"about {_gib(need)} for {what}",
                          f"at most {MEMORY_MARGIN:.0%} of the {_gib(avail)} of memory available now"
                          + (f": lower {param}" if "." in param else ": use fewer particles, a smaller domain or "
                             "fewer output samples"))


def _writable(path: Path) -> str | None:
    """None if a file can be created in ``path``'s nearest existing folder, else why not."""
    import tempfile

    p = Path(path).resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        with tempfile.TemporaryFile(dir=p):
            return None
    except OSError as exc:
        return f"{p} is not writable: {exc.strerror or exc}"


def check_disk(need: int, out_dir: Path, what: str, drivers: str | None = None):
    free = free_disk(out_dir)
    if free is not None and need > DISK_MARGIN * free:
        why = _writable(out_dir)  # a read-only or pseudo file system reports no free space: say what it is
        if why:
            raise ConfigError("--out", str(out_dir), f"a writable directory ({why})")
        raise ConfigError("--out", str(out_dir), f"a disk with room for the outputs: about {_gib(need)} for {what}, "
                          f"but only {_gib(free)} is free there ({drivers or 'fewer frames'}, or another --out)")
