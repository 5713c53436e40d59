"""The sweep runner's decisions, as pure functions of immutable values.

The runner (:mod:`app.runner`) does the I/O, the timing and the events. Between records it
holds a :class:`StepState`; after each record it hands :func:`judge` that state and an
:class:`Observation` of the record, and does what the returned :class:`Decision` says: set
the drive, set the ranges that changed, publish the warnings, and either record the same
point again, record the next one, or abort. Nothing here touches an instrument, a clock or
a thread, so every decision is tested without sockets (tests/app/test_step_policy.py).

Decisions on a record, first match wins:

1. overload on a channel: range it up a decade and measure again, while a range can grow
   and ``retries < max_overload_retries``; otherwise keep the point, flagged;
2. level beyond the alarm window: measure again at the corrected drive (re-level) while
   ``retries < max_level_retries``; then a level beyond the abort window aborts the run,
   one inside it is kept with a warning;
3. adaptive settle, halves of the record disagree: record again at the same drive while
   it has been steady for less than ``settle_max_s`` (settle + two records);
4. otherwise advance to the next point, at the drive the level loop chose for it.

A decision concerns one record at one frequency, however it was acquired: an acquisition
that records several frequencies in one go (a block stepped on the generator's own clock,
one segment per step) judges the segments in order and restarts at the first one not
advanced.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from types import MappingProxyType

from effmass.app.level_control import ABORT, ALARM
from effmass.app.plan import SweepSettings
from effmass.app.run_state import RunState
from effmass.drivers.digitizer import RANGE_V, next_range_125


class Action(Enum):
    """What the runner does before a point and after a record."""

    RECORD = "record"          # before a point: go on and record it
    PAUSE = "pause"            # before a point: ramp down, wait for resume
    RANGE_UP = "range up"      # an overload: larger range, same point again
    RELEVEL = "re-level"       # level beyond the alarm window: corrected drive, same point
    RERECORD = "re-record"     # adaptive settle: the halves disagree, same point again
    ADVANCE = "advance"        # the point is kept; on to the next one
    ABORT = "abort"            # an abort request, or a level beyond the abort window

    @property
    def retries(self) -> bool:
        """True for the actions that measure the same point again."""
        return self in (Action.RANGE_UP, Action.RELEVEL, Action.RERECORD)


def _frozen(mapping: Mapping[str, float]) -> Mapping[str, float]:
    return MappingProxyType(dict(mapping))


@dataclass(frozen=True)
class StepState:
    """Where a sweep stands between two records.

    Attributes
    ----------
    index : int
        Plan point the next record is taken at.
    drive_vpp : float
        Generator amplitude of the next record, V peak-to-peak.
    ranges : mapping
        Digitizer full-scale range per channel role, V (read-only).
    retries : int
        Records of this point already discarded.
    levelling : bool
        The drive is still being found (first point of a run or after a pause): level
        retries are expected there and not reported.
    settled_at_once : bool
        The previous point needed no second record; with adaptive settle the generator then
        moves to the next frequency while this record is fetched and fitted.
    """

    index: int
    drive_vpp: float
    ranges: Mapping[str, float] = field(default_factory=dict)
    retries: int = 0
    levelling: bool = True
    settled_at_once: bool = True

    def __post_init__(self):
        object.__setattr__(self, "ranges", _frozen(self.ranges))


def first_step(settings: SweepSettings, roles, index: int) -> StepState:
    """The state before the first record of a run that starts at plan point ``index``."""
    return StepState(index, float(settings.initial_drive_vpp),
                     {r: float(settings.initial_range_v) for r in roles})


def before_point(state: RunState) -> Action:
    """Before each point: ABORT once an abort was requested, PAUSE for a pause (pending or
    reached), otherwise RECORD."""
    if state in (RunState.STOPPING, RunState.CANCELLED):
        return Action.ABORT
    if state in (RunState.PAUSING, RunState.PAUSED):
        return Action.PAUSE
    return Action.RECORD


def after_pause(step: StepState) -> StepState:
    """The state after a pause: the drive is found again, quietly."""
    return replace(step, levelling=True)


@dataclass(frozen=True)
class Settle:
    """How long to wait before a record.

    ``wait_s``: time still to wait after the last drive change; ``steady_s``: how long the
    drive will have been steady when the record starts.
    """

    wait_s: float
    steady_s: float


def settle(settings: SweepSettings, frequency_hz: float, steady_s: float) -> Settle:
    """The settle wait before a record at ``frequency_hz``.

    Parameters
    ----------
    settings : SweepSettings
    frequency_hz : float
        Frequency of the record, Hz.
    steady_s : float
        Time the drive has already been steady before this settle (a record taken again at
        an unchanged drive counts the earlier records' time), s.

    Returns
    -------
    Settle
        The scope starts a record on the next sync edge, 0..1 cycle after it is armed:
        arming one cycle early lets that wait count as settling (the record starts after
        ``settle_s - 1`` cycle at the least, ``settle_s - 1/2`` on average).
    """
    target = max(float(settings.settle_s(frequency_hz)) - 1.0 / frequency_hz, 0.0)
    return Settle(max(target - steady_s, 0.0), max(target, steady_s))


def moves_ahead(settings: SweepSettings, step: StepState, has_next: bool) -> bool:
    """Move the generator to the next frequency right after the record, before the fit?

    The next point then settles while this record is fetched and fitted. Adaptive settle
    near a sharp mode judges a record before stepping on, so that an unsettled point is
    simply recorded again, without a jump back that would excite a new transient: it steps
    ahead only on the first record of a point after one that settled at once. (A point that
    moved ahead on each of its records would restart its settle every time and could be
    recorded again without end.)
    """
    return has_next and (not settings.adaptive_settle or (step.settled_at_once and step.retries == 0))


def steady_after(record: Settle, moved: bool, signal_s: float) -> float:
    """How long the drive has been steady at the end of a record (0 if it moved on), s."""
    return 0.0 if moved else record.steady_s + signal_s


@dataclass(frozen=True)
class Observation:
    """What one record at plan point ``StepState.index`` showed.

    Attributes
    ----------
    frequency_hz : float
        Frequency of the record, Hz.
    next_frequency_hz : float or None
        Frequency of the next plan point (None after the last).
    moved_ahead : bool
        The generator was moved to ``next_frequency_hz`` right after the record.
    overloaded : tuple of str
        Roles of the channels that clipped.
    level_status : str
        :func:`app.level_control.level_step` verdict ("ok", "adjust", "alarm", "abort").
    level_error_db : float
        Level error of the record against the target, dB.
    next_drive_vpp : float
        Drive the level loop chose for the next plan point, V peak-to-peak.
    retry_drive_vpp : float
        Drive the level loop chose for measuring this point again, V peak-to-peak.
    unsettled : bool
        Adaptive settle: the record's two halves disagree on M.
    settle_s : float
        Time the drive had been steady when the record started, s.
    peak_v : mapping
        Peak signal per channel role (fundamental and harmonics), V.
    """

    frequency_hz: float
    next_frequency_hz: float | None
    moved_ahead: bool
    overloaded: tuple[str, ...]
    level_status: str
    level_error_db: float
    next_drive_vpp: float
    retry_drive_vpp: float
    unsettled: bool
    settle_s: float
    peak_v: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "peak_v", _frozen(self.peak_v))


@dataclass(frozen=True)
class Decision:
    """What to do after a record.

    Attributes
    ----------
    action : Action
    step : StepState
        The state for the next record (unchanged on ABORT). Set the channels whose range
        differs from the previous state's.
    drive : tuple of (float, float) or None
        ``(frequency_hz, vpp)`` to set on the generator before the next record (which also
        restarts the settle clock); None leaves the generator as it is.
    warnings : tuple of str
        Lines for the operator's log, in order.
    reason : str
        On ABORT: the message of the level alarm.
    """

    action: Action
    step: StepState
    drive: tuple[float, float] | None = None
    warnings: tuple[str, ...] = ()
    reason: str = ""


def range_up(ranges: Mapping[str, float], roles, max_range_v: float) -> dict[str, float]:
    """A decade up for each overloaded role, capped at ``max_range_v``.

    A clipped record says little about the true peak, and :func:`follow_ranges` brings the
    range back down after the next good point.
    """
    new = dict(ranges)
    for role in roles:
        new[role] = max(new[role], min(10.0 * new[role], max_range_v))
    return new


def follow_ranges(ranges: Mapping[str, float], peak_v: Mapping[str, float],
                  max_range_v: float) -> dict[str, float]:
    """Follow the signals with the 1-2-5 ranges: resolution without clipping.

    A channel moves up as soon as its peak needs more than 80 % of half the range and down
    only when it would fit a range 2.5 times smaller, so ranges do not toggle.
    """
    new = dict(ranges)
    for role, peak in peak_v.items():
        need = max(2.5 * peak, RANGE_V[0])
        target = min(next_range_125(need / (1 + 1e-9)), max_range_v)
        if target > new[role] or need < 0.4 * new[role]:
            new[role] = target
    return new


def judge(settings: SweepSettings, step: StepState, seen: Observation) -> Decision:
    """Decide what follows a record (the module docstring lists the rules in order).

    Parameters
    ----------
    settings : SweepSettings
        Retry bounds, range limit, abort window, adaptive settle.
    step : StepState
        The state the record was taken in.
    seen : Observation
        What the record showed.

    Returns
    -------
    Decision
    """
    s = settings
    f = seen.frequency_hz
    where = f"point {step.index} ({f:g} Hz)"
    warnings: list[str] = []
    ranges = step.ranges
    if seen.overloaded:
        ranges = range_up(step.ranges, seen.overloaded, s.max_range_v)
        names = ", ".join(seen.overloaded)
        if ranges != step.ranges and step.retries < s.max_overload_retries:
            warnings.append(f"{where}: overload on {names}; ranged up, measuring again")
            return _again(Action.RANGE_UP, step, seen, ranges, warnings)
        warnings.append(f"{where}: overload on {names} persists at range "
                        f"{max(ranges.values()):g} V; point kept, flagged")
    if seen.level_status in (ALARM, ABORT):
        if step.retries < s.max_level_retries:
            if not step.levelling:
                warnings.append(f"{where}: level {seen.level_error_db:+.1f} dB off target; "
                                "re-levelling")
            return _again(Action.RELEVEL, step, seen, ranges, warnings)
        if seen.level_status == ABORT:
            reason = (f"level at {f:g} Hz is {seen.level_error_db:+.1f} dB from the target "
                      f"(abort window ±{s.abort_db:g} dB) at drive {step.drive_vpp:.3g} Vpp; "
                      "check the accelerometers, the amplifier and max_drive_vpp")
            return Decision(Action.ABORT, step, None, tuple(warnings), reason)
        warnings.append(f"{where}: level alarm {seen.level_error_db:+.1f} dB; point kept")
    if seen.unsettled and seen.settle_s + 2 * float(s.measure_s(f)) <= s.settle_max_s:
        return _again(Action.RERECORD, step, seen, ranges, warnings)
    return _advance(s, step, seen, ranges, warnings)


def _again(action: Action, step: StepState, seen: Observation, ranges, warnings) -> Decision:
    # A record taken again for its halves keeps the drive: the steady time then adds up to
    # settle_max_s. A new drive would restart the settle.
    drive = step.drive_vpp if action is Action.RERECORD else seen.retry_drive_vpp
    back = seen.moved_ahead or drive != step.drive_vpp
    return Decision(action, replace(step, drive_vpp=drive, ranges=ranges, retries=step.retries + 1),
                    (seen.frequency_hz, drive) if back else None, tuple(warnings))


def _advance(settings: SweepSettings, step: StepState, seen: Observation, ranges,
             warnings) -> Decision:
    drive = seen.next_drive_vpp
    f_next = seen.next_frequency_hz
    move = f_next is not None and (not seen.moved_ahead or drive != step.drive_vpp)
    nxt = StepState(step.index + 1, drive, follow_ranges(ranges, seen.peak_v, settings.max_range_v),
                    retries=0, levelling=False,
                    settled_at_once=not settings.adaptive_settle or step.retries == 0)
    return Decision(Action.ADVANCE, nxt, (f_next, drive) if move else None, tuple(warnings))
