"""Acting on a reply that is overdue, while the exchange still waits for it.

A link's timeout has two jobs that want different lengths: telling a slow instrument from a
dead one (long, or a loaded computer aborts good sweeps) and keeping the shaker from driving
on while nobody measures (short: the output must be off within a second of a fault). A
:class:`ReplyGuard` separates them. The link arms it for each exchange with the time the reply
is due (what the exchange is expected to take plus a margin); if the reply has not arrived
then, the guard's thread calls ``on_overdue`` (the rig switches the drive off) and the link
goes on waiting until its own timeout for the diagnosis. A reply that comes after all is
reported as :class:`ReplyOverdue` if ``on_overdue`` acted, so the caller measures again instead
of using a record taken while the drive went off.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from effmass.drivers.errors import InstrumentError

log = logging.getLogger(__name__)

#: Bound on waiting for ``on_overdue`` to finish when the exchange ends meanwhile, s (the
#: action itself is bounded by its own link's timeouts).
ACTION_WAIT_S = 10.0


class ReplyOverdue(InstrumentError):
    """A reply came after it was due and the guard acted meanwhile (the drive went off)."""

    def __init__(self, instrument: str, message: str, *, command: str, late_s: float):
        super().__init__(instrument, message)
        self.command = command
        self.late_s = late_s


class ReplyGuard:
    """One thread that calls ``on_overdue()`` when an armed exchange passes its due time.

    Parameters
    ----------
    on_overdue : callable() -> bool
        Runs on the guard's thread, at most once per exchange; returns True when it acted
        (a drive was on and was switched off). It must not raise for long: its exceptions
        are logged.
    margin_s : float
        Added to each exchange's expected duration to give its due time, s.
    name : str
        The thread's name.
    """

    def __init__(self, on_overdue: Callable[[], bool], margin_s: float, name: str = "reply-guard"):
        self._on_overdue = on_overdue
        self.margin_s = float(margin_s)
        self._cv = threading.Condition()
        self._due: float | None = None
        self._acting = False
        self._acted = False
        self._closed = False
        self._thread = threading.Thread(target=self._watch, name=name, daemon=True)
        self._thread.start()

    @contextmanager
    def armed(self, expected_s: float) -> Iterator[None]:
        """Guard the exchange inside the block: due ``expected_s + margin_s`` from now.

        Yields, then tells whether the guard acted in :attr:`acted` (valid until the next
        ``armed``). Leaving the block waits (bounded) for an action in progress to finish,
        so the caller never uses the instruments while the guard's thread does.
        """
        with self._cv:
            self._due = time.monotonic() + max(0.0, float(expected_s)) + self.margin_s
            self._acted = False
            self._cv.notify_all()
        try:
            yield
        finally:
            with self._cv:
                self._due = None
                deadline = time.monotonic() + ACTION_WAIT_S
                while self._acting and (left := deadline - time.monotonic()) > 0:
                    self._cv.wait(left)

    @property
    def acted(self) -> bool:
        """Did ``on_overdue`` act during the last armed exchange?"""
        return self._acted

    def act_now(self) -> None:
        """Act at once on the exchange in progress, if one is armed (an operator's abort
        that must not wait for a long record); nothing otherwise. Its reply is then
        reported as :class:`ReplyOverdue`, like a late one."""
        with self._cv:
            if self._due is not None:
                self._due = time.monotonic()
                self._cv.notify_all()

    def close(self) -> None:
        """Stop the thread (bounded)."""
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        self._thread.join(ACTION_WAIT_S)

    def _watch(self) -> None:
        with self._cv:
            while not self._closed:
                if self._due is None:
                    self._cv.wait()
                    continue
                left = self._due - time.monotonic()
                if left > 0:
                    self._cv.wait(left)
                    continue
                self._due = None
                self._acting = True
                self._cv.release()
                try:
                    acted = bool(self._on_overdue())
                except Exception:  # the guard must outlive a failed action
                    log.exception("acting on an overdue reply failed")
                    acted = True  # the drive's state is unknown: the record is not used
                finally:
                    self._cv.acquire()
                self._acted = acted
                self._acting = False
                self._cv.notify_all()
