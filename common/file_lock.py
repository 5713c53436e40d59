"""An exclusive advisory ``flock`` on a lock file, taken without waiting (Linux, macOS).

The kernel drops a ``flock`` when its descriptor is closed, also when the holder dies however
it dies, so a lock left by a killed process is never in the way. Each user says in its own
words who holds the lock and what to do (the rig lock, the run file's writer lock).

A holder may remove its lock file when it lets go (:func:`release` with ``remove``). A
process that opened the file just before the removal then locks a file no longer at the path
while a third locks the new one: :func:`try_lock` checks that the file it locked is still
the one at the path, and opens the path again if not.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path


def try_lock(path: Path, mode: int = 0o644) -> int | None:
    """Open ``path`` (created with ``mode`` if missing) and lock it exclusively without waiting.

    Returns
    -------
    int or None
        The open descriptor that holds the lock (give it to :func:`release`), or None while
        another descriptor, of this process or another, holds it.

    Raises
    ------
    OSError
        The file cannot be opened or created (a missing or read-only folder).
    """
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, mode)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            try:
                current = os.stat(path)
            except FileNotFoundError:
                current = None
            if current is not None and os.path.samestat(os.fstat(fd), current):
                return fd
        except BlockingIOError:
            os.close(fd)
            return None
        except BaseException:
            os.close(fd)
            raise
        os.close(fd)  # removed by its holder meanwhile: lock the file now at the path


def release(fd: int, remove: Path | None = None) -> None:
    """Let go of a lock taken by :func:`try_lock`; ``remove``: its path, to delete the lock
    file first, while still holding it, so that no one holds the file being removed."""
    if remove is not None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(remove)
    os.close(fd)
