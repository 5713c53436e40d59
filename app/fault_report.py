"""What the operator reads when a command ends on a fault: one final line, details in a log.

Every warning and error logged while a command runs (failed ramp-downs, tracebacks of
unexpected errors) goes to a log file (``EFFMASS_LOG_DIR``, default
``~/.local/state/effmass/logs``), created only when something is written to it, instead of
onto the terminal. The final line says what failed, whether the generator output is off as
read back from the generator by the rig's safe path, and where the details are.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Iterator
from pathlib import Path

ENV_LOG_DIR = "EFFMASS_LOG_DIR"


def log_dir() -> Path:
    default = Path(os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state")
    return Path(os.environ.get(ENV_LOG_DIR) or default / "effmass" / "logs")


class CommandLog:
    """The log file of one command run (opened on its first record)."""

    def __init__(self, command: str):
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        self.path = log_dir() / f"effmass-{command}-{stamp}-{os.getpid()}.log"
        self._handler: logging.FileHandler | None = None

    @property
    def written(self) -> bool:
        return self.path.exists()

    @contextlib.contextmanager
    def capturing(self) -> Iterator[CommandLog]:
        """Route warnings and errors of every logger to the file for the block."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            handler = logging.FileHandler(self.path, delay=True, encoding="utf-8")
        except OSError:
            yield self  # no log folder: the final line still tells what failed
            return
        handler.setLevel(logging.WARNING)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        root = logging.getLogger()
        root.addHandler(handler)
        self._handler = handler
        try:
            yield self
        finally:
            root.removeHandler(handler)
            handler.close()
            self._handler = None

    def where(self) -> str:
        """`` Details: <path>.`` when the log holds anything, else empty."""
        if self._handler is not None:
            self._handler.flush()
        return f" Details: {self.path}." if self.written else ""


def output_state(verified: bool | None) -> str:
    """How the generator output was left, for the final line."""
    if verified is None:
        return ""
    if verified:
        return " Generator output: OFF (read back from the generator)."
    return (" Generator output: NOT VERIFIED OFF - switch it off at the generator's front panel "
            "(Output key) now.")
