"""The state of a sweep run and the requests it accepts, as an explicit transition table.

The operator (CLI, live view, a signal handler) asks for pause, resume and abort from any
thread; the runner reports start, the pause it reached and the end. :func:`transition`
looks each request up in :data:`TRANSITIONS` and refuses one the state does not allow with
a :class:`~app.errors.RunStateError` that says what can be done instead; before, a resume
was accepted in any state. :class:`RunControl` holds the state for the two threads.

Two rules keep the shaker safe. Abort is refused nowhere: after the end it changes nothing
(the shaker is already safe), and before the first start it cancels the run about to
start, which then stops before it drives (an abort racing a window's start is not lost).
A pause the runner has not reached yet can be withdrawn by resume.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from enum import Enum
from types import MappingProxyType

from effmass.app.errors import RunStateError


class RunState(Enum):
    """Where a runner stands."""

    READY = "ready"             # no run yet
    CANCELLED = "cancelled"     # aborted before the first start: that run stops at once
    RUNNING = "running"
    PAUSING = "pausing"         # pause requested; the runner stops before its next point
    PAUSED = "paused"           # shaker ramped down, waiting for resume or abort
    STOPPING = "stopping"       # abort requested; the runner stops before its next record
    COMPLETED = "completed"
    ABORTED = "aborted"
    FAILED = "failed"


class Request(Enum):
    """What is asked of a run: the operator's requests and the runner's own reports."""

    START = "start"             # runner: a run begins
    PAUSE = "pause"             # operator
    RESUME = "resume"           # operator
    ABORT = "abort"             # operator (or a signal handler, a closed window)
    HOLD = "hold"               # runner: reached the pause, shaker ramped down
    COMPLETE = "complete"       # runner: every point measured
    STOP = "stop"               # runner: stopped on an abort (or Ctrl-C)
    FAIL = "fail"               # runner: an error ended the run


R, Q = RunState, Request
_IN_PROGRESS = (R.RUNNING, R.PAUSING, R.PAUSED, R.STOPPING)
_ENDED = (R.COMPLETED, R.ABORTED, R.FAILED)

#: ``(state, request) -> next state``; a pair not listed is refused.
TRANSITIONS: Mapping[tuple[RunState, Request], RunState] = MappingProxyType({
    (R.READY, Q.START): R.RUNNING,
    (R.READY, Q.ABORT): R.CANCELLED,
    (R.CANCELLED, Q.START): R.STOPPING,
    (R.CANCELLED, Q.ABORT): R.CANCELLED,
    (R.RUNNING, Q.PAUSE): R.PAUSING,
    (R.PAUSING, Q.RESUME): R.RUNNING,       # withdrawn before the runner reached it
    (R.PAUSING, Q.HOLD): R.PAUSED,
    (R.PAUSED, Q.RESUME): R.RUNNING,
    **{(state, Q.ABORT): R.STOPPING for state in _IN_PROGRESS},  # STOPPING keeps the first reason
    # A pause or an abort asked after the last record comes too late: the run completes.
    **{(state, Q.COMPLETE): R.COMPLETED for state in (R.RUNNING, R.PAUSING, R.STOPPING)},
    **{(state, Q.STOP): R.ABORTED for state in _IN_PROGRESS},    # Ctrl-C while paused, too
    **{(state, Q.FAIL): R.FAILED for state in _IN_PROGRESS},
    **{(end, Q.START): R.RUNNING for end in _ENDED},
    **{(end, Q.ABORT): end for end in _ENDED},
})

#: What each state allows, for the message of a refused request.
_HINTS = {
    R.READY: "no run has started; start one first",
    R.CANCELLED: "it was aborted before it started and stops as soon as it starts",
    R.RUNNING: "it is running; pause or abort it",
    R.PAUSING: "a pause is pending before the next point; resume or abort it",
    R.PAUSED: "it is paused already; resume or abort it",
    R.STOPPING: "it is stopping after an abort; wait for it to end",
    R.COMPLETED: "it has completed; start a new run",
    R.ABORTED: "it was aborted; start it again at the first point not stored (resume)",
    R.FAILED: "it failed; fix the cause and start it again at the first point not stored (resume)",
}

#: The runner's reports for each end status of a run (``RunStop.status``).
END_REQUESTS = MappingProxyType({"completed": Q.COMPLETE, "aborted": Q.STOP, "failed": Q.FAIL})


def transition(state: RunState, request: Request) -> RunState:
    """The state after ``request``.

    Raises
    ------
    RunStateError
        ``state`` does not allow ``request``; the message says what it allows.
    """
    try:
        return TRANSITIONS[state, request]
    except KeyError:
        raise RunStateError(state.value, request.value,
                            f"cannot {request.value} the run: {_HINTS[state]}") from None


class RunControl:
    """The run state shared by the runner's thread and the operator's.

    Every request goes through :func:`transition` under one re-entrant lock, so a signal
    handler on the runner's own thread may request an abort while the runner holds it.
    """

    def __init__(self):
        self._cond = threading.Condition(threading.RLock())
        self._state = RunState.READY
        self._reason = ""

    @property
    def state(self) -> RunState:
        return self._state

    @property
    def reason(self) -> str:
        """Why the run was aborted (the first abort's reason), else ""."""
        return self._reason

    def request(self, request: Request, reason: str = "") -> RunState:
        """Apply ``request`` (``reason``: an abort's); returns the new state.

        Raises
        ------
        RunStateError
            The present state does not allow it (nothing changes).
        """
        with self._cond:
            old = self._state
            new = transition(old, request)
            if request is Request.START and new is RunState.RUNNING:
                self._reason = ""
            elif request is Request.ABORT and new is not old:
                self._reason = reason
            self._state = new
            self._cond.notify_all()
            return new

    def checkpoint(self) -> RunState:
        """The runner between points: takes a pending pause (PAUSING becomes PAUSED) and
        returns the state it acts on (RUNNING, PAUSED or STOPPING)."""
        with self._cond:
            if self._state is RunState.PAUSING:
                return self.request(Request.HOLD)
            return self._state

    def wait_while_paused(self, timeout_s: float | None = None) -> RunState:
        """Block while PAUSED (at most ``timeout_s``); returns the state then."""
        with self._cond:
            self._cond.wait_for(lambda: self._state is not RunState.PAUSED, timeout_s)
            return self._state
