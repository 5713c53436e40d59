"""How often a window redraws: at the display rate it asks for, slower when drawing is costly.

The runner and, on the simulated rig, the emulators share the interpreter (GIL) and the cores
with the GUI thread, so the GUI thread's own CPU time per frame sets the pace: a sweep bound
by the interpreter (the simulated rig in fast mode) is slowed by about the share of time the
GUI thread holds it, which :data:`GUI_CPU_SHARE` bounds (docs/bench/gui.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from PySide6.QtCore import QTimer

#: Highest fraction of wall time the GUI thread may spend on events, redraws and painting
#: (the window may slow a sweep by at most 5 %).
GUI_CPU_SHARE = 0.04
#: Slowest pace: the status line still moves once a second.
MAX_INTERVAL_S = 1.0


class RedrawPacer:
    """A timer calling ``draw()``, its interval set after each frame from the GUI thread's
    CPU time since the previous one (at least ``min_interval_s``, at most 1 s).

    Attributes
    ----------
    timer : QTimer
    """

    def __init__(self, parent, min_interval_s: float, draw: Callable[[], None]):
        self.min_interval_s = min_interval_s
        self._draw = draw
        self.timer = QTimer(parent)
        self.timer.setInterval(max(int(1000 * min_interval_s), 1))
        self.timer.timeout.connect(self.tick)
        self._cpu = time.thread_time()

    def start(self) -> None:
        self._cpu = time.thread_time()
        self.timer.start()

    def stop(self) -> None:
        self.timer.stop()

    def tick(self) -> None:
        """Draw one frame and set the interval until the next."""
        self._draw()
        cpu = time.thread_time()
        frame_s, self._cpu = cpu - self._cpu, cpu
        interval = min(max(frame_s / GUI_CPU_SHARE, self.min_interval_s), MAX_INTERVAL_S)
        self.timer.setInterval(max(int(1000 * interval), 1))
