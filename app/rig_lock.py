"""One controller per rig: a lock per instrument resource, taken before anything is opened.

Each resource string of a rig config gets a lock file in the lock folder (``EFFMASS_LOCK_DIR``,
default ``<tmp>/effmass-locks``) held with ``flock`` by the process that controls the rig. The
kernel drops a ``flock`` when its holder dies, however it dies, so a lock left by a killed
process is never in the way; the file keeps the holder's pid, command and start time so a
refused process can name it. A second process (or a second rig in the same process) is
refused before it opens any instrument, so it cannot disturb a running sweep.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import sys
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

from effmass.app.errors import EffmassError
from effmass.common.file_lock import release, try_lock

ENV_LOCK_DIR = "EFFMASS_LOCK_DIR"


class RigBusy(EffmassError):
    """Another process (named in the message and in ``holder``) controls the rig."""

    def __init__(self, message: str, holder: dict):
        super().__init__(message)
        self.holder = holder


def lock_dir() -> Path:
    """The folder of the rig locks (``EFFMASS_LOCK_DIR`` or ``<tmp>/effmass-locks``)."""
    return Path(os.environ.get(ENV_LOCK_DIR) or Path(tempfile.gettempdir()) / "effmass-locks")


def lock_path(resource: str) -> Path:
    """The lock file of one instrument resource string."""
    name = re.sub(r"[^A-Za-z0-9.]+", "_", resource.strip()).strip("_") or "resource"
    return lock_dir() / f"{name}.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read_holder(path: Path) -> dict:
    try:
        holder = json.loads(path.read_text() or "{}")
    except (OSError, ValueError):
        return {}
    return holder if isinstance(holder, dict) else {}


def describe_holder(holder: dict) -> str:
    """``process 1234 (effmass sweep ..., since 16:40:01 UTC)`` or what is known of it."""
    pid = holder.get("pid")
    if not isinstance(pid, int):
        return "another process (its lock file names none)"
    since = holder.get("since")
    when = time.strftime(", since %H:%M:%S UTC", time.gmtime(since)) if isinstance(since, (int, float)) else ""
    command = holder.get("command") or "unknown command"
    if pid == os.getpid():
        return f"this process ({command}{when})"
    state = "" if _alive(pid) else ", which no longer runs"
    return f"process {pid} ({command}{when}{state})"


class RigLock:
    """The locks of every resource of a rig, taken all or none.

    Parameters
    ----------
    resources : iterable of str
        The instrument resource strings of the rig config.
    """

    def __init__(self, resources: Iterable[str]):
        self.resources = sorted({r for r in resources if r})
        self._held: list[int] = []

    @property
    def held(self) -> bool:
        return bool(self._held)

    def acquire(self) -> RigLock:
        """Take every lock without waiting.

        Raises
        ------
        RigBusy
            A resource is locked: names the holder and what to do; nothing stays taken.
        EffmassError
            The lock folder cannot be written.
        """
        folder = lock_dir()
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise EffmassError(f"cannot create the rig lock folder {folder} ({exc.strerror}); "
                               f"set {ENV_LOCK_DIR} to a writable local folder") from None
        try:
            for resource in self.resources:
                self._take(resource)
        except BaseException:
            self.release()
            raise
        return self

    def _take(self, resource: str) -> None:
        path = lock_path(resource)
        try:
            fd = try_lock(path, 0o666)
        except OSError as exc:
            raise EffmassError(f"cannot open the rig lock {path} ({exc.strerror}); set "
                               f"{ENV_LOCK_DIR} to a writable local folder") from None
        if fd is None:
            holder = _read_holder(path)
            pid = holder.get("pid")
            hint = (f"wait for it to end, or stop it with 'kill {pid}' (it switches the output "
                    "off and keeps its points)") if isinstance(pid, int) and pid != os.getpid() \
                else "close the other rig first"
            raise RigBusy(f"the rig is in use: {resource} is held by {describe_holder(holder)}; "
                          f"{hint}. Nothing was sent to the instruments.", holder)
        # Ours now; whatever the file said before was a holder that is gone (stale).
        record = json.dumps({"pid": os.getpid(), "command": " ".join(["effmass", *sys.argv[1:]])[:200],
                             "since": time.time(), "resource": resource})
        os.ftruncate(fd, 0)
        os.pwrite(fd, record.encode(), 0)
        self._held.append(fd)

    def release(self) -> None:
        """Give every lock back (also those of a partial acquire)."""
        while self._held:
            fd = self._held.pop()
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
            release(fd)

    def __enter__(self) -> RigLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
