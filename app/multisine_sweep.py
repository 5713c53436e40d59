"""The multisine mode: the whole M(f) from a few periods of one odd random-phase multisine.

The generator plays one period of the multisine from its arbitrary-waveform memory
(:meth:`drivers.shaker.Shaker.play_waveform`); the scope, triggered by the generator's sync at
the start of a period, records whole periods of every channel ``settle_periods`` after the
drive last changed; leading periods that still carry a transient are dropped and recorded
again. ``analysis.multisine`` gives M per excited line with its noise std from the scatter of
the periods (the scope's clock offset against the generator's taken out), and per band the
nonlinear distortion at the detection lines against the noise. The level is chosen against
the shaker's limits: a one-period record at a low drive measures the response per volt, the
drive is set so that the peak cup acceleration is ``peak_fraction`` of the shaker's limit
(and the drive, the stroke and the force within theirs), and the measurement's own record
checks it (a response that is not linear is measured again at a corrected drive). A
digitizer reply that comes late (the reply guard switched the drive off) costs that record:
the drive goes back on and the record is measured again after its settle. The run file is
the standard layout (one point per excited line, on the multisine's own grid) with ``mode``
= ``multisine`` and the distortion per band in the run metadata; the shaker is made safe
whatever ends the measurement.

The operator stops it as a stepped run: :class:`MultisineRun` takes ``abort`` from any thread
(the window's Abort, a closed window: the runner's ``app.run_state.RunControl``), checked
before every record; during a record's wait the abort switches the drive off at once through
the reply guard (:meth:`app.rig.Rig.cut_drive_now`), that record is not used and the run
ends. Ctrl-C (or SIGTERM, SIGHUP: ``app.stop_signals``) interrupts the wait itself. Either way
the shaker is made safe first and the run file is written with status ``aborted``: the lines
of the last settled full record when there was one (fewer periods than asked), else none.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from effmass.analysis.errors import AnalysisError
from effmass.analysis.multisine import (
    join,
    lines_from_spectra,
    minimise_crest_factor,
    odd_multisine,
    period_spectra,
    transient_periods,
)
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.spectrum import Spectrum
from effmass.app.errors import PlanError, RunStateError, SweepAborted
from effmass.app.events import EventBus, LogMessage, RunStop
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.run_state import END_REQUESTS, Request, RunControl, RunState
from effmass.app.runner import LATE_REPLIES
from effmass.app.stop_signals import interrupted_by, shielded
from effmass.app.storage import layout
from effmass.app.storage.builder import RunHeader, as_record, write_complete_run
from effmass.app.storage.sample import LoadState, Sample
from effmass.drivers.reply_guard import ReplyOverdue

log = logging.getLogger(__name__)

MODE = "multisine"
ARB_NAME = "EFFMS"
COMPUTE_S_PER_SAMPLE = 1e-4
"""Allowance for producing a record, s per sample and channel, on top of its length: the
emulated scope synthesises every line of the multisine in the same interpreter (seconds for a
few 1e4 samples on a loaded machine; the reply guard would otherwise take it for a dead
scope)."""
RECORD_POINTS = 65536
"""Most points of one record per channel (the InfiniiVision's ``:WAVeform:POINts`` maximum
as emulated; more periods than fit are recorded in several records)."""


@dataclass(frozen=True)
class MultisineOptions:
    """How the multisine is built and measured.

    Parameters
    ----------
    f0_hz : float
        Resolution (1 / period), Hz: the odd lines are a grid of ``2 f0`` (5 Hz: 10 Hz).
    periods : int
        Periods averaged (at least 2: the noise is their scatter).
    settle_periods : int
        Whole periods between the last change of the drive and the record (what has passed
        since counts); leading periods that still differ from the later ones beyond their
        noise (``analysis.multisine.transient_periods``) are dropped and recorded again.
    samples_per_period : int
        Scope samples per period (the record's dt is ``1 / (f0 n)``).
    arb_rate_sa_s : float
        Generator sample rate of the waveform, Sa/s (its points: ``rate / f0``).
    peak_fraction : float
        Peak cup acceleration as a fraction of the shaker's limit.
    probe_vpp : float
        Drive of the first record that measures the response per volt, V.
    seed : int
        Phases and detection lines of the multisine.
    target_rel_std : float
        When > 0, the std(|omega*|)/|omega*| of the pole fit (``effmass analyze``'s) to reach:
        more periods are recorded while the fit says it is not reached and more periods
        still lower it (0: ``periods`` only).
    max_periods : int
        Most periods averaged for ``target_rel_std``.
    time_budget_s : float or None
        Most measurement time (instrument clock, s, from the first record) the periods for
        ``target_rel_std`` may take: no record of more periods starts that would end after it
        (the level's records and the first ``periods`` are measured whatever it is).
    """

    f0_hz: float = 5.0
    periods: int = 4
    settle_periods: int = 1
    samples_per_period: int = 8000
    arb_rate_sa_s: float = 100e3
    peak_fraction: float = 0.5
    probe_vpp: float = 0.05
    seed: int = 0
    target_rel_std: float = 0.0
    max_periods: int = 32
    time_budget_s: float | None = None

    def __post_init__(self):
        if not self.periods >= 2 or int(self.periods) != self.periods:
            raise PlanError(f"periods = {self.periods!r}: average at least 2 whole periods")
        if self.periods * self.samples_per_period > RECORD_POINTS:
            raise PlanError(f"{self.periods} periods of {self.samples_per_period} samples do not "
                            f"fit in one record of at most {RECORD_POINTS} points")
        if self.settle_periods < 0 or int(self.settle_periods) != self.settle_periods:
            raise PlanError(f"settle_periods = {self.settle_periods!r}: a whole number >= 0")
        if not 0 <= self.target_rel_std < 1:
            raise PlanError(f"target_rel_std = {self.target_rel_std!r}: a relative std in [0, 1)")
        if int(self.max_periods) != self.max_periods or self.max_periods < self.periods:
            raise PlanError(f"max_periods = {self.max_periods!r}: a whole number >= periods")
        budget = self.time_budget_s
        if budget is not None and not (math.isfinite(budget) and budget > 0):
            raise PlanError(f"time budget {budget!r} s must be a positive number of seconds")
        if budget is not None and self.target_rel_std == 0:
            raise PlanError("a multisine's time budget bounds the periods for a target "
                            "uncertainty (--target-uncertainty); give one too")
        if not 0 < self.peak_fraction <= 1:
            raise PlanError(f"peak_fraction = {self.peak_fraction!r}: between 0 and 1")
        for name in ("f0_hz", "arb_rate_sa_s", "probe_vpp"):
            if not getattr(self, name) > 0:
                raise PlanError(f"{name} = {getattr(self, name)!r} must be positive")


@dataclass(frozen=True)
class MultisineResult:
    """How a multisine measurement ended: its file, lines, time, distortion per band, the
    periods averaged, and for a target uncertainty the fit's std reached and why no more
    periods were taken."""

    path: Path
    n_lines: int
    sweep_s: float
    drive_vpp: float
    crest_factor: float
    band_edges_hz: tuple
    distortion_ratio: tuple
    distortion_flagged: tuple
    periods: int
    achieved_rel_std: float | None
    target_stop: str | None
    status: str = "completed"
    reason: str = "all periods measured"


def _record(rig, roles, periods: int, n: int, period_s: float, settle_s: float):
    """One triggered record of ``periods`` whole periods after ``settle_s``, in SI per role."""
    scope = rig.digitizer
    scope.set_segments(None)
    scope.set_trigger_delay(settle_s)
    scope.set_record(periods * period_s, periods * n)
    channels = [rig.channels[r] for r in roles]
    # The record waits for the next period's sync and the settle before it starts; a long
    # record also takes the (simulated) scope a while to produce: COMPUTE_S_PER_SAMPLE.
    scope.digitize(channels, settle_s + (periods + 1) * period_s
                   + COMPUTE_S_PER_SAMPLE * periods * n * len(channels))
    capture = scope.fetch(channels)
    if abs(capture.dt * n - period_s) > 1e-9 * period_s:
        raise PlanError(f"the digitizer samples every {capture.dt:.6g} s, not {n} samples per "
                        f"{period_s:g} s period; choose samples_per_period for its rates")
    si = {r: np.asarray(capture.volts[rig.channels[r]], float) / rig.volts_per_unit[r]
          for r in roles}
    return si, {r: capture.overload.get(rig.channels[r], False) for r in roles}


class _Drive:
    """The playing multisine's records, each taken after the settle since the drive last
    changed and measured again when a digitizer reply came late (the reply guard switched
    the drive off meanwhile: that record is not used, the drive goes back on and settles
    afresh)."""

    def __init__(self, rig, roles, n: int, period_s: float, vpp: float, control: RunControl,
                 bus: EventBus):
        self.rig, self.roles, self.n, self.period_s = rig, roles, n, period_s
        self.vpp = vpp
        self.changed_at = rig.clock.now()
        self.late_replies = 0
        self.control, self.bus = control, bus
        self.records = 0

    def check_abort(self) -> None:
        if self.control.state is RunState.STOPPING:
            raise SweepAborted(self.control.reason)

    def set(self, vpp: float) -> None:
        self.rig.shaker.set_waveform_amplitude(vpp)
        self.vpp, self.changed_at = vpp, self.rig.clock.now()

    def record(self, periods: int, settle_periods: int):
        """``periods`` whole periods, ``settle_periods`` after the last change (what has
        passed since counts, in whole periods); SI per role and overload per role."""
        for late in range(LATE_REPLIES):
            self.check_abort()
            passed = (self.rig.clock.now() - self.changed_at) / self.period_s
            settle = max(0, math.ceil(settle_periods - passed - 1e-9))
            self.records += 1
            self.bus.publish(LogMessage("info", f"multisine record {self.records}: {periods} "
                                                f"period(s) at {self.vpp:.3g} Vpp"))
            try:
                return _record(self.rig, self.roles, periods, self.n, self.period_s,
                               settle * self.period_s)
            except ReplyOverdue as exc:
                self.check_abort()  # the abort cut the drive: not back on
                if late == LATE_REPLIES - 1:
                    raise
                self.late_replies += 1
                log.warning("%s; the multisine record is measured again", exc)
                self.set(self.vpp)
        raise AssertionError("unreachable: the last late reply is raised")


def _spectra(si, n: int, ms):
    return period_spectra(si["force"], 0.5 * (si["accel1"] + si["accel2"]), n, ms)


def _settled(drive: _Drive, si, ms):
    """The record's period spectra without the leading periods that still carry a
    transient (`transient_periods`), those recorded again (at least 2, for the clock's
    drift) and joined; None if that record clipped."""
    spectra = _spectra(si, drive.n, ms)
    leading = transient_periods(spectra)
    if not leading:
        return spectra
    log.info("the multisine's first %d period(s) still settled: measured again", leading)
    more, overload = drive.record(max(leading, 2), 0)
    if any(overload.values()):
        return None
    return join([spectra.drop(leading), _spectra(more, drive.n, ms)])


def _rel_std(spectra, ms, cup, static_mass_kg) -> float:
    """std(|omega*|)/|omega*| of the pole fit of the lines so far (inf: no resonance found)."""
    est = lines_from_spectra(spectra, ms, cup_mass_kg=cup)
    try:
        fit = fit_poles(Spectrum(est.f_hz, est.mass, mass_std=est.mass_std,
                                 static_mass_kg=static_mass_kg))
    except AnalysisError:
        return math.inf
    return float(fit.abs_omega_star_std / fit.abs_omega_star)


def _more_periods(drive: _Drive, spectra, ms, options: MultisineOptions, cup, static_mass_kg,
                  deadline: float):
    """``spectra`` and as many more periods as the fit says ``options.target_rel_std`` needs.

    The fit's std has a noise part, whose variance falls as 1/P, and a model part (the model
    order's, ``analysis.poles``) that more periods do not lower: with ``s`` the std of all
    ``P`` periods and ``h`` that of their last half, ``n^2 = h^2 - s^2`` is the noise's share
    and ``m^2 = s^2 - n^2`` the rest. Periods are planned to ``P n^2 / (target^2 - m^2)`` (at
    most ``max_periods``, one scope record at a time) and none where the rest alone is above
    the target, nor beyond the clock time ``deadline`` (a record waits up to a period for the
    sync). Returns the spectra, the fit's std reached and why no more periods were taken."""
    rel = _rel_std(spectra, ms, cup, static_mass_kg)
    reason = "target reached"
    while rel > options.target_rel_std:
        if options.max_periods - spectra.periods < 2:     # a record is 2 periods or more
            reason = f"max_periods ({options.max_periods}) reached"
            break
        left = (math.floor((deadline - drive.rig.clock.now()) / drive.period_s + 1e-9) - 1
                if math.isfinite(deadline) else math.inf)
        if left < 2:
            reason = "time budget spent"
            break
        p = spectra.periods
        if p < 4:       # a half of fewer than 2 periods has no scatter: take the std as noise
            noise2, model2 = rel**2, 0.0
        else:
            half = _rel_std(spectra.drop(p - p // 2), ms, cup, static_mass_kg)
            noise2 = min(max(half**2 - rel**2, 0.0) * (p // 2) / (p - p // 2), rel**2)
            model2 = rel**2 - noise2
        room = options.target_rel_std**2 - model2
        if room <= 0 or not math.isfinite(rel):
            log.info("the multisine's omega* std %.3g is not noise that more periods lower "
                     "(%.0f %% of its variance); target %.3g not reached", rel,
                     100 * noise2 / rel**2 if math.isfinite(rel) else 0, options.target_rel_std)
            reason = "the std is not noise that more periods lower"
            break
        want = math.ceil(p * noise2 / room)
        # At least 2 periods a record (the clock's drift), within max_periods and the budget.
        extra = min(max(want - p, 2), RECORD_POINTS // drive.n, options.max_periods - p)
        if want <= p or extra < 2:
            reason = "the fit asks for no more periods"
            break
        extra = min(extra, left)
        si, overload = drive.record(extra, 0)
        if any(overload.values()):
            reason = "a record clipped"
            break
        spectra = join([spectra, _spectra(si, drive.n, ms)])
        rel = _rel_std(spectra, ms, cup, static_mass_kg)
    return spectra, rel, reason


LEVEL_ROUNDS = 12
LEVEL_SETTLE_PERIODS = 1
"""Settle of a level record (its peaks, not its lines, are used), periods."""
LEVEL_STEP = 40.0
"""Largest rise of the drive from one record to the next (the first is a probe); a rise so
capped is checked by a level record, not by the measurement's."""
LEVEL_TOLERANCE = 0.1
"""A record is taken at the right level when the drive the limits allow is within this
(relative) of its own."""


def _allowed_vpp(si, period_s: float, n: int, vpp: float, limits, fraction: float) -> float:
    """The drive at which the peak acceleration, stroke and force of the record ``si`` (taken
    at ``vpp``), scaled in proportion, reach ``fraction`` of the shaker's limits."""
    accel = 0.5 * (si["accel1"] + si["accel2"])
    w = 2 * np.pi * np.fft.rfftfreq(accel.size, period_s / n)
    spectrum = np.fft.rfft(accel)
    disp = np.fft.irfft(np.where(w > 0, -spectrum / np.maximum(w, 1e-30) ** 2, 0), accel.size)
    per_volt = np.array([np.max(np.abs(accel)), np.max(np.abs(disp)),
                         np.max(np.abs(si["force"]))]) / vpp
    allowed = fraction * np.array([limits.max_acceleration_ms2, limits.max_displacement_m,
                                   limits.max_force_n])
    return float(np.min(allowed / np.maximum(per_volt, 1e-30)))


def _ranges_for(rig, roles, si) -> None:
    """Each channel's range for what it saw (full scale 3 times its peak scaled to the new
    drive: headroom for a response that is not quite linear), so the next record neither
    clips nor wastes the ADC's bits."""
    for r in roles:
        peak_v = float(np.max(np.abs(si[r]))) * rig.volts_per_unit[r]
        rig.digitizer.setup_channel(rig.channels[r], max(3.0 * peak_v, 1e-3))


class MultisineRun:
    """One multisine measurement as a run the operator controls, as a ``SweepRunner`` is
    (``execute(run, 0, metadata)`` of :func:`app.recording.sweep_to_file` runs it; events
    go to ``subscribers``): :meth:`abort` from any thread; it cannot pause."""

    def __init__(self, rig, measure, subscribers=()):
        self.rig = rig
        self.subscribers = list(subscribers)
        self._measure = measure
        self._control = RunControl()

    @property
    def state(self) -> RunState:
        return self._control.state

    def pause(self) -> None:
        raise RunStateError(self.state.value, "pause", "a multisine cannot pause (its records "
                            "are one measurement); abort it")

    def resume(self) -> None:
        raise RunStateError(self.state.value, "resume", "a multisine never pauses")

    def abort(self, reason: str = "aborted by the operator") -> None:
        """Stop before the next record; a record being waited for has its drive cut now."""
        if self._control.request(Request.ABORT, reason) is RunState.STOPPING:
            self.rig.cut_drive_now()

    def run(self, start_index: int = 0, metadata=None) -> MultisineResult:
        """Measure (``start_index`` must be 0: a multisine is measured whole)."""
        if start_index:
            raise PlanError("a multisine is one measurement: it cannot start at a later point")
        self._control.request(Request.START)
        stop = RunStop("failed", "", 0)
        with EventBus(self.subscribers) as bus:
            try:
                result = self._measure(self._control, bus, metadata)
                stop = RunStop(result.status, result.reason, result.n_lines)
            except BaseException as exc:
                stop = RunStop("aborted" if isinstance(exc, KeyboardInterrupt) else "failed",
                               interrupted_by(exc) if isinstance(exc, KeyboardInterrupt)
                               else f"{type(exc).__name__}: {exc}", 0)
                raise
            finally:
                self._control.request(END_REQUESTS[stop.status])
                bus.publish(stop)
        return result


def measure_multisine(rig, out, grid: FrequencyPlan, settings: SweepSettings,
                      options: MultisineOptions, *, sample: Sample, load: LoadState = LoadState(),
                      cup_mass=0.0, calibrations=(), metadata=None, progress=None,
                      execute=None) -> MultisineResult:
    """Measure M(f) over ``grid``'s band with one multisine into the run file ``out``.

    Parameters
    ----------
    rig : app.rig.Rig
        Opened; its clock times the measurement.
    out : path-like
        The run file to write (must not exist).
    grid : FrequencyPlan
        Its band (``start_hz..stop_hz``) is the multisine's.
    settings : SweepSettings
        Its ``max_drive_vpp`` caps the drive.
    options : MultisineOptions
    sample, load, cup_mass, calibrations, metadata, progress, execute
        As for a sweep (``cup_mass``: kg, or a function of frequency; ``execute`` is given
        the :class:`MultisineRun`).

    Returns
    -------
    MultisineResult
        Status "completed", or "aborted" by the operator (the file says so too).

    Raises
    ------
    PlanError
        The band or the options cannot be played or recorded.
    InstrumentError
        An instrument failed; the shaker was made safe first.
    KeyboardInterrupt
        After the shaker is safe and the run file was written "aborted".
    """
    measure = functools.partial(_measure, rig, out, grid, settings, options, sample, load,
                                cup_mass, calibrations)
    run = MultisineRun(rig, measure, [progress] if progress is not None else [])
    return execute(run, 0, metadata) if execute is not None else run.run(0, metadata)


def _measure(rig, out, grid, settings, options, sample, load, cup_mass, calibrations,
             control, bus, metadata) -> MultisineResult:
    f = grid.frequencies()
    ms = minimise_crest_factor(odd_multisine(float(f.min()), float(f.max()), options.f0_hz,
                                             seed=options.seed))
    arb_points = int(round(options.arb_rate_sa_s / options.f0_hz))
    wave = ms.samples(arb_points)
    period = ms.period_s
    n = int(options.samples_per_period)
    roles = [r for r in ("force", "accel1", "accel2") if r in rig.channels]
    shaker = rig.shaker
    limits = shaker.limits
    band = (float(ms.frequencies_hz[0]), float(ms.frequencies_hz[-1]))
    cup = cup_mass(ms.frequencies_hz) if callable(cup_mass) else float(cup_mass)
    achieved, stopped = None, None
    drive = _Drive(rig, roles, n, period, options.probe_vpp, control, bus)
    full, spectra, ceiling, aborted_by = False, None, math.inf, None
    t0 = rig.clock.now()
    try:
        drive.check_abort()
        shaker.play_waveform(ARB_NAME, wave, options.arb_rate_sa_s, options.probe_vpp, band)
        for r in roles:
            rig.digitizer.setup_channel(rig.channels[r], settings.initial_range_v)
        # The level: the response per volt of a short probe record scales the drive to the
        # limits, and the record of the measurement itself checks it; a response that is not
        # linear (a softening sample) moves the drive again until it keeps within them.
        for _ in range(LEVEL_ROUNDS):
            if full:
                si, overload = drive.record(options.periods, options.settle_periods)
            else:
                si, overload = drive.record(1, LEVEL_SETTLE_PERIODS)
            if any(overload.values()):
                for r in [r for r, o in overload.items() if o]:
                    rig.digitizer.range_up(rig.channels[r])
                continue
            vpp = drive.vpp
            allowed = _allowed_vpp(si, period, n, vpp, limits, options.peak_fraction)
            wanted = min(allowed, settings.max_drive_vpp, limits.max_drive_vpp)
            _ranges_for(rig, roles, {r: si[r] * wanted / vpp for r in roles})
            target = wanted
            if target < (1 - LEVEL_TOLERANCE) * vpp:
                ceiling = vpp          # beyond the limits here: never this high again
            else:
                # Within the limits; a rise stays below a drive that was beyond them (a
                # response far from linear would otherwise swing between the two).
                target = min(target, LEVEL_STEP * vpp, math.sqrt(vpp * ceiling))
                if target <= (1 + LEVEL_TOLERANCE) * vpp:
                    if full:
                        spectra = _settled(drive, si, ms)
                        if spectra is not None:
                            if options.target_rel_std > 0:
                                spectra, achieved, stopped = _more_periods(
                                    drive, spectra, ms, options, cup, sample.static_mass_kg,
                                    t0 + (options.time_budget_s or math.inf))
                            break
                    full = True
                    continue
            drive.set(target)
            full = target == wanted
        shaker.stop_waveform()
    except SweepAborted as exc:
        aborted_by = exc.reason
    except ReplyOverdue:
        if control.state is not RunState.STOPPING:
            raise
        aborted_by = control.reason  # the abort cut the drive during a setting's exchange
    except KeyboardInterrupt as exc:
        aborted_by = interrupted_by(exc)
        raise
    finally:
        # No stop signal may cut the safe path or the aborted run's file short.
        with shielded():
            rig.safe()
            if aborted_by is not None:
                log.warning("multisine %s: the output is off; %s", aborted_by,
                            "no line was measured" if spectra is None
                            else "the lines of its last settled record are kept")
                aborted = _write(out, grid, settings, options, sample, load, cup, calibrations,
                                 metadata, rig, ms, arb_points, drive, spectra, achieved,
                                 rig.clock.now() - t0, stopped, aborted_by)
    if aborted_by is not None:
        return aborted
    if spectra is None:
        raise PlanError(f"the multisine found no level within the shaker's limits in "
                        f"{LEVEL_ROUNDS} records (last {drive.vpp:.3g} Vpp; a channel clipping or a "
                        "response far from linear); lower peak_fraction")
    return _write(out, grid, settings, options, sample, load, cup, calibrations, metadata, rig,
                  ms, arb_points, drive, spectra, achieved, rig.clock.now() - t0, stopped, None)


def _write(out, grid, settings, options, sample, load, cup, calibrations, metadata, rig, ms,
           arb_points, drive, spectra, achieved, sweep_s, stopped,
           aborted_by) -> MultisineResult:
    """The run file of the lines of ``spectra`` (None: an aborted run without any) and
    the result; ``stopped``: why no more periods were taken for the target, ``aborted_by``:
    why the run was aborted (None: completed)."""
    vpp = drive.vpp
    status = "completed" if aborted_by is None else "aborted"

    def header(frequencies_hz, design) -> RunHeader:
        return RunHeader(
            run_id=uuid.uuid4().hex, frequencies_hz=frequencies_hz,
            plan={**dataclasses.asdict(grid), "mode": MODE}, settings=dataclasses.asdict(settings),
            level_kind=settings.level_kind, instruments=dict(rig.identities()),
            metadata={**dict(metadata or {}), **design},
            records=[as_record(c) for c in calibrations])

    if spectra is None:
        design = {"mode": MODE, "f0_hz": ms.f0_hz, "drive_vpp": vpp, "sweep_time_s": sweep_s,
                  "late_replies": drive.late_replies, "stop_reason": aborted_by}
        path = write_complete_run(out, header(ms.frequencies_hz, design), sample, load, {},
                                  status)
        return MultisineResult(path, 0, sweep_s, vpp, ms.crest_factor(arb_points), (), (), (),
                               0, None, None, status, aborted_by)
    est = lines_from_spectra(spectra, ms, cup_mass_kg=cup)
    lines = est.f_hz
    points = {layout.FREQUENCY.path: lines, layout.M1.path: est.mass.real,
              layout.M2.path: est.mass.imag, layout.M_STD.path: est.mass_std,
              layout.FORCE.path: est.force, layout.ACCEL1.path: est.accel,
              layout.ACCEL2.path: est.accel,
              layout.TIME.path: np.full(lines.size, sweep_s),
              f"{layout.QUALITY}/drive_vpp": np.full(lines.size, vpp)}
    design = {
        "mode": MODE, "f0_hz": ms.f0_hz, "periods": est.periods,
        "settle_periods": options.settle_periods, "crest_factor": ms.crest_factor(arb_points),
        "drive_vpp": vpp, "late_replies": drive.late_replies,
        "target_rel_std": options.target_rel_std, "time_budget_s": options.time_budget_s,
        "target_stop": stopped,
        "achieved_rel_std": achieved if achieved is None or math.isfinite(achieved) else None,
        "clock_error": est.clock_error, "clock_error_std": est.clock_error_std,
        "arb_rate_sa_s": options.arb_rate_sa_s, "arb_points": arb_points,
        "detection_lines": int(ms.detection_odd.size), "sweep_time_s": sweep_s,
        "distortion_band_edges_hz": [float(x) for x in est.band_edges_hz],
        "distortion_to_noise": [None if not np.isfinite(x) else float(x)
                                for x in est.distortion_ratio],
        "distortion_flagged": [bool(x) for x in est.distortion_flagged],
        "distortion_rel": [None if not np.isfinite(x) else float(x) for x in est.distortion_rel],
        **({} if aborted_by is None else {"stop_reason": aborted_by}),
    }
    path = write_complete_run(out, header(lines, design), sample, load, points, status)
    return MultisineResult(path, int(lines.size), sweep_s, vpp, design["crest_factor"],
                           tuple(est.band_edges_hz), tuple(est.distortion_ratio),
                           tuple(est.distortion_flagged), int(est.periods),
                           design["achieved_rel_std"], stopped, status,
                           aborted_by or "all periods measured")
