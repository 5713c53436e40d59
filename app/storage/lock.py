"""One writer per run file: an advisory ``flock`` on ``<file>.lock`` beside it.

The lock is held while the file is open for writing; the kernel releases it if the writer
dies, so a crashed run can be resumed at once, and a second process that tries to write the
same file is refused with a message naming the lock.
"""

from __future__ import annotations

from pathlib import Path

from effmass.app.errors import StorageError
from effmass.common.file_lock import release, try_lock


class WriteLock:
    """Advisory lock beside the run file: one writer per file at a time."""

    def __init__(self, path: Path):
        self.path = path.with_name(path.name + ".lock")
        self._fd: int | None = None

    def acquire(self, run_path: Path) -> None:
        try:
            fd = try_lock(self.path)
        except OSError as exc:
            raise StorageError(f"cannot create the lock {self.path} for {run_path}: "
                               f"{exc.strerror}; check the folder is writable") from None
        if fd is None:
            raise StorageError(f"{run_path} is being written by another process (it holds "
                               f"{self.path}); wait for that run to end or stop it")
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            release(self._fd, remove=self.path)
            self._fd = None
