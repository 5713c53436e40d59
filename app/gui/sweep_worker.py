"""One campaign sweep on a worker thread, with the operator's pause, resume and abort.

The GUI thread never runs acquisition: :meth:`SweepWorker.start` runs a job (a campaign's
``run_turn`` or ``resume_incomplete``) on its own thread and hands it an ``execute`` that
keeps the runner the campaign built, so the buttons reach the same runner the CLI would.
An abort asked before that runner exists is given to it before it starts (the run state
then stops it before it drives).
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from PySide6.QtCore import QObject, Qt, Signal

from effmass.app.errors import RunStateError


class SweepWorker(QObject):
    """Runs one job at a time off the GUI thread.

    Signals
    -------
    finished(object)
        On the GUI thread once the job returned (its result) or raised (the exception).
    """

    finished = Signal(object)
    _done = Signal(object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self._lock = threading.Lock()
        self._runner = None
        self._abort_reason: str | None = None
        self._thread: threading.Thread | None = None
        self._done.connect(self._on_done, Qt.ConnectionType.QueuedConnection)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self, job: Callable[[Callable], object]) -> None:
        """Run ``job(execute)`` on a new thread (``execute`` as ``sweep_to_file`` takes it)."""
        if self.running:
            raise RuntimeError("a sweep is running already; wait for it to end")
        with self._lock:
            self._runner = None
            self._abort_reason = None
        self._thread = threading.Thread(target=self._work, args=(job,), name="effmass-gui-sweep",
                                        daemon=True)
        self._thread.start()

    def _execute(self, runner, start_index, metadata):
        with self._lock:
            self._runner = runner
            if self._abort_reason is not None:
                runner.abort(self._abort_reason)
        return runner.run(start_index=start_index, metadata=metadata)

    def _work(self, job) -> None:
        try:
            result = job(self._execute)
        except BaseException as exc:  # shown by the window, on its thread
            result = exc
        self._done.emit(result)

    def _on_done(self, result) -> None:
        self._thread.join()
        self.finished.emit(result)

    # -- the operator's requests (GUI thread) ------------------------------------------------
    def pause(self) -> None:
        """Raises RunStateError if the run cannot pause now (message says why): also while
        no sweep runs, and during a multisine (it can be aborted, not paused)."""
        with self._lock:
            if self._runner is None:
                raise RunStateError("no sweep", "pause", "nothing to pause: no sweep runs now")
            self._runner.pause()

    def resume(self) -> None:
        with self._lock:
            if self._runner is not None:
                self._runner.resume()

    def abort(self, reason: str) -> None:
        """Stop the sweep before its next record (never refused)."""
        with self._lock:
            self._abort_reason = reason
            if self._runner is not None:
                self._runner.abort(reason)

    @property
    def abort_reason(self) -> str | None:
        """Why the operator asked the job to stop (None: not asked), for a job without a
        runner (a press cycle) to check between its steps."""
        with self._lock:
            return self._abort_reason

    def wait(self, timeout_s: float) -> bool:
        """Block until the job's thread ended (at most ``timeout_s``); True if it did."""
        if self._thread is not None:
            self._thread.join(timeout_s)
        return not self.running


def toggle_pause(target, paused: bool) -> tuple[bool, str]:
    """Ask ``target`` (a runner or a :class:`SweepWorker`) to resume if ``paused``, else to
    pause; returns the paused state now and the refusal's message ("" if accepted)."""
    try:
        if paused:
            target.resume()
        else:
            target.pause()
    except RunStateError as exc:  # the run ended or is stopping as the button was pressed
        return paused, f"error: {exc}"
    return not paused, ""
