"""Executes a stepped-sine plan on a rig and emits events (the sweep "run engine").

One mechanism serves everything: the runner walks the plan's steps, subscribers receive
the events on a dispatch thread (storage, live views, progress), and pause, resume,
abort, resume-after-crash (``run(start_index=k)``), real and simulated instruments all go
through the same loop. Whatever ends a run (completion, abort, an instrument that stops
answering, Ctrl-C) passes one ``finally`` that ramps the shaker down and switches the
output off.

Per step k (frequency f_k):

1. wait until the drive has been steady for ``settle_s(f_k)`` less the scope's trigger
   wait (time already spent on I/O since the last change counts; with virtual time the
   generator is first asked ``*OPC?`` so that its last write is in effect before the
   time moves);
2. ``digitize`` one record (whole cycles, or on the ``record_quantum`` grid);
3. move the generator to f_{k+1} at once (phase-continuous single write), so step k+1
   settles while step k's record is fetched and fitted (with adaptive settle, after a
   point that needed re-recording, the generator moves only once record k is judged);
4. fit F, a1, a2 (and the drive monitor) in one least-squares solve, ``M = F/a - M_c``;
5. on overload: range up, go back to f_k, settle and measure again; the same for a
   level outside the alarm window. With adaptive settle a record whose two halves
   disagree is recorded again (the drive stays steady) up to ``settle_max_s``.
   Retries are bounded; a level still beyond the abort window aborts.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from effmass.app.errors import LevelAlarm, MeasurementError, PlanError, SubscriberFailed, SweepAborted
from effmass.app.estimation import effective_mass, fit_halves, fit_sines
from effmass.app.events import (
    CHANNELS,
    EventBus,
    LogMessage,
    PointMeasured,
    PointQuality,
    RunPaused,
    RunResumed,
    RunStart,
    RunStop,
)
from effmass.app.level_control import ABORT, ALARM, level_step
from effmass.app.plan import FrequencyPlan, SweepSettings, check_plan
from effmass.drivers.digitizer import RANGE_V, next_range_125

_perf = time.perf_counter


@dataclass
class StepTiming:
    """Where a run's wall time went, s (perf_counter), summed over every record taken.

    ``waiting_s``: settle waits; ``record_s``: ``digitize`` calls (record time plus the
    instrument's own overhead); ``signal_s``: the records' own length (points x dt);
    ``io_s``: every other instrument and clock call; ``software_s``: the rest of the
    run's wall time, i.e. the runner's own work (fits, level control, events, loop).
    """

    records: int = 0
    waiting_s: float = 0.0
    record_s: float = 0.0
    signal_s: float = 0.0
    io_s: float = 0.0
    software_s: float = 0.0


@dataclass(frozen=True)
class RunSummary:
    """How a run ended: ``status`` "completed" or "aborted" (a failed run raises)."""

    run_id: str
    status: str
    reason: str
    n_points: int
    wall_s: float
    timing: StepTiming


@dataclass
class _Attempt:
    """One record at one frequency and what the runner made of it."""

    point: PointMeasured
    level_status: str
    next_drive_vpp: float
    retry_drive_vpp: float
    overloaded: tuple[str, ...]
    unsettled: bool
    peak_v: dict[str, float]


def cup_mass_table(cup_mass, frequencies_hz: np.ndarray) -> np.ndarray:
    """Cup mass ``M_c`` in kg at each plan frequency.

    Parameters
    ----------
    cup_mass : float, callable or array_like
        A constant, a function of frequency in Hz, or one value per plan point.
    frequencies_hz : ndarray
        The plan's frequencies.

    Raises
    ------
    PlanError
        Wrong length, not finite or negative.
    """
    if callable(cup_mass):
        values = np.asarray(cup_mass(frequencies_hz), dtype=float)
    else:
        values = np.asarray(cup_mass, dtype=float)
    values = np.broadcast_to(values, frequencies_hz.shape) if values.ndim == 0 else values
    if values.shape != frequencies_hz.shape:
        raise PlanError(f"the cup mass table has {values.size} values for {frequencies_hz.size} "
                        "plan points; give one per point, a function of frequency or a constant")
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise PlanError("the cup mass must be finite and non-negative (kg); "
                        "re-run the cup-mass calibration")
    return np.array(values, dtype=float)


class SweepRunner:
    """Run a stepped-sine plan on a rig.

    Parameters
    ----------
    rig : app.rig.Rig (or anything with the same attributes)
        ``shaker``, ``digitizer``, ``sensors``, ``channels`` (role -> scope channel),
        ``limits()`` and ``identities()``.
    plan : FrequencyPlan
    settings : SweepSettings
    cup_mass : float, callable or array_like
        ``M_c`` in kg: constant, function of frequency (Hz) or one value per plan point.
    clock : RealClock or SimulatedClock
        Time source for settle waits (simulated time on the fast simulated rig).
    subscribers : iterable of callables
        Receive every event, on the dispatch thread.
    calibrations : mapping
        Calibration records for the run metadata (cup mass, sensors, press).
    """

    def __init__(self, rig, plan: FrequencyPlan, settings: SweepSettings, *, cup_mass,
                 clock, subscribers: Iterable[Callable] = (), calibrations: Mapping | None = None):
        self.rig = rig
        self.plan = plan
        self.settings = settings
        self.clock = clock
        self.subscribers = list(subscribers)
        self.calibrations = dict(calibrations or {})
        self._f = plan.frequencies()
        self._cup_mass = cup_mass_table(cup_mass, self._f)
        self._lock = threading.Lock()
        self._pause = threading.Event()
        self._wake = threading.Event()
        self._abort_reason: str | None = None
        self._changed_at = None
        self._steady_s = 0.0
        self.timing = StepTiming()

    # -- operator controls (any thread) ---------------------------------------------------

    def pause(self) -> None:
        """Pause before the next step: the shaker ramps down until :meth:`resume`."""
        self._pause.set()

    def resume(self) -> None:
        """Continue a paused run at the step it stopped before."""
        self._pause.clear()
        self._wake.set()

    def abort(self, reason: str = "aborted by the operator") -> None:
        """Stop the run before the next record; the shaker is ramped down and switched off."""
        with self._lock:
            if self._abort_reason is None:
                self._abort_reason = reason
        self._wake.set()

    # -- the run ----------------------------------------------------------------------------

    def run(self, start_index: int = 0, metadata: Mapping | None = None) -> RunSummary:
        """Execute the plan from ``start_index`` (resume after a crash) to the end.

        Returns
        -------
        RunSummary
            Status "completed" or "aborted" (operator abort, Ctrl-C excepted, or level alarm).

        Raises
        ------
        PlanError
            The plan fails the dry check against the rig's limits (nothing was driven).
        InstrumentError, EffmassError
            An instrument stopped answering or refused a command, or a subscriber failed:
            a RunStop("failed") was emitted first, and every point measured so far.
        KeyboardInterrupt
            After the shaker is safe and a RunStop("aborted") was emitted.
        """
        n = self.plan.n_points
        if not 0 <= int(start_index) < n:
            raise PlanError(f"start_index {start_index} is outside the plan's 0..{n - 1}; "
                            "resume at the first point not yet stored")
        limits = self.rig.limits()
        if limits.moving_mass_kg is None:  # the cup alone bounds the force from below
            limits = replace(limits, moving_mass_kg=float(self._cup_mass.max()))
        check_plan(self.plan, self.settings, limits)
        run_id = uuid.uuid4().hex
        t_wall = _perf()
        self.timing = StepTiming()
        stop = RunStop("failed", "", 0)
        with EventBus(self.subscribers) as bus:
            bus.publish(RunStart(run_id, self.plan, self.settings, dict(metadata or {}),
                                 dict(self.rig.identities()), self.calibrations, int(start_index)))
            count = _Counter()
            try:
                self._sweep(int(start_index), bus, count)
                stop = RunStop("completed", "all points measured", count.n)
            except SweepAborted as exc:
                stop = RunStop("aborted", exc.reason, count.n)
            except KeyboardInterrupt:
                stop = RunStop("aborted", "interrupted by the operator (Ctrl-C)", count.n)
                raise
            except Exception as exc:
                stop = RunStop("failed", f"{type(exc).__name__}: {exc}", count.n)
                raise
            finally:
                wall = _perf() - t_wall
                tm = self.timing
                tm.software_s = wall - tm.waiting_s - tm.record_s - tm.io_s
                self.rig.safe()
                bus.publish(stop)
                # A paused or aborted run leaves no state behind for run(start_index=k).
                self._pause.clear()
                self._abort_reason = None
        return RunSummary(run_id, stop.status, stop.reason, stop.n_points, wall, self.timing)

    # -- internals ----------------------------------------------------------------------------

    def _check_abort(self) -> None:
        with self._lock:
            reason = self._abort_reason
        if reason is not None:
            raise SweepAborted(reason)

    def _io(self, call, *args):
        t = _perf()
        try:
            return call(*args)
        finally:
            self.timing.io_s += _perf() - t

    def _now(self) -> float:
        return self._io(self.clock.now)

    def _drive(self, frequency_hz: float, vpp: float) -> None:
        """Set the drive and restart the settle clock."""
        self._io(self.rig.shaker.set_drive, frequency_hz, vpp)
        self._changed_at = self.clock.mark()
        self._steady_s = 0.0

    def _sweep(self, start: int, bus: EventBus, count: _Counter) -> None:
        s = self.settings
        rig = self.rig
        roles = [r for r in CHANNELS if r in rig.channels and (s.monitor_drive or r != "drive")]
        scope_channels = [rig.channels[r] for r in roles]
        self._scale = np.array([rig.volts_per_unit[r] for r in roles], dtype=float)
        self._ranges = {r: s.initial_range_v for r in roles}
        for role in roles:
            self._io(rig.digitizer.setup_channel, rig.channels[role], self._ranges[role])
        drive = s.initial_drive_vpp
        self._check_abort()
        self._drive(float(self._f[start]), drive)
        t0_run = self._now()
        record = None
        # Adaptive settle near a sharp mode judges a record before stepping on, so that an
        # unsettled point is simply recorded again, without a jump back to f_k that would
        # excite a new transient; where the previous point settled at once it steps ahead.
        overlap = True
        k, retries, levelling = start, 0, True
        while k < len(self._f):
            self._check_abort()
            if self._pause.is_set():
                self._paused(k, bus, drive)
                levelling = True
            f = float(self._f[k])
            if record != s.record(f):
                record = s.record(f)
                self._io(rig.digitizer.set_record, record.duration_s, record.points)
            if self.clock.virtual:
                self._io(rig.shaker.generator.wait_complete)
            # The scope starts the record on the next sync edge, 0..1 cycle after it is
            # armed: arming one cycle early lets that wait count as settling (the record
            # starts after settle_s - 1 cycle at the least, settle_s - 1/2 on average).
            settle = max(float(s.settle_s(f)) - 1.0 / f, 0.0)
            t = _perf()
            t_record = self.clock.settle(self._changed_at, max(settle - self._steady_s, 0.0))
            self.timing.waiting_s += _perf() - t
            steady = max(settle, self._steady_s)
            t = _perf()
            rig.digitizer.digitize(scope_channels)
            self.timing.record_s += _perf() - t
            self.timing.records += 1
            f_next = float(self._f[k + 1]) if k + 1 < len(self._f) else None
            moved = overlap and f_next is not None
            if moved:
                self._drive(f_next, drive)
            capture = self._io(rig.digitizer.fetch, scope_channels)
            signal = capture.dt * len(capture.volts[scope_channels[0]])
            self.timing.signal_s += signal
            self._steady_s = 0.0 if moved else steady + signal
            attempt = self._evaluate(k, f, f_next, t_record - t0_run, capture, roles, drive,
                                     steady, retries)
            if self._needs_retry(attempt, retries, levelling, bus):
                retries += 1
                if moved or attempt.retry_drive_vpp != drive:
                    drive = attempt.retry_drive_vpp
                    self._drive(f, drive)
                continue
            bus.publish(attempt.point)
            count.n += 1
            if bus.failures:
                raise SubscriberFailed(f"a run listener failed: {bus.failures[0]!r}; the run was "
                                       "stopped so no data is lost unnoticed. Fix the listener "
                                       f"(storage?) and resume at index {k + 1}")
            if f_next is not None and (not moved or attempt.next_drive_vpp != drive):
                self._drive(f_next, attempt.next_drive_vpp)
            self._fit_ranges(attempt.peak_v)
            drive = attempt.next_drive_vpp
            overlap = not s.adaptive_settle or retries == 0
            k, retries, levelling = k + 1, 0, False

    def _paused(self, k: int, bus: EventBus, drive: float) -> None:
        self._io(self.rig.shaker.ramp_down)
        bus.publish(RunPaused(k))
        while self._pause.is_set():
            self._check_abort()
            self._wake.wait(0.05)
            self._wake.clear()
        self._check_abort()
        bus.publish(RunResumed(k))
        self._drive(float(self._f[k]), drive)

    def _needs_retry(self, attempt: _Attempt, retries: int, levelling: bool,
                     bus: EventBus) -> bool:
        s = self.settings
        k, f = attempt.point.index, attempt.point.frequency_hz
        q = attempt.point.quality
        if attempt.overloaded:
            grown = self._range_up(attempt.overloaded)
            if grown and retries < s.max_overload_retries:
                bus.publish(LogMessage("warning", f"point {k} ({f:g} Hz): overload on "
                                       f"{', '.join(attempt.overloaded)}; ranged up, measuring again"))
                return True
            bus.publish(LogMessage("warning", f"point {k} ({f:g} Hz): overload on "
                                   f"{', '.join(attempt.overloaded)} persists at range "
                                   f"{max(self._ranges.values()):g} V; point kept, flagged"))
        if attempt.level_status in (ALARM, ABORT):
            if retries < s.max_level_retries:
                if not levelling:
                    bus.publish(LogMessage("warning", f"point {k} ({f:g} Hz): level "
                                           f"{q.level_error_db:+.1f} dB off target; re-levelling"))
                return True
            if attempt.level_status == ABORT:
                raise LevelAlarm(f"level at {f:g} Hz is {q.level_error_db:+.1f} dB from the target "
                                 f"(abort window ±{s.abort_db:g} dB) at drive {q.drive_vpp:.3g} Vpp; "
                                 "check the accelerometers, the amplifier and max_drive_vpp")
            bus.publish(LogMessage("warning", f"point {k} ({f:g} Hz): level alarm "
                                   f"{q.level_error_db:+.1f} dB; point kept"))
        # Adaptive settle: record again while the drive has been steady under settle_max_s.
        return attempt.unsettled and q.settle_s + 2 * self.settings.measure_s(f) <= s.settle_max_s

    def _set_range(self, role: str, range_v: float) -> None:
        self._ranges[role] = range_v
        self._io(self.rig.digitizer.setup_channel, self.rig.channels[role], range_v)

    def _range_up(self, roles: tuple[str, ...]) -> bool:
        """A decade up per overload: a clipped record says little about the true peak, and
        :meth:`_fit_ranges` brings the range back down after the next good point."""
        grown = False
        for role in roles:
            new = min(10.0 * self._ranges[role], self.settings.max_range_v)
            if new > self._ranges[role]:
                self._set_range(role, new)
                grown = True
        return grown

    def _fit_ranges(self, peak_v: Mapping[str, float]) -> None:
        """Follow the signals with the 1-2-5 ranges: resolution without clipping.

        A channel moves up as soon as its peak needs more than 80 % of half the range and
        down only when it would fit a range 2.5 times smaller, so ranges do not toggle.
        """
        for role, peak in peak_v.items():
            need = max(2.5 * peak, RANGE_V[0])
            target = min(next_range_125(need / (1 + 1e-9)), self.settings.max_range_v)
            current = self._ranges[role]
            if target > current or need < 0.4 * current:
                if target != current:
                    self._set_range(role, target)

    def _evaluate(self, k, f, f_next, t_record, capture, roles, drive, waited,
                  retries) -> _Attempt:
        volts = np.stack([np.asarray(capture.volts[self.rig.channels[r]], float) for r in roles])
        fit = fit_sines(volts, capture.dt, f)
        scale = self._scale
        phasor = dict(zip(roles, fit.amplitude / scale))
        std = dict(zip(roles, fit.amplitude_std / scale))
        est = effective_mass(phasor["force"], phasor["accel1"], phasor["accel2"],
                             float(self._cup_mass[k]), std["force"], std["accel1"], std["accel2"])
        self.rig.shaker.check_response(f, est.acceleration, phasor["force"])
        lvl = level_step(self.settings, drive, abs(est.acceleration), f, f_next)
        overloaded = tuple(r for r in roles if capture.overload.get(self.rig.channels[r], False))
        ratio = phasor["accel2"] / phasor["accel1"] if phasor["accel1"] != 0 else complex("nan")
        quality = PointQuality(
            snr_db=dict(zip(roles, map(float, fit.snr_db))),
            thd=dict(zip(roles, map(float, fit.thd))),
            overload={r: r in overloaded for r in roles},
            accel_ratio=float(abs(ratio)), accel_phase_rad=float(np.angle(ratio)),
            drive_vpp=float(drive), level_error_db=float(lvl.error_db), retries=retries,
            settle_s=float(waited))
        point = PointMeasured(k, f, float(t_record), complex(phasor["force"]),
                              complex(phasor["accel1"]), complex(phasor["accel2"]),
                              complex(phasor.get("drive", 0j)), est.mass, est.mass_std, quality)
        unsettled = self.settings.adaptive_settle and _halves_disagree(
            volts, capture.dt, f, scale, float(self._cup_mass[k]), self.settings.settle_tolerance)
        peak = np.abs(fit.harmonics).sum(axis=1)
        again = level_step(self.settings, drive, abs(est.acceleration), f).drive_vpp
        return _Attempt(point, lvl.status, lvl.drive_vpp, again, overloaded, unsettled,
                        dict(zip(roles, map(float, peak))))


@dataclass
class _Counter:
    n: int = 0


def _halves_disagree(volts: np.ndarray, dt: float, f: float, scale: np.ndarray, cup_mass: float,
                     tolerance: float) -> bool:
    """Adaptive settle: do the two halves of a record give different masses?

    They agree when ``|M_a - M_b|`` is within ``tolerance |M|`` or twice the standard error
    of the difference (noise alone then re-records about 2 % of settled points).
    """
    try:
        halves = fit_halves(volts, dt, f)
    except MeasurementError:
        return False  # too short to split: the cycle and time settle rules decide alone
    masses = []
    for fit in halves:
        x, s = fit.amplitude / scale, fit.amplitude_std / scale
        masses.append(effective_mass(x[0], x[1], x[2], cup_mass, s[0], s[1], s[2]))
    a, b = masses
    diff = abs(a.mass - b.mass)
    return diff > max(tolerance * abs(a.mass + b.mass) / 2, 2 * np.hypot(a.mass_std, b.mass_std))
