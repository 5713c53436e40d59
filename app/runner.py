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
import math
import time
import uuid
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from effmass.app.blocks import (
    ARM_ALLOWANCE_S,
    BLOCK_OVERHEAD_S,
    LIST_START_DELAY_S,
    STEP_OVERHEAD_S,
    Block,
    blocks_for,
    level_stop,
    list_design,
    with_settle,
)
from effmass.app.channels import SIGNAL_ROLES
from effmass.app.errors import LevelAlarm, MeasurementError, PlanError, SubscriberFailed, SweepAborted
from effmass.app.estimation import effective_mass, fit_halves, fit_sines
from effmass.app.events import (
    BlockMeasured,
    EventBus,
    LogMessage,
    PointMeasured,
    PointQuality,
    RunPaused,
    RunResumed,
    RunStart,
    RunStop,
    StepRecord,
)
from effmass.app.level_control import level_step
from effmass.app.plan import FrequencyPlan, SweepSettings, check_plan
from effmass.app.run_state import END_REQUESTS, Request, RunControl, RunState
from effmass.app.step_policy import (
    Action,
    Decision,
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
from effmass.app.stop_signals import interrupted_by, shielded
from effmass.drivers.reply_guard import ReplyOverdue

_perf = time.perf_counter
#: Longest wait for the subscribers to take a block's points (the run file to write them), s.
DRAIN_TIMEOUT_S = 60.0
#: Unsettled segments of a block under which the next block settles one record shorter, and
#: beyond which one record longer:
#: measuring a fraction u again costs about u (settle + 2 records) per step plus a list, a
#: record longer settle one record per step (docs/bench/sweep.md).
UNSETTLED_FRACTION = (0.1, 1 / 3)
MAX_EXTRA_RECORDS = 2
#: Weight of the newest measurement in the running costs of a list and of a single point.
COST_WEIGHT = 0.3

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
    blocks: BlockCosts = field(default_factory=lambda: BlockCosts())


@dataclass
class BlockCosts:
    """Where the block acquisitions' time went, summed over every frequency list measured
    (the lists that measure failed segments again included), in the run clock's seconds: on
    the fast simulated rig its simulated time, in which the emulators charge their timing
    profile.

    ``physics_s``: the plan's settle + measure (whole cycles) of the points the lists
    measured; ``dwell_s``: the lists' time at their points (physics, plus what one dwell per
    list gives its higher frequencies beyond their cycles, plus the margin between
    segments); ``setup_s``: segments, timebase and trigger delay; ``start_s``: the list's
    start message and its start delay (the scope arms meanwhile); ``digitize_s``: from the
    list's start to the record's completion, less the dwells (the :DIGitize arm, complete and
    its round trips); ``transfer_s``: the transfers of ``transfer_bytes`` bytes; ``check_s``:
    the error queue read once per list; ``remeasure_s``: the ``remeasured`` points measured
    again on their own (per-step); ``fit_s``: the runner's wall time fitting and judging the
    segments (not part of the simulated time); ``round_trips``: queries to the instruments.
    """

    lists: int = 0
    points: int = 0
    physics_s: float = 0.0
    dwell_s: float = 0.0
    setup_s: float = 0.0
    start_s: float = 0.0
    digitize_s: float = 0.0
    transfer_s: float = 0.0
    transfer_bytes: int = 0
    check_s: float = 0.0
    remeasured: int = 0
    remeasure_s: float = 0.0
    fit_s: float = 0.0
    round_trips: int = 0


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
        # The record each point was measured from, until the point is kept (StepRecord).
        self._captures: dict[int, object] = {}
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
                stop = RunStop("aborted", interrupted_by(exc), count.n)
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
        self._extra_records = 0
        self._gain_slope_db = None
        # What a list and a point on its own cost beyond their dwells, as measured so far.
        self._list_fixed_s, self._single_fixed_s = BLOCK_OVERHEAD_S, STEP_OVERHEAD_S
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
        self._captures[k] = capture
        decision = self._decide(step, point, seen, bus, count)
        if decision.drive is not None:
            self._drive(*decision.drive)
        self._set_ranges(step.ranges, decision.step.ranges)
        return decision.step

    def _decide(self, step: StepState, point: PointMeasured, seen: Observation, bus: EventBus,
                count: _Counter) -> Decision:
        """Judge a record, publish its warnings and, if kept, the point."""
        decision = self._judged(step, seen, bus)
        if decision.action is Action.ABORT:
            raise LevelAlarm(decision.reason)
        if decision.action is Action.ADVANCE:
            self._keep(point, decision.step, bus, count)
        return decision

    def _judged(self, step: StepState, seen: Observation, bus: EventBus) -> Decision:
        """The step policy's decision on a record; its warnings are published."""
        decision = judge(self.settings, step, seen)
        for text in decision.warnings:
            bus.publish(LogMessage("warning", text))
        return decision

    def _keep(self, point: PointMeasured, after: StepState, bus: EventBus,
              count: _Counter) -> None:
        """Publish a kept point and the raw record it was measured from; ``after`` is the
        state that follows it."""
        bus.publish(point)
        capture = self._captures.pop(point.index)
        bus.publish(StepRecord(point.index, capture.dt,
                               {r: capture.volts[self.rig.channels[r]] for r in self._roles}))
        self._kept = after
        count.n += 1
        self._check_listeners(bus, after.index)

    @staticmethod
    def _check_listeners(bus: EventBus, resume_at: int) -> None:
        if bus.failures:
            raise SubscriberFailed(f"a run listener failed: {bus.failures[0]!r}; the run "
                                   "was stopped so no data is lost unnoticed. Fix the listener "
                                   f"(storage?) and resume at index {resume_at}")

    def _block_at(self, step: StepState) -> Block | None:
        """The block to measure from ``step`` on, or None to measure the point on its own:
        per-step acquisition, a point being measured again or the drive still being found,
        or fewer than two points left in its block."""
        if self._blocks is None or step.retries or step.levelling:
            return None
        k = step.index
        block = self._blocks[bisect.bisect_right(self._block_starts, k) - 1]
        stop = level_stop(self._f, k, block.stop, self._gain_slope_db)
        if stop - k < 2:
            return None
        if (k, stop) == (block.start, block.stop):
            return block
        return list_design(self._f[k:stop], self.settings, k)

    def _measure_block(self, step: StepState, block: Block, bus: EventBus,
                       count: _Counter) -> StepState:
        """Measure ``block`` in one list run of the generator, one scope segment per point,
        one transfer per channel, and judge every segment. Segments that clipped or whose
        halves disagree are measured again together, in a further list per set of channel
        ranges (ranged up; for unsettled ones with the settle a record taken again on its
        own would have had, doubled on each further round), until each is kept or its
        settle reaches ``settle_max_s``; a level alarm and a lone failed segment are
        measured again on their own. The block's points are then published in plan order
        and the runner waits until the subscribers hold them (the run file has them on disk)
        before the next block starts. The generator is then driven to the returned state's
        point unless a block follows."""
        costs = self.timing.blocks
        indices = list(range(block.start, block.stop))
        drive = self._centred_drive(step.drive_vpp, block)
        taken = {k: replace(step, index=k, retries=0, drive_vpp=drive) for k in indices}
        final: dict[int, tuple[PointMeasured, Decision]] = {}
        notes: dict[int, list[str]] = {}   # warnings per point, published with it
        ranges = step.ranges
        # Neighbouring blocks see the same modes: where the last block's segments mostly
        # needed a longer settle, this one gets it from the start (one record more per
        # step, as a record taken again would have), which costs less than measuring them
        # again; it shrinks back once its segments settle.
        work = [(indices, with_settle(block, block.settle_s
                                      + self._extra_records * block.duration_s))]
        main = True
        while work:
            indices, design = work.pop(0)
            self._set_ranges(ranges, taken[indices[0]].ranges)
            ranges = taken[indices[0]].ranges
            for k, result in zip(indices, self._list_records(indices, taken, design, bus)):
                final[k] = result
                notes.setdefault(k, []).extend(result[1].warnings)
            again: dict[tuple, list[int]] = {}
            for k in indices:
                decision = final[k][1]
                if decision.action in (Action.RERECORD, Action.RANGE_UP):
                    again.setdefault(tuple(sorted(decision.step.ranges.items())), []).append(k)
            if main:
                unsettled = sum(final[k][1].action is Action.RERECORD for k in indices)
                self._extra_records = self._next_extra(self._extra_records,
                                                       unsettled / len(indices), block)
                self._gain_slope_db = _gain_slope_db(
                    [final[k][0] for k in indices if final[k][1].action is Action.ADVANCE],
                    self._gain_slope_db)
            for group in again.values():
                again_design = self._again_design(group, final, design, main)
                if not self._list_pays(group, again_design):
                    continue   # measured again on their own below
                work.append((group, again_design))
                # One drive for the list: a clipped segment's level was inside the alarm
                # window, so the block's drive stays.
                taken.update({k: replace(final[k][1].step, drive_vpp=drive) for k in group})
            main = False
        current = step
        for k in range(block.start, block.stop):
            point, decision = final[k]
            for text in notes[k]:
                bus.publish(LogMessage("warning", text))
            if decision.action is Action.ABORT:
                raise LevelAlarm(decision.reason)
            if decision.action is Action.ADVANCE:
                self._keep(point, decision.step, bus, count)
                current = decision.step
                continue
            t = self._now()
            self._set_ranges(ranges, decision.step.ranges)
            self._drive(float(self._f[k]), decision.step.drive_vpp)
            current, records = decision.step, self.timing.records
            while current.index == k:
                current = self._measure_point(current, bus, count)
            ranges = current.ranges
            spent = self._now() - t
            costs.remeasured += 1
            costs.remeasure_s += spent
            f = self._f[k]
            physics = (self.timing.records - records) * float(self.settings.settle_s(f)
                                                             + self.settings.measure_s(f))
            self._single_fixed_s += COST_WEIGHT * (max(spent - physics, 0.0)
                                                   / (self.timing.records - records)
                                                   - self._single_fixed_s)
        bus.publish(BlockMeasured(block.start, block.stop))
        if not bus.drain(DRAIN_TIMEOUT_S):
            raise SubscriberFailed(f"the run listeners did not take points {block.start}.."
                                   f"{block.stop - 1} within {DRAIN_TIMEOUT_S:g} s; the run was "
                                   f"stopped so no data is lost unnoticed. Resume at index "
                                   f"{block.stop}")
        self._check_listeners(bus, block.stop)
        self._set_ranges(ranges, current.ranges)
        nxt = current.index
        if nxt < len(self._f) and self._block_at(current) is None:
            self._drive(float(self._f[nxt]), current.drive_vpp)
        return current

    def _centred_drive(self, drive_vpp: float, block: Block) -> float:
        """The block's one drive: the level loop's drive for its first point, moved by half
        the gain change the last block's slope predicts across it (so the level errors of
        its ends are of opposite sign), within the ramp limit and the maximum drive."""
        if self._gain_slope_db is None:
            return drive_vpp
        f = self._f[block.start:block.stop]
        change_db = -self._gain_slope_db * math.log(float(np.sqrt(f.max() * f.min())) / f[0])
        change_db = min(max(change_db, -self.settings.max_step_db), self.settings.max_step_db)
        return min(drive_vpp * 10 ** (change_db / 20), self.settings.max_drive_vpp)

    def _next_extra(self, extra: int, unsettled: float, block: Block) -> int:
        """Records of extra settle for the next block, from the fraction of this block's
        segments that were not settled (more than a third: one more, up to
        MAX_EXTRA_RECORDS and within ``settle_max_s``; under a tenth: one less)."""
        if unsettled > UNSETTLED_FRACTION[1]:
            longer = block.settle_s + (extra + 1) * block.duration_s + 2 * block.duration_s
            return extra + 1 if extra < MAX_EXTRA_RECORDS and \
                longer <= self.settings.settle_max_s else extra
        return max(extra - 1, 0) if unsettled < UNSETTLED_FRACTION[0] else extra

    def _list_pays(self, group: list[int], design: Block) -> bool:
        """Measure ``group`` again in one list rather than point by point? The costs are
        those measured so far in this run (a list's fixed cost, a point's on its own)."""
        if len(group) < 2:
            return False
        f = self._f[group]
        alone = float(np.sum(self.settings.settle_s(f) + self.settings.measure_s(f))) \
            + len(group) * self._single_fixed_s
        return self._list_fixed_s + len(group) * design.dwell_s < alone

    def _again_design(self, group: list[int], final, design: Block, first: bool) -> Block:
        """The list measuring ``group`` again after a list of ``design``: the same settle for
        clipped segments; for unsettled ones the steady time a record taken again on its own
        would start at (the settle and one record), doubled on each further round (the
        sharp modes below 1.5 kHz need up to ten times the plan's), up to the last steady
        time a record may start at."""
        settle_s = design.settle_s
        if any(final[k][1].action is Action.RERECORD for k in group):
            record_s = float(np.max(self.settings.measure_s(self._f[group])))
            settle_s = min(settle_s + max(record_s, 0.0 if first else settle_s),
                           self.settings.settle_max_s - record_s)
        return list_design(self._f[group], self.settings, settle_s=settle_s)

    def _list_records(self, indices: list[int], taken: Mapping[int, StepState], design: Block,
                      bus: EventBus, first_extra_s: float = LIST_START_DELAY_S):
        """One list run of the generator over the points ``indices`` (one scope segment
        each), transferred and judged: ``(point, decision)`` per point, nothing published."""
        rig, costs = self.rig, self.timing.blocks
        scope = rig.digitizer
        fs = [float(self._f[k]) for k in indices]
        trips = getattr(rig, "round_trips", lambda: 0)
        trips0, bytes0 = trips(), scope.bytes_received
        drive = taken[indices[0]].drive_vpp
        t0 = self._now()
        self._io(scope.set_segmented_record, len(fs), design.settle_s, design.duration_s,
                 design.points)
        self._record = None
        t_ask = self._now()
        for _ in range(3):
            # The scope must be armed before the first step: a list whose start was confirmed
            # late (a slow reply) could lose its first segment, so it is started again.
            self._io(rig.shaker.step_list, fs, drive, design.dwell_s, first_extra_s)
            t_started = self._now()
            if t_started - t_ask <= first_extra_s - ARM_ALLOWANCE_S:
                break
            t_ask = t_started
        t_first = t_started + first_extra_s + design.settle_s - self._t0_run
        t = _perf()
        scope.digitize(self._scope_channels, first_extra_s + len(fs) * design.dwell_s)
        self.timing.record_s += _perf() - t
        self.timing.records += len(fs)
        t_done = self._now()
        capture = self._io(scope.fetch, self._scope_channels)
        t_fetched = self._now()
        self._io(scope.check_errors, "segmented record")
        t_checked = self._now()
        wall = _perf()
        results = []
        for i, k in enumerate(indices):
            segment = capture.segment(i)
            self.timing.signal_s += segment.dt * segment.n
            f_next = float(self._f[k + 1]) if k + 1 < len(self._f) else None
            state = replace(taken[k], drive_vpp=drive, ranges=taken[indices[0]].ranges)
            settled = design.settle_s + (first_extra_s if i == 0 else 0.0)
            point, seen = self._evaluate(state, fs[i], f_next, True,
                                         t_first + i * design.dwell_s, segment, self._roles,
                                         settled)
            self._captures[k] = segment
            results.append((point, judge(self.settings, state, seen)))
        costs.fit_s += _perf() - wall
        dwell_s = len(fs) * design.dwell_s
        costs.lists += 1
        costs.points += len(fs)
        f = np.array(fs)
        costs.physics_s += float(np.sum(self.settings.settle_s(f)
                                        + self.settings.measure_cycles_at(f) / f))
        costs.dwell_s += dwell_s
        costs.setup_s += t_ask - t0
        costs.start_s += t_started - t_ask + first_extra_s
        # The record waits for the list up to the end of its last segment.
        costs.digitize_s += t_done - t_started - first_extra_s - dwell_s + design.dwell_s \
            - design.settle_s - design.duration_s
        costs.transfer_s += t_fetched - t_done
        costs.transfer_bytes += scope.bytes_received - bytes0
        costs.check_s += t_checked - t_fetched
        self._list_fixed_s += COST_WEIGHT * (t_checked - t0 - dwell_s - self._list_fixed_s)
        costs.round_trips += trips() - trips0
        return results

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


def _gain_slope_db(points: list[PointMeasured], before: float | None) -> float | None:
    """Slope of the rig's gain (cup acceleration per drive volt, dB) against ln f over the
    points of one block; ``before`` if they are too few or span no frequency."""
    f = np.array([p.frequency_hz for p in points])
    if f.size < 3 or np.ptp(f) == 0:
        return before
    gain = np.array([abs(p.accel1 + p.accel2) / 2 / p.quality.drive_vpp for p in points])
    if not np.all(np.isfinite(gain) & (gain > 0)):
        return before
    return float(np.polyfit(np.log(f), 20 * np.log10(gain), 1)[0])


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
