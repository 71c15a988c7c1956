"""One writer per run directory: an advisory lock (``fcntl.flock``) on ``DIR/.rollsim.lock``, held for
the whole run.

The kernel drops a flock when its holder's file descriptor closes, so the lock dies with the process
however it ends (exit, crash, kill -9): a lock file left by a dead process is simply taken over, and no
stale-PID guessing is needed.  The file holds the holder's PID, so that a refusal can name it.  A run
that ends removes the file while it still holds the lock; a process that had opened the old file just
before sees, once it has locked it, that the path no longer names that file, and starts again with the
new one (the usual lock-file protocol), so two processes never both hold a directory.  The file is
hidden and counts as nothing when a directory is checked for being empty.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

from ..errors import ConfigError

LOCK_NAME = ".rollsim.lock"


class DirectoryBusy(ConfigError):
    """Another live process holds the directory's lock (``pid``: its process id, None if unreadable)."""

    def __init__(self, param: str, d: Path, pid: int | None):
        self.pid = pid
        who = f"PID {pid}" if pid else "another process"
        super().__init__(param, str(d), f"a run directory no other rollsim process is writing ({who} holds "
                                        f"{Path(d) / LOCK_NAME}; wait for it to finish or stop it)")


def _holder(fd: int) -> int | None:
    with contextlib.suppress(OSError, ValueError):
        os.lseek(fd, 0, os.SEEK_SET)
        return int(os.read(fd, 32).decode().strip() or 0) or None
    return None


class RunLock:
    """``RunLock(d).acquire(param)`` takes the lock or raises ``DirectoryBusy`` naming the holder;
    ``release()`` (or the process ending) gives it back."""

    def __init__(self, d: str | os.PathLike):
        self.dir = Path(d)
        self.fd: int | None = None

    def acquire(self, param: str = "--out") -> RunLock:
        path = self.dir / LOCK_NAME
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = _holder(fd)
                os.close(fd)
                raise DirectoryBusy(param, self.dir, pid) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder removed the file as we opened it: lock the one that is there now
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd
        return self

    def release(self):
        """Remove the lock file (still holding the lock, so no one else is between) and give the lock up."""
        if self.fd is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.dir / LOCK_NAME)
            with contextlib.suppress(OSError):
                os.close(self.fd)
            self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def holder(d: str | os.PathLike) -> int | None:
    """The PID of the live process that holds ``d``'s lock (0 if it cannot be read), None when free."""
    path = Path(d) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _holder(fd) or 0
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)
