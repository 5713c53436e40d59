"""Live view of a sweep: M1, M2 and quality against frequency while the runner measures.

The runner's events reach the window through an :class:`~app.gui.bridge.EventBridge`;
each event only updates arrays, and a timer redraws the curves at ``redraw_hz`` at most,
so a 1490-point fast sweep never waits on drawing. The timer also slows down when drawing
takes more than a share :data:`GUI_CPU_SHARE` of the GUI thread's time: the runner and,
on the simulated rig, the emulators share the interpreter (GIL) and the cores with it. The sweep runs in a worker thread
while the Qt event loop shows the window. Closing the window during a sweep aborts it and
waits (bounded) for the runner's safe path: ramp down, output off.
"""

from __future__ import annotations

import datetime
import signal
import threading
from collections.abc import Mapping

from PySide6.QtCore import QEventLoop, Qt, Signal
from PySide6.QtWidgets import QHBoxLayout, QLabel, QMainWindow, QPushButton, QVBoxLayout, QWidget

from effmass.app.events import LogMessage, PointMeasured, RunPaused, RunResumed, RunStart, RunStop
from effmass.app.gui.app import qt_application
from effmass.app.gui.bridge import EventBridge
from effmass.app.gui.closing import stopped_in_time
from effmass.app.gui.live_panel import EVENT_UNITS
from effmass.app.gui.live_trace import LiveTrace
from effmass.app.gui.options import checked_positive
from effmass.app.gui.pacing import RedrawPacer
from effmass.app.gui.sweep_plots import SweepPlots
from effmass.app.gui.sweep_worker import toggle_pause
from effmass.app.runner import RunSummary


class LiveSweepWindow(QMainWindow):
    """Window showing one sweep of ``runner`` while it runs, with Pause/Resume and Abort.

    Parameters
    ----------
    runner : app.runner.SweepRunner
        Its ``subscribers`` list gets :attr:`bridge`'s subscriber for the run's duration.
    redraw_hz : float
        Highest redraw rate of the curves and the status line (lower when drawing is slow,
        see :data:`GUI_CPU_SHARE`; never below once a second).
    stop_timeout_s : float
        How long closing the window waits for an aborted run to reach its safe state, s.

    Raises
    ------
    ConfigError
        ``redraw_hz`` or ``stop_timeout_s`` not a positive number.

    Signals
    -------
    run_finished
        Emitted once the runner returned or raised; then :meth:`result` has the outcome.
    """

    run_finished = Signal()
    _worker_done = Signal()

    def __init__(self, runner, *, redraw_hz: float = 15.0, stop_timeout_s: float = 30.0,
                 parent=None):
        super().__init__(parent)
        self.runner = runner
        self.stop_timeout_s = checked_positive("stop_timeout_s", stop_timeout_s, "s")
        self._min_interval_s = 1.0 / checked_positive("redraw_hz", redraw_hz, "Hz")
        self.setWindowTitle("effmass: live sweep")
        self.plots = SweepPlots(EVENT_UNITS)
        self.status_label = QLabel("ready")
        self.log_label = QLabel("")
        self.log_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.pause_button = QPushButton("Pause")
        self.abort_button = QPushButton("Abort")
        self.pause_button.clicked.connect(self._toggle_pause)
        self.abort_button.clicked.connect(lambda: self.abort("aborted by the operator (live view)"))
        self._set_controls(False)
        controls = QHBoxLayout()
        for widget in (self.pause_button, self.abort_button):
            controls.addWidget(widget)
        controls.addWidget(self.status_label, stretch=1)
        layout_ = QVBoxLayout()
        layout_.addWidget(self.plots, stretch=1)
        layout_.addLayout(controls)
        layout_.addWidget(self.log_label)
        central = QWidget()
        central.setLayout(layout_)
        self.setCentralWidget(central)
        self.resize(1100, 700)

        self.bridge = EventBridge(self)
        self.bridge.events.connect(self._on_events)   # emitted on this thread (EventBridge)
        self._worker_done.connect(self._on_worker_done, Qt.ConnectionType.QueuedConnection)
        self._pacer = RedrawPacer(self, self._min_interval_s, self.redraw)
        self.trace = LiveTrace()
        self.run_status = "ready"
        self._pause_requested = False
        self._worker: threading.Thread | None = None
        self._summary: RunSummary | None = None
        self._error: BaseException | None = None

    # -- the run --------------------------------------------------------------------------
    def start(self, start_index: int = 0, metadata: Mapping | None = None) -> None:
        """Run the sweep in a worker thread; the window follows it through its events."""
        if self._worker is not None:
            raise RuntimeError("this live view has run its sweep already; open a new one")
        self.runner.subscribers.append(self.bridge.subscriber)
        self._worker = threading.Thread(target=self._work, args=(start_index, metadata),
                                        name="effmass-sweep", daemon=True)
        self.run_status = "starting"
        self._set_controls(True)
        self._pacer.start()
        self._worker.start()

    @property
    def running(self) -> bool:
        """True while the worker thread executes the sweep."""
        return self._worker is not None and self._worker.is_alive()

    def result(self) -> RunSummary:
        """The runner's summary; re-raises what the runner raised.

        Raises
        ------
        RuntimeError
            The sweep was not started or has not finished (wait for :attr:`run_finished`).
        """
        if self._worker is None or self._worker.is_alive():
            raise RuntimeError("the sweep has not finished; wait for run_finished")
        if self._error is not None:
            raise self._error
        return self._summary

    def abort(self, reason: str) -> None:
        """Ask the runner to stop before its next record (it ramps down and switches off)."""
        if self.running:
            self.runner.abort(reason)
            self.run_status = "aborting"
            self._set_controls(False)
            self._update_status()

    def _work(self, start_index: int, metadata: Mapping | None) -> None:
        try:
            self._summary = self.runner.run(start_index=start_index, metadata=metadata)
        except BaseException as exc:  # handed to the caller of result(), on its thread
            self._error = exc
        finally:
            self.runner.subscribers.remove(self.bridge.subscriber)
            self._worker_done.emit()

    def _on_worker_done(self) -> None:
        self._pacer.stop()
        self._set_controls(False)
        if self._error is not None:
            self.run_status = f"failed: {self._error}"
        self.redraw()
        self.run_finished.emit()

    # -- events (GUI thread) --------------------------------------------------------------
    def _on_events(self, events: list) -> None:
        for event in events:
            self._on_event(event)

    def _on_event(self, event) -> None:
        if isinstance(event, PointMeasured):
            self.trace.add(event)
        elif isinstance(event, RunStart):
            self.trace.start(event)
            planned = event.plan.frequencies()
            self.plots.set_frequency_span(float(planned.min()), float(planned.max()))
            self.plots.begin_live()
            self.run_status = "running"
        elif isinstance(event, RunPaused):
            self.trace.pause()
            self.run_status = f"paused before point {event.index} (shaker off)"
        elif isinstance(event, RunResumed):
            self.trace.resume()
            self.run_status = "running"
        elif isinstance(event, LogMessage):
            self.log_label.setText(f"{event.level}: {event.text}")
        elif isinstance(event, RunStop):
            self.run_status = f"{event.status}: {event.reason}"
            self._set_controls(False)
            self.trace.pause()
            self.redraw()
            self.plots.end_live()

    def redraw(self) -> None:
        """Draw the points received since the last redraw and refresh the status line."""
        self.plots.show_trace(self.trace)
        self._update_status()

    def _update_status(self) -> None:
        t = self.trace
        parts = [self.run_status, f"point {t.measured} of {t.to_measure}"]
        if t.last is not None:
            parts.append(f"{t.last.frequency_hz:.1f} Hz")
        left = t.seconds_left()
        if left is not None and self.running:
            parts.append(f"{datetime.timedelta(seconds=round(left))} left")
        self.status_label.setText("  |  ".join(parts))

    # -- controls -------------------------------------------------------------------------
    def _set_controls(self, enabled: bool) -> None:
        self.pause_button.setEnabled(enabled)
        self.abort_button.setEnabled(enabled)

    def _toggle_pause(self) -> None:
        self._pause_requested, refusal = toggle_pause(self.runner, self._pause_requested)
        if refusal:
            self.log_label.setText(refusal)
        self.pause_button.setText("Resume" if self._pause_requested else "Pause")

    def _wait(self, timeout_s: float) -> bool:
        self._worker.join(timeout_s)
        return not self._worker.is_alive()

    def closeEvent(self, event) -> None:
        if self.running:
            # Safety first: the shaker must be off before the window may go away.
            self.abort("the live view was closed during the sweep")
            if not stopped_in_time(self, event, self._wait):
                return
        self._pacer.stop()
        super().closeEvent(event)


def run_with_live_view(runner, start_index: int = 0, metadata: Mapping | None = None,
                       **window_options) -> RunSummary:
    """Run ``runner``'s sweep while a :class:`LiveSweepWindow` shows it; block until done.

    Ctrl-C (SIGINT), SIGTERM and SIGHUP abort the sweep like the Abort button. Closing the
    window aborts it too; the function returns once the runner has made the rig safe, and
    closes the window when the run ends.

    Parameters
    ----------
    runner : app.runner.SweepRunner
    start_index : int
        First plan index to measure (resume after a crash).
    metadata : mapping, optional
        Passed to ``runner.run``.
    **window_options
        ``redraw_hz``, ``stop_timeout_s`` of :class:`LiveSweepWindow`.

    Returns
    -------
    RunSummary
        Status "completed" or "aborted".

    Raises
    ------
    ConfigError
        No display to show the window on, or bad window options (nothing was driven).
    Whatever ``runner.run`` raised (PlanError, InstrumentError, ...), on the caller's thread.
    """
    qt_application()
    window = LiveSweepWindow(runner, **window_options)
    loop = QEventLoop()
    window.run_finished.connect(loop.quit)
    window.show()
    on_main = threading.current_thread() is threading.main_thread()
    previous = {}
    if on_main:
        # SIGTERM (kill, shutdown) and SIGHUP (closed terminal) stop the sweep as Ctrl-C does;
        # an exception raised by a handler inside Qt's loop would be lost.
        for signum, why in ((signal.SIGINT, "Ctrl-C"), (signal.SIGTERM, "SIGTERM"),
                            (signal.SIGHUP, "SIGHUP")):
            previous[signum] = signal.signal(
                signum, lambda *_, why=why: window.abort(f"interrupted ({why})"))
    try:
        window.start(start_index, metadata)
        loop.exec()
    finally:
        for signum, action in previous.items():
            signal.signal(signum, action)
    window.close()
    return window.result()
