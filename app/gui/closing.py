"""Closing a window whose sweep was just aborted: it goes away only once the rig is safe.

Both windows that run sweeps (the operator's window and the ``sweep --gui`` live view) abort
the sweep when they are closed and wait, bounded, for the runner's safe path (ramp down,
output off, points kept). If that takes longer, the window stays open and says so: a closed
window must never leave the shaker driving with nobody watching.
"""

from __future__ import annotations

from collections.abc import Callable


def stopped_in_time(window, event, wait: Callable[[float], bool]) -> bool:
    """Wait up to ``window.stop_timeout_s`` with ``wait(timeout_s) -> stopped``; True if the
    sweep stopped. Otherwise ``event`` (the close) is ignored and the window's status line
    (``window.run_status``, shown by ``window._update_status()``) says it is still stopping."""
    if wait(window.stop_timeout_s):
        return True
    window.run_status = (f"still stopping after {window.stop_timeout_s:g} s (an instrument "
                         "not answering?); close again to keep waiting")
    window._update_status()
    event.ignore()
    return False
