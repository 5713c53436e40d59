"""Events a sweep run emits; storage, live views and progress subscribe to them.

All are frozen dataclasses in SI units. Complex amplitudes follow the project's phasor
convention ``x(t) = Re(X) cos(wt) + Im(X) sin(wt)`` (docs/ARCHITECTURE.md). Per-channel
quality figures are mappings keyed by the names in :data:`app.channels.SIGNAL_ROLES`.

A subscriber is any callable taking one event. The runner calls it on a dispatch thread
(see :class:`EventBus`), so a slow listener never stalls acquisition.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from effmass.app.plan import FrequencyPlan, SweepSettings

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PointQuality:
    """How trustworthy one point is.

    ``snr_db``, ``thd`` (ratio, harmonics 2..5 over the fundamental) and ``overload`` are
    per channel. ``accel_ratio`` and ``accel_phase_rad`` compare the two accelerometers
    (|a2/a1| and arg(a2/a1): rocking of the cup shows up here). ``drive_vpp`` is the
    generator amplitude, ``level_error_db`` the control channel's error against the
    target, ``retries`` the re-measurements (overload or level) and ``settle_s`` the time
    waited since the last drive change before the record started.
    """

    snr_db: Mapping[str, float]
    thd: Mapping[str, float]
    overload: Mapping[str, bool]
    accel_ratio: float
    accel_phase_rad: float
    drive_vpp: float
    level_error_db: float
    retries: int
    settle_s: float


@dataclass(frozen=True)
class RunStart:
    """A run begins (or resumes after a crash at ``resume_index``)."""

    run_id: str
    plan: FrequencyPlan
    settings: SweepSettings
    metadata: Mapping[str, object]
    instruments: Mapping[str, str]
    calibrations: Mapping[str, object]
    resume_index: int = 0


@dataclass(frozen=True)
class PointMeasured:
    """One measured frequency of the plan.

    ``force`` in N, ``accel1``/``accel2`` in m/s^2, ``drive`` in V (0 if not monitored),
    all complex amplitudes; ``mass = F/a - M_c`` in kg with ``a = (a1 + a2)/2`` (paper
    Eq. meff) and ``mass_std`` its standard error in kg (``sqrt(E|dM|^2)``, from the fit
    residuals); ``time_s`` is the run time at the start of the record.
    """

    index: int
    frequency_hz: float
    time_s: float
    force: complex
    accel1: complex
    accel2: complex
    drive: complex
    mass: complex
    mass_std: float
    quality: PointQuality


@dataclass(frozen=True)
class StepRecord:
    """The raw record point ``index`` was measured from (published right after its point).

    ``volts`` maps each recorded signal role to its samples in V at the scope (conditioner
    output), ``dt`` is the sample interval in s. For views of the raw channels; the run file
    stores the record only when asked to.
    """

    index: int
    dt: float
    volts: Mapping[str, object]


@dataclass(frozen=True)
class RunPaused:
    """The operator paused the run; the shaker is ramped down while paused."""

    index: int


@dataclass(frozen=True)
class RunResumed:
    """The run continues at plan index ``index``."""

    index: int


@dataclass(frozen=True)
class BlockMeasured:
    """Every point of plan indices ``start .. stop - 1`` has been published (block
    acquisition); the runner waits until the subscribers have taken them (the run file has
    flushed them) before it measures the next block."""

    start: int
    stop: int


@dataclass(frozen=True)
class RunStop:
    """The run ended: ``status`` is "completed", "aborted" or "failed"."""

    status: str
    reason: str
    n_points: int


@dataclass(frozen=True)
class LogMessage:
    """Something an operator should see (``level``: "info", "warning" or "error")."""

    level: str
    text: str


Event = (RunStart | PointMeasured | StepRecord | BlockMeasured | RunPaused | RunResumed | RunStop
         | LogMessage)


@dataclass
class EventBus:
    """Delivers events to subscribers on its own thread, in order.

    ``publish`` never blocks on a subscriber. A subscriber with an ``idle()`` method has it
    called whenever the queue has run empty, so a writer can store what it buffered while
    events were arriving faster than it could write them one by one. An exception in a
    subscriber is kept in
    :attr:`failures` and that subscriber receives nothing more; the runner checks
    :attr:`failures` after every point and fails the run, so a broken listener (a full
    disk under the run file) is neither fatal to the dispatch thread nor silently ignored.
    """

    subscribers: Iterable[Callable[[Event], None]] = ()
    #: How long :meth:`close` waits for the subscribers to take the queued events, s.
    close_timeout_s: float = 60.0
    _queue: queue.SimpleQueue = field(default_factory=queue.SimpleQueue, init=False)
    _thread: threading.Thread | None = field(default=None, init=False)
    _failed: dict = field(default_factory=dict, init=False)

    def __post_init__(self):
        self.subscribers = list(self.subscribers)

    def __enter__(self) -> EventBus:
        self._thread = threading.Thread(target=self._dispatch, name="effmass-events", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def publish(self, event: Event) -> None:
        self._queue.put(event)

    def close(self) -> None:
        """Drain every queued event to the subscribers, then stop the thread.

        Bounded by ``close_timeout_s``: a subscriber still busy then (a writer stuck on a
        dead disk) is left to its daemon thread and reported in :attr:`failures`; the
        events it had not taken are lost to it, as they would be to a crash.
        """
        if self._thread is not None:
            thread, self._thread = self._thread, None
            self._queue.put(None)
            thread.join(self.close_timeout_s)
            if thread.is_alive():
                self._failed[-1] = TimeoutError(
                    f"the run's listeners did not take their last events within "
                    f"{self.close_timeout_s:g} s (a writer stuck on its disk?)")
                log.error("%s", self._failed[-1])

    def drain(self, timeout_s: float) -> bool:
        """Wait until every event published so far has been delivered to the subscribers;
        False if that took longer than ``timeout_s``."""
        if self._thread is None:
            return True
        delivered = threading.Event()
        self._queue.put(delivered)
        return delivered.wait(timeout_s)

    @property
    def failures(self) -> list[Exception]:
        """Exceptions raised by subscribers so far, one per failed subscriber."""
        return list(self._failed.values())

    def _dispatch(self) -> None:
        idle = [getattr(s, "idle", None) for s in self.subscribers]
        while (event := self._queue.get()) is not None:
            if isinstance(event, threading.Event):  # a drain() marker
                event.set()
                continue
            self._deliver(self.subscribers, event)
            if self._queue.empty():
                self._deliver(idle)

    def _deliver(self, calls, *event) -> None:
        for i, call in enumerate(calls):
            if call is None or i in self._failed:
                continue
            try:
                call(*event)
            except Exception as exc:  # a listener's bug must not stop acquisition
                self._failed[i] = exc
