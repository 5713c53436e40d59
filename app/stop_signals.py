"""SIGTERM and SIGHUP take the same safe path as Ctrl-C; a second signal cannot break it.

``kill PID``, a logout, a system shutdown or a closed terminal send SIGTERM or SIGHUP, whose
default action ends the process on the spot with the shaker still driven. Inside
:func:`stopping_on_signals` the first SIGINT, SIGTERM or SIGHUP raises :class:`Interrupted`
(a ``KeyboardInterrupt``) in the main thread, so the runner's ``finally`` ramps the shaker
down, switches the output off and closes the run file with its points, as for Ctrl-C. Further
signals are only acknowledged on stderr: interrupting the safe path itself would leave the
output on or the run file ``running``; every wait in that path is bounded, and SIGKILL stays
for a process that no longer reacts (then the watchdog switches the output off).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """The process was asked to stop by ``signum``; ``exit_code`` is 128 + signum."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.name = signal.Signals(signum).name
        self.exit_code = 128 + signum



def interrupted_by(exc: KeyboardInterrupt) -> str:
    """How a run or command that ``exc`` stopped says so: "interrupted (Ctrl-C)", or the
    signal's name for SIGTERM and SIGHUP."""
    by = getattr(exc, "name", "SIGINT")
    return f"interrupted ({'Ctrl-C' if by == 'SIGINT' else by})"


_NOTE = (b"effmass: already stopping - the output is being switched off and the measured "
         b"points saved; wait for the final line\n")

# One process-wide state: the handlers and the shields of the safe path share it.
_state = {"signum": None, "raised": False, "depth": 0}


def _raise_once(signum: int) -> None:
    _state["raised"] = True
    raise Interrupted(signum)


def _handler(signum, frame) -> None:
    if _state["signum"] is None:
        _state["signum"] = signum
        if _state["depth"] == 0:
            _raise_once(signum)
    os.write(2, _NOTE)


@contextlib.contextmanager
def shielded() -> Iterator[None]:
    """A section no stop signal may interrupt (the safe path); a signal that arrived
    meanwhile is raised at its end, unless the process is stopping on an error already."""
    _state["depth"] += 1
    failing = False
    try:
        yield
    except BaseException:
        failing = True
        raise
    finally:
        _state["depth"] -= 1
        if (_state["depth"] == 0 and _state["signum"] is not None and not _state["raised"]):
            if failing:
                _state["raised"] = True  # already stopping: the error tells why
            else:
                _raise_once(_state["signum"])


def received() -> int | None:
    """The first stop signal received inside :func:`stopping_on_signals` (None if none)."""
    return _state["signum"] or None


@contextlib.contextmanager
def stopping_on_signals(restore: bool = True) -> Iterator[None]:
    """Install the handlers for the block (main thread only; elsewhere nothing changes).

    Parameters
    ----------
    restore : bool
        Put the previous handlers back at the end (a caller that goes on). The program
        itself passes False: a signal arriving while it exits is then ignored, not a
        KeyboardInterrupt at shutdown or a kill with the default action.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _state.update(signum=None, raised=False, depth=0)
    previous = {signum: signal.signal(signum, _handler) for signum in SIGNALS}
    try:
        yield
    finally:
        if _state["signum"] is None:
            _state.update(signum=0, raised=True)  # from here on: acknowledge only
        for signum, action in previous.items():
            # Python puts its own handlers back to the default action while it shuts down, so
            # the program ignores stop signals from here: its command has ended.
            signal.signal(signum, action if restore else signal.SIG_IGN)
