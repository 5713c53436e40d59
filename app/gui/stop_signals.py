"""Stop signals reach the operator's window: SIGINT, SIGTERM and SIGHUP stop its sweep safely.

The sweep runs on a worker thread and the main thread sits in Qt's event loop, so the CLI's
handlers (:mod:`app.stop_signals`, which raise in the main thread) would interrupt only
whatever slot happened to run, and the shaker would go on driving. Inside
:func:`window_stops_on_signals` a signal asks the window instead to abort the sweep (ramp
down, output off, every point kept), wait for it and close without asking. Python runs a
handler only between bytecodes of the main thread: a short timer gives it the chance while
Qt waits for events.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

from PySide6.QtCore import QTimer

from effmass.app.stop_signals import SIGNALS

#: How often the event loop lets Python look at pending signals, ms.
POLL_MS = 200


@contextlib.contextmanager
def window_stops_on_signals(window) -> Iterator[None]:
    """While the block runs (``app.exec()``), a stop signal calls
    ``window.stop_on_signal(name)``; the previous handlers come back at its end. Outside the
    main thread nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame) -> None:
        name = signal.Signals(signum).name
        QTimer.singleShot(0, lambda: window.stop_on_signal(name))

    poll = QTimer()
    poll.setInterval(POLL_MS)
    poll.timeout.connect(lambda: None)
    previous = {signum: signal.signal(signum, handler) for signum in SIGNALS}
    poll.start()
    try:
        yield
    finally:
        poll.stop()
        for signum, action in previous.items():
            signal.signal(signum, action)
