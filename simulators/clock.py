"""Simulated time shared by the plant and the emulators.

Real mode follows the wall clock, so a rehearsal takes as long as the real experiment.
Fast mode keeps a virtual time that moves only when someone advances it (the digitizer for
each record, the runner's clock over the control port for settle waits); the plant computes
its signals from these time stamps, so transients decay exactly as in real time while a
1490-point sweep runs in seconds.
"""

from __future__ import annotations

import threading
import time

from effmass.common.checks import finite, non_negative
from effmass.simulators.errors import SimulatorError


class SimClock:
    """Seconds of simulated time since the clock was made.

    Parameters
    ----------
    fast : bool
        True for virtual time (advances only through `advance` / `sleep_until`),
        False for monotonic wall time (advancing sleeps).
    """

    def __init__(self, fast: bool) -> None:
        self.fast = bool(fast)
        self._lock = threading.Lock()
        self._virtual_s = 0.0
        self._start = time.monotonic()

    def now(self) -> float:
        """Return the current simulated time in s."""
        if self.fast:
            with self._lock:
                return self._virtual_s
        return time.monotonic() - self._start

    def advance(self, dt: float) -> float:
        """Let ``dt`` seconds of simulated time pass and return the new time in s.

        Fast mode adds ``dt`` to the virtual time (thread-safe); real mode sleeps ``dt``.
        """
        dt = _duration(dt)
        if self.fast:
            with self._lock:
                self._virtual_s += dt
                return self._virtual_s
        time.sleep(dt)
        return self.now()

    def sleep_until(self, t: float) -> float:
        """Wait until simulated time ``t`` (s) and return the time then (never earlier than now)."""
        t = finite(t, "wait until t", SimulatorError, unit="s")
        if self.fast:
            with self._lock:
                self._virtual_s = max(self._virtual_s, float(t))
                return self._virtual_s
        remaining = t - self.now()
        if remaining > 0:
            time.sleep(remaining)
        return self.now()


def _duration(dt: float) -> float:
    return non_negative(dt, "simulated time step", SimulatorError, unit="s")
