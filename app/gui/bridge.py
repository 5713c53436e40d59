"""Hand the runner's events to the Qt thread without ever making the runner wait.

A fast sweep publishes two events per step (the point and its raw record), a thousand and
more a second. Posting each to the GUI thread on its own woke that thread, and made it take
the interpreter lock from the sweep, once per event; the bridge queues them instead and
wakes the GUI thread once per batch: at most :data:`BATCH_HZ` times a second for points
and records, at once for everything else (start, pause, stop, log), so a stop is never
seen after what the worker signals once the run returned.
"""

from __future__ import annotations

import threading
import time

from PySide6.QtCore import QObject, Qt, QTimer, Signal

from effmass.app.events import PointMeasured, StepRecord

#: Highest rate at which the GUI thread is woken for points and records, Hz (they are only
#: drawn at the redraw rate, which is not higher).
BATCH_HZ = 30.0
#: Events that come at every step: they wait for the batch.
FREQUENT = (PointMeasured, StepRecord)


class EventBridge(QObject):
    """A run subscriber whose events arrive, in order, as the signal :attr:`events` (a list
    of events, oldest first) emitted on the thread the bridge lives in (the GUI thread).

    ``subscriber`` is called on the runner's dispatch thread; it only queues the event (and
    posts a wake-up to the GUI thread's queue if none is pending), so it returns at once
    however busy the GUI is. Connect receivers directly (the default automatic connection):
    :attr:`events` is emitted on the GUI thread, and a queued receiver would see the events
    after signals posted by the worker meanwhile (such as its end).
    """

    events = Signal(list)
    _wake = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self._lock = threading.Lock()
        self._queue: list = []
        self._pending = False        # a wake-up is posted or the batch's timer runs
        self._urgent = False         # the queue holds an event that must not wait
        self._delivered_s = -float("inf")
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self.deliver)
        self._wake.connect(self._on_wake, Qt.ConnectionType.QueuedConnection)

    def subscriber(self, event) -> None:
        """Queue ``event`` for the bridge's receivers (any thread, never blocks on them)."""
        urgent = not isinstance(event, FREQUENT)
        with self._lock:
            self._queue.append(event)
            wake = not self._pending or (urgent and not self._urgent)
            self._pending = True
            self._urgent |= urgent
        if wake:
            self._wake.emit()

    def _on_wake(self) -> None:
        with self._lock:
            urgent = self._urgent
        wait_s = self._delivered_s + 1.0 / BATCH_HZ - time.monotonic()
        if urgent or wait_s <= 0:
            self._timer.stop()
            self.deliver()
        elif not self._timer.isActive():
            self._timer.start(max(int(1000 * wait_s), 1))

    def deliver(self) -> None:
        """Emit :attr:`events` with every event queued so far (GUI thread; none: no signal)."""
        with self._lock:
            batch, self._queue = self._queue, []
            self._pending = self._urgent = False
        self._delivered_s = time.monotonic()
        if batch:
            self.events.emit(batch)
