"""Runs recorded into run files: the adapter between the runner's events and storage.

:class:`RunRecorder` subscribes to a run's events and gives the run-file writer what it stores
(the header at the start, per-point values by dataset path, the final status), so storage
never imports the events and the runner never imports storage. :func:`sweep_to_file` measures
one sweep into a file: a campaign's runs, the calibration runs (empty cup, known mass),
``effmass sweep`` and ``effmass replay``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.errors import MeasurementError
from effmass.app.events import PointMeasured, RunStart, RunStop, StepRecord
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.runner import SweepRunner
from effmass.app.storage import layout
from effmass.app.storage.builder import RunHeader, as_record
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import Sample

PLAUSIBLE_FRACTION = 0.01
"""A force under 1 % of what the cup alone needs, or an acceleration under 1 % of the level
target, is no measurement (a calibrated rig reads both within a few percent)."""
IMPLAUSIBLE_POINTS = 3
"""Implausible points in a row that stop a sweep (one can be a glitch the retries miss)."""


class RunRecorder:
    """Event subscriber storing a run through ``writer``.

    Parameters
    ----------
    writer : RunFileWriter
        A new writer, or one from :meth:`RunFileWriter.resume`.
    """

    def __init__(self, writer: RunFileWriter):
        self.writer = writer

    def __call__(self, event) -> None:
        if isinstance(event, RunStart):
            self.writer.begin(header_of(event), event.resume_index)
        elif isinstance(event, PointMeasured):
            self.writer.add_point(event.index, point_values(event))
        elif isinstance(event, RunStop):
            self.writer.close(event.status)
        elif isinstance(event, StepRecord):
            # Kept only if the run keeps raw records; written with the points at idle().
            self.writer.add_raw(event.index, event.dt, event.volts)
        else:
            self.writer.flush()  # a pause or a message: no point waits through it

    def idle(self) -> None:
        """The event bus ran empty: let the writer write what it holds (see its ``idle``)."""
        self.writer.idle()


def header_of(event: RunStart) -> RunHeader:
    """What a run file stores once, from the run's start event."""
    return RunHeader(
        run_id=event.run_id, frequencies_hz=event.plan.frequencies(),
        plan=dataclasses.asdict(event.plan), settings=dataclasses.asdict(event.settings),
        level_kind=event.settings.level_kind, instruments=dict(event.instruments),
        metadata=dict(event.metadata),
        records=[as_record(c) for c in event.calibrations.values()])


def point_values(event: PointMeasured) -> dict[str, object]:
    """One point's values by per-point dataset path (``app.storage.layout``)."""
    values = {layout.M1.path: event.mass.real, layout.M2.path: event.mass.imag}
    for attribute, field in layout.EVENT_FIELDS.items():
        values[field.path] = getattr(event, attribute)
    q = event.quality
    for name in layout.QUALITY_PER_CHANNEL:
        per_channel = getattr(q, name)
        for channel in SIGNAL_ROLES:
            values[f"{layout.QUALITY}/{name}_{channel}"] = per_channel.get(channel)
    for name in layout.QUALITY_SCALARS:
        values[f"{layout.QUALITY}/{name}"] = getattr(q, name)
    return values


class SensorPlausibility:
    """Event subscriber that stops a sweep whose force or acceleration cannot be real.

    The cup alone needs ``M_c |a|`` of force: a force far below it (under
    ``PLAUSIBLE_FRACTION`` of it) at ``IMPLAUSIBLE_POINTS`` points in a row is a force gauge
    read with a wrong sensitivity (a unit slip of 1000), a broken cable or a wrong channel;
    likewise an acceleration under ``PLAUSIBLE_FRACTION`` of the level target. Such a run would
    "complete" with M = -M_c everywhere. The runner stops the run when a subscriber raises
    (``SubscriberFailed``), with every point before on disk.

    Parameters
    ----------
    cup_mass : float or callable
        ``M_c`` in kg or a function of frequency; 0 (the empty-cup calibration) checks the
        acceleration only.
    settings : SweepSettings
        Its level target is what the acceleration is compared with.
    """

    def __init__(self, cup_mass, settings: SweepSettings):
        self._cup_mass = cup_mass
        self._settings = settings
        self._run = 0

    def __call__(self, event) -> None:
        if not isinstance(event, PointMeasured):
            return
        f = event.frequency_hz
        accel = abs(0.5 * (event.accel1 + event.accel2))
        cup = float(np.max(self._cup_mass(f))) if callable(self._cup_mass) else float(self._cup_mass)
        target = float(self._settings.target_acceleration(f))
        problem = None
        if accel < PLAUSIBLE_FRACTION * target:
            problem = (f"the cup acceleration reads {accel:.3g} m/s^2 at {f:g} Hz against a level "
                       f"target of {target:.3g} m/s^2: check the accelerometers' sensitivity in "
                       "sensors.toml, their cables and channels")
        elif cup > 0 and abs(event.force) < PLAUSIBLE_FRACTION * cup * accel:
            problem = (f"the force reads {abs(event.force):.3g} N at {f:g} Hz where the cup alone "
                       f"({cup * 1e3:.4g} g) needs {cup * accel:.3g} N: check the force gauge's "
                       "sensitivity in sensors.toml, its cable and channel")
        self._run = self._run + 1 if problem else 0
        if self._run >= IMPLAUSIBLE_POINTS:
            raise MeasurementError(f"{problem}; the sweep was stopped (resume it once fixed)")


def sweep_to_file(rig, writer: RunFileWriter, plan: FrequencyPlan, settings: SweepSettings,
                  cup_mass=0.0, start_index: int = 0, calibrations=(), metadata=None,
                  progress: Callable | None = None, execute: Callable | None = None,
                  sample_mass_kg: float | None = None):
    """Measure one sweep on ``rig`` into ``writer``'s run file (also for calibration runs).

    Parameters
    ----------
    rig : app.rig.Rig
        The opened rig; its ``clock`` times the sweep.
    writer : RunFileWriter
        A new writer, or one from :meth:`RunFileWriter.resume` (then ``start_index`` is its
        ``resume_index``).
    plan, settings
        The sweep.
    cup_mass : float or callable
        ``M_c`` in kg, or a function of frequency (``CupMassCalibration.mass_at``);
        0 for the empty-cup calibration run.
    start_index : int
        First plan point to measure.
    calibrations : iterable of CalibrationRecord
        Embedded in the run file.
    metadata : mapping, optional
        Stored as the run's metadata.
    progress : callable, optional
        Extra event subscriber.
    execute : callable, optional
        ``execute(runner, start_index, metadata) -> RunSummary`` runs the sweep, e.g. under
        a live window (``app.gui.live_view.run_with_live_view``); default ``runner.run``.
    sample_mass_kg : float, optional
        Static mass of the sample, kg, for the dry check's force; default the new
        writer's sample (a resumed writer's sample is in its file: pass it).

    Returns
    -------
    app.runner.RunSummary
        The writer is closed whatever ends the sweep.
    """
    subscribers = ([RunRecorder(writer), SensorPlausibility(cup_mass, settings)]
                   + ([progress] if progress is not None else []))
    if sample_mass_kg is None and writer.sample is not None:
        sample_mass_kg = writer.sample.static_mass_kg
    runner = SweepRunner(rig, plan, settings, cup_mass=cup_mass, clock=rig.clock,
                         subscribers=subscribers, calibrations={r.kind: r for r in calibrations},
                         sample_mass_kg=sample_mass_kg)
    try:
        if execute is not None:
            return execute(runner, start_index, metadata)
        return runner.run(start_index=start_index, metadata=metadata)
    finally:
        writer.close()  # a no-op after RunStop; keeps the lock from outliving a failure


def calibration_sweep(rig, path, what: str, plan: FrequencyPlan, settings: SweepSettings,
                      cup_mass=0.0, calibrations=(), static_mass_kg=None,
                      progress: Callable | None = None, execute: Callable | None = None):
    """A sweep of calibration contents (``what``: empty cup, solid mass) into a new run file
    ``path``; returns its ``RunData`` (``progress``, ``execute`` as :func:`sweep_to_file`)."""
    writer = RunFileWriter(path, Sample(material=what, static_mass_kg=static_mass_kg),
                           calibrations=calibrations)
    sweep_to_file(rig, writer, plan, settings, cup_mass=cup_mass, calibrations=calibrations,
                  progress=progress, execute=execute)
    return read_run(path)
