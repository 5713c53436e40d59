"""Time sources of a run: the wall clock, or the simulator's virtual time.

Both have ``now() -> s``, ``sleep(dt) -> s`` (the time after the wait), ``mark()`` and
``settle(mark, duration_s) -> s``: wait until ``duration_s`` has passed since ``mark()``,
counting the time the runner spent on I/O in between, and return the time then. The
runner never calls ``time.sleep`` itself, so the same loop runs a real rig, the emulators
in real time (RealClock) and the emulators in fast mode, where SimulatedClock advances
the simulator's virtual clock over its control port instead of sleeping.
"""

from __future__ import annotations

import time

from effmass.app.errors import PlanError
from effmass.common.checks import non_negative


def _duration(dt: float) -> float:
    return non_negative(dt, "wait", PlanError, unit="s")


class RealClock:
    """Monotonic wall time in s since the clock was made."""

    #: Instruments act on a write at once in real time; nothing to synchronise.
    virtual = False

    def __init__(self) -> None:
        self._start = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._start

    def sleep(self, dt: float) -> float:
        time.sleep(_duration(dt))
        return self.now()

    def mark(self) -> float:
        return self.now()

    def settle(self, mark: float, duration_s: float) -> float:
        remaining = mark + _duration(duration_s) - self.now()
        return self.sleep(remaining) if remaining > 0 else self.now()

    def close(self) -> None:
        """Nothing to release (symmetry with SimulatedClock)."""


class SimulatedClock:
    """The simulator's virtual time, advanced over its control port.

    In fast mode the virtual time moves through records and instrument exchanges (the
    emulators charge their timing profile there, simulators/timing.py) and through this
    clock. :meth:`mark` reads the time at a drive change; :meth:`settle` waits until the
    duration has passed since then, so instrument I/O after the change (the previous
    record's transfer) counts as settling, as it does in real time.

    ``virtual`` is True: a write to an emulator (a generator ``FREQ``) takes effect at the
    virtual time at which the emulator's thread handles it, so before advancing the time
    the runner must make sure the write was handled (``*OPC?``), or the change could land
    after the settle wait, even inside the next record.

    Parameters
    ----------
    control : time source
        The simulator's control-port client (``simulators.control.ControlClient``): ``now()``,
        ``advance(dt) -> s``, ``until(t) -> s`` and ``close()``. The composition root
        (``app.commands.wiring``) makes it, so acquisition never imports the simulators;
        this clock closes it.
    """

    virtual = True

    def __init__(self, control) -> None:
        self._client = control

    def now(self) -> float:
        return self._client.now()

    def sleep(self, dt: float) -> float:
        return self._client.advance(_duration(dt))

    def mark(self) -> float:
        return self._client.now()

    def settle(self, mark: float, duration_s: float) -> float:
        return self._client.until(mark + _duration(duration_s))

    def close(self) -> None:
        self._client.close()

    def __enter__(self) -> SimulatedClock:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
