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

What to do after each record (steps 3 and 5: range up, re-level, record again, advance,
abort) is decided by the pure functions of :mod:`app.step_policy`; this module does the
I/O, the timing and the events.
"""

from __future__ import annotations

import bisect
import time
import uuid
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from effmass.app.blocks import ARM_ALLOWANCE_S, LIST_START_DELAY_S, Block, blocks_for
from effmass.app.channels import SIGNAL_ROLES
from effmass.app.errors import LevelAlarm, MeasurementError, PlanError, SubscriberFailed, SweepAborted
from effmass.app.estimation import effective_mass, fit_halves, fit_sines
from effmass.app.events import (
    EventBus,
    LogMessage,
    PointMeasured,
    PointQuality,
    RunPaused,
    RunResumed,
    RunStart,
    RunStop,
)
from effmass.app.level_control import level_step
from effmass.app.plan import FrequencyPlan, SweepSettings, check_plan
from effmass.app.run_state import END_REQUESTS, Request, RunControl, RunState
from effmass.app.step_policy import (
    Action,
    Observation,
    StepState,
    after_pause,
    before_point,
    first_step,
    judge,
    moves_ahead,
    settle,
    steady_after,
)
from effmass.app.stop_signals import shielded
from effmass.drivers.reply_guard import ReplyOverdue

_perf = time.perf_counter

#: Records in a row lost to an overdue digitizer reply before the run fails (each costs the
#: step measured again; a digitizer that is always late is slower than the rig expects).
LATE_REPLIES = 3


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
    sample_mass_kg : float, optional
        Static mass of the sample in the cup, kg: the dry check counts it with the cup in
        the force the level target needs (None: the cup alone).
    """

    def __init__(self, rig, plan: FrequencyPlan, settings: SweepSettings, *, cup_mass,
                 clock, subscribers: Iterable[Callable] = (), calibrations: Mapping | None = None,
                 sample_mass_kg: float | None = None):
        self.rig = rig
        self.plan = plan
        self.settings = settings
        self.clock = clock
        self.subscribers = list(subscribers)
        self.calibrations = dict(calibrations or {})
        self._f = plan.frequencies()
        self._cup_mass = cup_mass_table(cup_mass, self._f)
        self._sample_mass_kg = float(sample_mass_kg or 0.0)
        self._control = RunControl()
        self._changed_at = None
        self._steady_s = 0.0
        self.timing = StepTiming()
        self._blocks = blocks_for(plan, settings) if settings.acquisition == "block" else None
        self._block_starts = [b.start for b in self._blocks or ()]

    # -- operator controls (any thread) ---------------------------------------------------

    @property
    def state(self) -> RunState:
        """Where the run stands (:class:`app.run_state.RunState`)."""
        return self._control.state

    def pause(self) -> None:
        """Pause before the next step: the shaker ramps down until :meth:`resume`.

        Raises
        ------
        RunStateError
            No run is in progress, it is paused already or it is stopping.
        """
        self._control.request(Request.PAUSE)

    def resume(self) -> None:
        """Continue a paused run at the step it stopped before (or withdraw a pause the
        runner has not reached yet).

        Raises
        ------
        RunStateError
            The run is not paused (running, stopping or ended).
        """
        self._control.request(Request.RESUME)

    def abort(self, reason: str = "aborted by the operator") -> None:
        """Stop the run before the next record; the shaker is ramped down and switched off.

        Never refused: after the end of a run it changes nothing, before the first start it
        makes that run stop before it drives (see :mod:`app.run_state`).
        """
        self._control.request(Request.ABORT, reason)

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
        if limits.moving_mass_kg is None:  # the cup and the sample move with the table
            limits = replace(limits, moving_mass_kg=float(self._cup_mass.max())
                             + self._sample_mass_kg)
        check_plan(self.plan, self.settings, limits)
        self._control.request(Request.START)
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
            except KeyboardInterrupt as exc:
                by = getattr(exc, "name", "SIGINT")
                stop = RunStop("aborted", f"interrupted ({'Ctrl-C' if by == 'SIGINT' else by})",
                               count.n)
                raise
            except Exception as exc:
                stop = RunStop("failed", f"{type(exc).__name__}: {exc}", count.n)
                # The operator hears of the fault now, not after the safe path.
                bus.publish(LogMessage("error", f"{exc}; switching the output off"))
                raise
            finally:
                # No stop signal may cut the safe path or the run file's last write short.
                with shielded():
                    wall = _perf() - t_wall
                    tm = self.timing
                    tm.software_s = wall - tm.waiting_s - tm.record_s - tm.io_s
                    try:
                        self.rig.safe()
                    finally:
                        self._control.request(END_REQUESTS[stop.status])
                        bus.publish(stop)
                        bus.close()
        return RunSummary(run_id, stop.status, stop.reason, stop.n_points, wall, self.timing)

    # -- internals ----------------------------------------------------------------------------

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
        roles = [r for r in SIGNAL_ROLES if r in rig.channels and (s.monitor_drive or r != "drive")]
        self._roles = roles
        self._scope_channels = [rig.channels[r] for r in roles]
        self._scale = np.array([rig.volts_per_unit[r] for r in roles], dtype=float)
        step = first_step(s, roles, start)
        # Single records until a block is measured, whatever an earlier run left set.
        self._io(rig.digitizer.set_segments, None)
        self._io(rig.digitizer.set_trigger_delay, 0.0)
        for role in roles:
            self._io(rig.digitizer.setup_channel, rig.channels[role], step.ranges[role])
        if before_point(self._control.state) is Action.ABORT:
            raise SweepAborted(self._control.reason)
        self._drive(float(self._f[start]), step.drive_vpp)
        self._t0_run = self._now()
        self._record = None
        late = 0
        while step.index < len(self._f):
            step = self._between_points(step, bus)
            block = self._block_at(step)
            self._kept = step
            try:
                if block is not None:
                    step = self._measure_block(step, block, bus, count)
                else:
                    step = self._measure_point(step, bus, count)
                late = 0
            except ReplyOverdue as exc:
                # The drive went off while the digitizer was late (rig.REPLY_MARGIN_S): measure
                # again from the first point not kept, driven and settled afresh.
                late = late + 1 if self._kept.index == step.index else 1
                if late >= LATE_REPLIES:
                    raise
                step = self._kept
                bus.publish(LogMessage("warning", f"{exc}; measuring again from point {step.index}"))
                self._record = None
                self._drive(float(self._f[step.index]), step.drive_vpp)

    def _measure_point(self, step: StepState, bus: EventBus, count: _Counter) -> StepState:
        """One record at ``step``'s point on its own; the state after its decision."""
        s, rig = self.settings, self.rig
        if rig.digitizer.segments > 1 or rig.digitizer.trigger_delay_s:
            self._io(rig.digitizer.set_segments, None)
            self._io(rig.digitizer.set_trigger_delay, 0.0)
            self._record = None
        k = step.index
        f = float(self._f[k])
        if self._record != s.record(f):
            self._record = s.record(f)
            self._io(rig.digitizer.set_record, self._record.duration_s, self._record.points)
        if self.clock.virtual:
            self._io(rig.shaker.generator.wait_complete)
        wait = settle(s, f, self._steady_s)
        t = _perf()
        t_record = self.clock.settle(self._changed_at, wait.wait_s)
        self.timing.waiting_s += _perf() - t
        t = _perf()
        rig.digitizer.digitize(self._scope_channels)
        self.timing.record_s += _perf() - t
        self.timing.records += 1
        f_next = float(self._f[k + 1]) if k + 1 < len(self._f) else None
        moved = moves_ahead(s, step, f_next is not None)
        if moved:
            self._drive(f_next, step.drive_vpp)
        capture = self._io(rig.digitizer.fetch, self._scope_channels)
        signal = capture.dt * len(capture.volts[self._scope_channels[0]])
        self.timing.signal_s += signal
        self._steady_s = steady_after(wait, moved, signal)
        point, seen = self._evaluate(step, f, f_next, moved, t_record - self._t0_run, capture,
                                     self._roles, wait.steady_s)
        decision = self._decide(step, point, seen, bus, count)
        if decision.drive is not None:
            self._drive(*decision.drive)
        self._set_ranges(step.ranges, decision.step.ranges)
        return decision.step

    def _decide(self, step: StepState, point: PointMeasured, seen: Observation, bus: EventBus,
                count: _Counter):
        """Judge a record, publish its warnings and, if kept, the point."""
        decision = judge(self.settings, step, seen)
        for text in decision.warnings:
            bus.publish(LogMessage("warning", text))
        if decision.action is Action.ABORT:
            raise LevelAlarm(decision.reason)
        if decision.action is Action.ADVANCE:
            bus.publish(point)
            self._kept = decision.step
            count.n += 1
            if bus.failures:
                raise SubscriberFailed(f"a run listener failed: {bus.failures[0]!r}; the run was "
                                       "stopped so no data is lost unnoticed. Fix the listener "
                                       f"(storage?) and resume at index {step.index + 1}")
        return decision

    def _block_at(self, step: StepState) -> Block | None:
        """The block to measure from ``step`` on, or None to measure the point on its own:
        per-step acquisition, a point being measured again or the drive still being found,
        or fewer than two points left in its block."""
        if self._blocks is None or step.retries or step.levelling:
            return None
        k = step.index
        block = self._blocks[bisect.bisect_right(self._block_starts, k) - 1]
        if block.stop - k < 2:
            return None
        return replace(block, start=k)

    def _measure_block(self, step: StepState, block: Block, bus: EventBus,
                       count: _Counter) -> StepState:
        """Measure ``block`` in one list run of the generator, one scope segment per point,
        one transfer per channel, and judge the segments in order. A segment that fails its
        checks is measured again on its own at once (the later segments were recorded
        before that and stay valid), so points are kept in plan order. The generator is
        then driven to the returned state's point."""
        rig = self.rig
        fs = [float(f) for f in self._f[block.start:block.stop]]
        scope = rig.digitizer
        self._io(scope.set_segments, block.size)
        self._io(scope.set_trigger_delay, block.settle_s)
        self._io(scope.set_record, block.duration_s, block.points)
        self._record = None
        for _ in range(3):
            # The scope must be armed before the first step: a list whose start was confirmed
            # late (a slow reply) could lose its first segment, so it is started again.
            t_ask = self._now()
            self._io(rig.shaker.step_list, fs, step.drive_vpp, block.dwell_s, LIST_START_DELAY_S)
            t_started = self._now()
            if t_started - t_ask <= LIST_START_DELAY_S - ARM_ALLOWANCE_S:
                break
        t_first = t_started + LIST_START_DELAY_S + block.settle_s - self._t0_run
        t = _perf()
        scope.digitize(self._scope_channels, LIST_START_DELAY_S + block.size * block.dwell_s)
        self.timing.record_s += _perf() - t
        self.timing.records += block.size
        capture = self._io(scope.fetch, self._scope_channels)
        ranges, drive = step.ranges, step.drive_vpp
        current = step
        for i, f in enumerate(fs):
            k = block.start + i
            segment = capture.segment(i)
            self.timing.signal_s += segment.dt * segment.n
            f_next = float(self._f[k + 1]) if k + 1 < len(self._f) else None
            taken = replace(current, drive_vpp=drive, ranges=ranges)
            settled = block.settle_s + (LIST_START_DELAY_S if i == 0 else 0.0)
            point, seen = self._evaluate(taken, f, f_next, True, t_first + i * block.dwell_s,
                                         segment, self._roles, settled)
            decision = self._decide(taken, point, seen, bus, count)
            current = decision.step
            if decision.action is not Action.ADVANCE:
                self._set_ranges(ranges, current.ranges)
                self._drive(f, current.drive_vpp)
                while current.index == k:
                    current = self._measure_point(current, bus, count)
                ranges = current.ranges
        self._set_ranges(ranges, current.ranges)
        if current.index < len(self._f):
            self._drive(float(self._f[current.index]), current.drive_vpp)
        return current

    def _between_points(self, step: StepState, bus: EventBus) -> StepState:
        """Act on the operator's requests: abort, or pause (shaker ramped down) until resumed."""
        action = before_point(self._control.checkpoint())
        if action is Action.PAUSE:
            self._io(self.rig.shaker.ramp_down)
            bus.publish(RunPaused(step.index))
            while action is Action.PAUSE:  # a pause asked again while waking stays one pause
                self._control.wait_while_paused()
                action = before_point(self._control.checkpoint())
            if action is Action.RECORD:
                bus.publish(RunResumed(step.index))
                self._drive(float(self._f[step.index]), step.drive_vpp)
                step = after_pause(step)
        if action is Action.ABORT:
            raise SweepAborted(self._control.reason)
        return step

    def _set_ranges(self, old: Mapping[str, float], new: Mapping[str, float]) -> None:
        for role, range_v in new.items():
            if range_v != old[role]:
                self._io(self.rig.digitizer.setup_channel, self.rig.channels[role], range_v)

    def _evaluate(self, step: StepState, f: float, f_next: float | None, moved: bool,
                  t_record: float, capture, roles, waited: float) -> tuple[PointMeasured, Observation]:
        k, drive = step.index, step.drive_vpp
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
            drive_vpp=float(drive), level_error_db=float(lvl.error_db), retries=step.retries,
            settle_s=float(waited))
        point = PointMeasured(k, f, float(t_record), complex(phasor["force"]),
                              complex(phasor["accel1"]), complex(phasor["accel2"]),
                              complex(phasor.get("drive", 0j)), est.mass, est.mass_std, quality)
        unsettled = self.settings.adaptive_settle and _halves_disagree(
            volts, capture.dt, f, scale, float(self._cup_mass[k]), self.settings.settle_tolerance)
        peak = np.abs(fit.harmonics).sum(axis=1)
        again = level_step(self.settings, drive, abs(est.acceleration), f).drive_vpp
        seen = Observation(f, f_next, moved, overloaded, lvl.status, float(lvl.error_db),
                           lvl.drive_vpp, again, bool(unsettled), float(waited),
                           dict(zip(roles, map(float, peak))))
        return point, seen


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
