"""Stepped-sine sweep plans: frequencies, per-step timing, dry check and duration estimate.

A plan is pure data. Before any instrument is touched, :func:`check_plan` compares it with
every device's limits and lists all violations in one :class:`~app.errors.PlanError`, so an
operator fixes the plan once instead of discovering the limits one at a time mid-sweep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from effmass.app.errors import PlanError
from effmass.common.checks import finite, non_negative, positive
from effmass.drivers.shaker_limits import ShakerLimits

# Harmonics 2..5 are fitted next to the fundamental: the record must resolve the 5th.
HIGHEST_HARMONIC = 5
MIN_SAMPLES_PER_CYCLE = 2 * HIGHEST_HARMONIC + 2
MAX_SWEEP_SIGNAL_S = 24 * 3600.0
"""Longest settle + measure time one sweep may ask for (a day): longer is a typo, not a plan."""
MAX_PLAN_POINTS = 100_000
"""Most frequencies one plan may hold (the standard plan has 1490; a 1 Hz step over the whole
shaker band 20000): checked from the parameters before any array is built."""
#: How a sweep can be measured, with what each mode does: the choices of the CLI's
#: ``--mode`` and of the Campaign tab, and the mode a campaign run records. What each takes
#: of a target uncertainty and a time budget is in :data:`MODE_OPTIONS`.
MODES = {
    "standard": "every point of the plan",
    "adaptive": "a coarse pass, then the points that shrink the uncertainty of omega* "
                "fastest, until the target uncertainty or the time budget",
    "multisine": "the plan's band in one odd random-phase multisine, M per line and the "
                 "distortion per band",
    "combined": "the multisine, then the stepped sine at the points that restore the "
                "information about omega* its strongly distorted bands lost",
}
#: The sweep-mode options each mode takes beyond the plan (the CLI's dests: ``--target-uncertainty``
#: a relative std of |omega*|, ``--time-budget-s`` s of instrument clock), with what they
#: bound there; a mode refuses the options it does not list. The adaptive plan's
#: (``app.adaptive_sweep.AdaptiveOptions``) stop it; the multisine's
#: (``app.multisine_sweep.MultisineOptions``) add periods, within the budget, while the noise
#: part of the fit's std says they help; the combined mode's are its multisine's (its stepped
#: sine has its own target, from the multisine's information, and no budget).
MODE_OPTIONS = {
    "standard": {},
    "adaptive": {"target_uncertainty": "stop at this std", "time_budget_s": "or after this time"},
    "multisine": {"target_uncertainty": "more periods until this std",
                  "time_budget_s": "the periods for the target within this time"},
    "combined": {"target_uncertainty": "the multisine part's target"},
}


@dataclass(frozen=True)
class FrequencyPlan:
    """The ordered frequencies of one stepped-sine sweep.

    Parameters
    ----------
    start_hz, stop_hz : float
        First and last frequency in Hz (``start_hz < stop_hz``; ``direction`` orders them).
    step_hz : float
        Spacing in Hz of a linear plan; the last point is the largest
        ``start_hz + k step_hz`` not above ``stop_hz``.
    spacing : {"lin", "log"}
        Linear steps, or ``points_per_decade`` logarithmic steps.
    points_per_decade : float, optional
        Required for ``spacing="log"``.
    direction : {"up", "down"}
        Sweep order.
    """

    start_hz: float = 100.0
    stop_hz: float = 14990.0
    step_hz: float = 10.0
    spacing: str = "lin"
    points_per_decade: float | None = None
    direction: str = "up"

    def __post_init__(self):
        start = positive(self.start_hz, "start_hz", PlanError, unit="Hz", hint="start the sweep above 0 Hz")
        stop = finite(self.stop_hz, "stop_hz", PlanError, unit="Hz")
        if stop <= start:
            raise PlanError(f"start_hz = {start} Hz is not below stop_hz = {stop} Hz; "
                            "give start < stop and choose the order with direction='up'|'down'")
        if self.direction not in ("up", "down"):
            raise PlanError(f"direction = {self.direction!r}; use 'up' or 'down'")
        if self.spacing == "lin":
            positive(self.step_hz, "step_hz", PlanError, unit="Hz", hint="a linear plan steps up by it")
        elif self.spacing == "log":
            if self.points_per_decade is None:
                raise PlanError("a log plan needs points_per_decade (e.g. 100)")
            positive(self.points_per_decade, "points_per_decade", PlanError)
        else:
            raise PlanError(f"spacing = {self.spacing!r}; use 'lin' or 'log'")
        steps = self._steps()
        if not steps < MAX_PLAN_POINTS:
            spacing = ("raise step_hz" if self.spacing == "lin" else "lower points_per_decade")
            raise PlanError(f"the plan {start:g}..{stop:g} Hz would hold {steps + 1:.3g} "
                            f"frequencies, more than {MAX_PLAN_POINTS}; {spacing} or narrow "
                            "the band")

    def _steps(self) -> float:
        """Steps between the first and last frequency (a float: it may be huge or inf)."""
        # The small relative slack keeps a stop that lies on the grid despite rounding.
        if self.spacing == "lin":
            steps = (self.stop_hz - self.start_hz) / self.step_hz
        else:
            steps = math.log10(self.stop_hz / self.start_hz) * self.points_per_decade
        return math.floor(steps * (1 + 1e-12)) if math.isfinite(steps) else math.inf

    @property
    def n_points(self) -> int:
        """Exact number of frequencies in the plan."""
        return int(self._steps()) + 1

    def describe(self) -> str:
        """One line for the operator, e.g. ``1490 points, 100-14990 Hz in 10 Hz steps, up``."""
        spacing = (f"in {self.step_hz:g} Hz steps" if self.spacing == "lin"
                   else f"at {self.points_per_decade:g} points per decade")
        return (f"{self.n_points} points, {self.start_hz:g}-{self.stop_hz:g} Hz {spacing}, "
                f"{self.direction}")

    def frequencies(self) -> np.ndarray:
        """The frequencies in Hz, in sweep order (shape ``(n_points,)``)."""
        k = np.arange(self.n_points, dtype=float)
        if self.spacing == "lin":
            f = self.start_hz + k * self.step_hz
        else:
            f = self.start_hz * 10.0 ** (k / self.points_per_decade)
        return f[::-1].copy() if self.direction == "down" else f


@dataclass(frozen=True)
class RecordDesign:
    """What the digitizer is asked for at one frequency."""

    cycles: int
    duration_s: float
    points: int


@dataclass(frozen=True)
class SweepSettings:
    """How each step is settled, measured and levelled (all SI).

    Settle and measure are each given by cycles and a minimum time; the larger wins.
    The measurement record is rounded up to a whole number of cycles.

    Parameters
    ----------
    settle_cycles, settle_min_s : float
        Wait after a frequency or level change before the record starts.
    measure_cycles, measure_min_s : float
        Length of the record.
    adaptive_settle : bool
        Also require that the two halves of a record agree on M within ``settle_tolerance``
        (relative) or twice their standard error; otherwise record again at a steady
        drive, as long as the drive has been steady under ``settle_max_s``.
    level_kind : {"acceleration", "displacement"}
        Controlled quantity of the cup: amplitude in m/s^2, or in m (``a = w^2 x``).
    level_value : float
        Target amplitude in m/s^2 or m.
    level_tolerance_db : float
        Dead band of the level loop: inside it the drive is left alone.
    max_step_db : float
        Largest drive change per step (ramp-rate limit).
    max_drive_vpp, initial_drive_vpp : float
        Hard maximum and starting generator amplitude, V peak-to-peak.
    alarm_db, abort_db : float
        A level error beyond ``alarm_db`` is logged and the point re-measured;
        one still beyond ``abort_db`` aborts the sweep.
    max_level_retries : int
        Re-measurements of a point whose level is outside the alarm window.
    samples_per_cycle : int
        Requested sampling density (at least 12: harmonics up to the 5th).
    max_points : int
        Cap on samples per channel and record; long records get fewer samples per cycle.
    min_points : int
        Floor on samples per record (short records get more samples per cycle); 100 is
        the smallest record an InfiniiVision transfers.
    record_quantum : float
        0: every record is exactly a whole number of cycles (a new timebase every step).
        q > 0 (default 0.05): the record length is rounded up to a geometric grid of ratio
        ``1 + q``, so neighbouring frequencies share one timebase and one transfer preamble
        (6 round trips fewer per step) at the cost of up to ``q`` longer records (2 % more
        signal time over the standard plan); the sine fit is unbiased for the resulting
        non-integer cycle counts.
    initial_range_v : float
        Starting full-scale range of every digitizer channel, V.
    max_range_v : float
        Largest range the runner steps up to on overload.
    max_overload_retries : int
        Range-up and re-measure attempts of one point.
    monitor_drive : bool
        Also record the drive monitor channel (when wired); costs one transfer per step
        and is not needed for M.
    acquisition : {"block", "step"}
        "block" (default): runs of neighbouring points are stepped by the generator's own
        clock (a frequency list), one scope segment per point, one transfer per channel per
        block (app/blocks.py groups them); a point that fails its checks is measured again
        on its own. "step": every point set, recorded and transferred on its own.
    keep_raw_records : bool
        Also store each kept point's raw record (every channel's samples, compressed) in
        the run file, for the scope view of a stored run; off by default (its size per
        sweep is in the README).
    """

    # Defaults at the knee of the run-time/error front (docs/bench/sweep.md): 10 settle
    # cycles suffice for the broad modes, the adaptive check waits longer only near the
    # sharp ones (Q = 1/(xi f) reaches 70 below 1 kHz); 10 measure cycles then leave noise.
    settle_cycles: float = 10.0
    settle_min_s: float = 0.0
    measure_cycles: float = 10.0
    measure_min_s: float = 0.0
    adaptive_settle: bool = True
    settle_tolerance: float = 1e-3
    settle_max_s: float = 0.5
    level_kind: str = "acceleration"
    level_value: float = 10.0
    level_tolerance_db: float = 0.5
    max_step_db: float = 6.0
    max_drive_vpp: float = 2.0
    initial_drive_vpp: float = 0.05
    alarm_db: float = 3.0
    abort_db: float = 6.0
    max_level_retries: int = 8
    samples_per_cycle: int = 16
    max_points: int = 4000
    min_points: int = 100
    record_quantum: float = 0.05
    initial_range_v: float = 1.0
    max_range_v: float = 40.0
    max_overload_retries: int = 3
    monitor_drive: bool = True
    acquisition: str = "block"
    keep_raw_records: bool = False

    def __post_init__(self):
        above_zero = ("measure_cycles", "level_value", "level_tolerance_db", "max_step_db",
                      "max_drive_vpp", "initial_drive_vpp", "initial_range_v", "max_points")
        for f in fields(self):
            if f.type in ("float", "int"):
                check = positive if f.name in above_zero else non_negative
                check(getattr(self, f.name), f.name, PlanError)
        if self.level_kind not in ("acceleration", "displacement"):
            raise PlanError(f"level_kind = {self.level_kind!r}; use 'acceleration' or 'displacement'")
        if self.acquisition not in ("block", "step"):
            raise PlanError(f"acquisition = {self.acquisition!r}; use 'block' or 'step'")
        if self.min_points > self.max_points:
            raise PlanError(f"min_points = {self.min_points} exceeds max_points = {self.max_points}")
        if not self.alarm_db < self.abort_db:
            raise PlanError(f"alarm_db = {self.alarm_db} must be below abort_db = {self.abort_db}")
        if self.initial_drive_vpp > self.max_drive_vpp:
            raise PlanError(f"initial_drive_vpp = {self.initial_drive_vpp} V exceeds "
                            f"max_drive_vpp = {self.max_drive_vpp} V; lower it")
        if self.samples_per_cycle < MIN_SAMPLES_PER_CYCLE:
            raise PlanError(f"samples_per_cycle = {self.samples_per_cycle} is below "
                            f"{MIN_SAMPLES_PER_CYCLE} (needed to resolve harmonic {HIGHEST_HARMONIC})")

    def settle_s(self, frequency_hz):
        """Settle time in s at ``frequency_hz`` (the larger of cycles and floor)."""
        return np.maximum(self.settle_cycles / np.asarray(frequency_hz, float), self.settle_min_s)

    def measure_cycles_at(self, frequency_hz):
        """Whole cycles recorded at ``frequency_hz`` (at least one)."""
        f = np.asarray(frequency_hz, float)
        return np.maximum(np.ceil(np.maximum(self.measure_cycles, self.measure_min_s * f) - 1e-9), 1)

    def measure_s(self, frequency_hz):
        """Record length in s at ``frequency_hz``: whole cycles, at least the floor
        (rounded up to the ``record_quantum`` grid when that is set)."""
        exact = self.measure_cycles_at(frequency_hz) / np.asarray(frequency_hz, float)
        if self.record_quantum == 0:
            return exact
        step = math.log1p(self.record_quantum)
        return np.exp(np.ceil(np.log(exact) / step - 1e-9) * step)

    def record(self, frequency_hz: float) -> RecordDesign:
        """Record to request at one frequency; points capped at ``max_points``.

        With a ``record_quantum`` the points depend on the cycle count only, so records on
        one grid step are identical requests.
        """
        cycles = int(self.measure_cycles_at(frequency_hz))
        points = math.ceil(self.samples_per_cycle * cycles * (1 + self.record_quantum) - 1e-9)
        return RecordDesign(cycles, float(self.measure_s(frequency_hz)),
                            int(min(self.max_points, max(self.min_points, points))))

    def target_acceleration(self, frequency_hz):
        """Cup acceleration amplitude in m/s^2 that meets the level target at ``frequency_hz``."""
        if self.level_kind == "acceleration":
            return np.broadcast_to(float(self.level_value), np.shape(frequency_hz)).astype(float)
        return (2 * np.pi * np.asarray(frequency_hz, float)) ** 2 * self.level_value


@dataclass(frozen=True)
class DeviceLimits:
    """What the rig can do, gathered from the drivers and the rig config (SI).

    ``shaker`` holds the drive frequencies the whole rig allows (the generator's range too).
    ``moving_mass_kg`` (cup + sample, if known) lets the dry check test the force rating.
    """

    shaker: ShakerLimits
    max_sample_rate_hz: float
    max_record_points: int
    moving_mass_kg: float | None = None


def workload_problems(plan: FrequencyPlan, settings: SweepSettings) -> list[str]:
    """What makes a sweep unreasonably long, whatever the rig (empty list if nothing)."""
    f = plan.frequencies()
    signal_s = float(np.sum(settings.settle_s(f) + settings.measure_s(f)))
    if signal_s > MAX_SWEEP_SIGNAL_S:
        return [f"settling and measuring take {signal_s / 3600:.3g} h, more than "
                f"{MAX_SWEEP_SIGNAL_S / 3600:g} h per sweep; lower the settle and measure "
                "cycles or times"]
    return []


def check_workload(plan: FrequencyPlan, settings: SweepSettings) -> None:
    """Refuse a sweep that would run for more than a day (before any rig is opened).

    Raises
    ------
    PlanError
    """
    problems = workload_problems(plan, settings)
    if problems:
        raise PlanError("; ".join(problems))


def check_plan(plan: FrequencyPlan, settings: SweepSettings, limits: DeviceLimits) -> None:
    """Dry-check a plan against every device limit before any hardware is touched.

    Raises
    ------
    PlanError
        Listing every violation found, one per line.
    """
    f = plan.frequencies()
    lo, hi = float(f.min()), float(f.max())
    shaker = limits.shaker
    problems = []
    if lo < shaker.min_frequency_hz or hi > shaker.max_frequency_hz:
        problems.append(f"frequencies {lo:g}..{hi:g} Hz leave the rig range "
                        f"{shaker.min_frequency_hz:g}..{shaker.max_frequency_hz:g} Hz")
    if settings.max_drive_vpp > shaker.max_drive_vpp:
        problems.append(f"max_drive_vpp {settings.max_drive_vpp:g} V exceeds the shaker limit "
                        f"{shaker.max_drive_vpp:g} V")
    accel = settings.target_acceleration(f)
    disp = accel / (2 * np.pi * f) ** 2
    i = int(np.argmax(accel))
    if accel[i] > shaker.max_acceleration_ms2:
        problems.append(f"the level target needs {accel[i]:.3g} m/s^2 at {f[i]:g} Hz, above the "
                        f"shaker's {shaker.max_acceleration_ms2:g} m/s^2; lower level_value")
    i = int(np.argmax(disp))
    if disp[i] > shaker.max_displacement_m:
        problems.append(f"the level target needs {disp[i]:.3g} m displacement at {f[i]:g} Hz, "
                        f"above the shaker stroke {shaker.max_displacement_m:g} m; "
                        "raise start_hz or lower level_value")
    if limits.moving_mass_kg is not None:
        force = accel * limits.moving_mass_kg
        i = int(np.argmax(force))
        if force[i] > shaker.max_force_n:
            problems.append(f"the level target needs about {force[i]:.3g} N at {f[i]:g} Hz for "
                            f"{limits.moving_mass_kg:g} kg, above the shaker's {shaker.max_force_n:g} N")
    rate = settings.samples_per_cycle * hi
    if rate > limits.max_sample_rate_hz:
        problems.append(f"{settings.samples_per_cycle} samples per cycle at {hi:g} Hz need "
                        f"{rate:.3g} Sa/s, above the digitizer's {limits.max_sample_rate_hz:.3g} Sa/s")
    if settings.max_points > limits.max_record_points:
        problems.append(f"max_points {settings.max_points} exceeds the digitizer record "
                        f"{limits.max_record_points} points")
    cycles = settings.measure_cycles_at(f)
    thin = settings.max_points / cycles < MIN_SAMPLES_PER_CYCLE
    if np.any(thin):
        problems.append(f"max_points {settings.max_points} gives under {MIN_SAMPLES_PER_CYCLE} samples "
                        f"per cycle for {int(cycles[thin].max())}-cycle records; raise max_points "
                        "or lower measure_min_s")
    problems.extend(workload_problems(plan, settings))
    if problems:
        if len(problems) == 1:
            raise PlanError(f"the plan exceeds the rig's limits: {problems[0]}")
        raise PlanError("the plan exceeds the rig's limits:\n  - " + "\n  - ".join(problems))


@dataclass(frozen=True)
class DurationEstimate:
    """Estimated sweep duration: physics-bound signal time plus per-step overhead."""

    n_points: int
    signal_s: float
    overhead_s: float

    @property
    def total_s(self) -> float:
        return self.signal_s + self.overhead_s

    def __str__(self) -> str:
        return (f"{self.n_points} points, estimated {self.total_s:.1f} s "
                f"(signal {self.signal_s:.1f} s + overhead {self.overhead_s:.1f} s)")


def estimate_duration(plan: FrequencyPlan, settings: SweepSettings,
                      overhead_per_step_s: float = 0.0) -> DurationEstimate:
    """Estimate a sweep's duration.

    Parameters
    ----------
    plan, settings
        The sweep.
    overhead_per_step_s : float
        Measured instrument I/O and software time per step, s.

    Returns
    -------
    DurationEstimate
        ``signal_s = sum_f [settle_s(f) + measure_s(f)]`` and ``overhead_s = n * overhead``.
    """
    overhead = non_negative(overhead_per_step_s, "overhead_per_step_s", PlanError, unit="s")
    f = plan.frequencies()
    signal = float(np.sum(settings.settle_s(f) + settings.measure_s(f)))
    return DurationEstimate(plan.n_points, signal, plan.n_points * overhead)
