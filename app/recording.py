"""One sweep measured into a run file: the runner on the rig, the writer subscribed.

Used by every sweep that ends in a file: a campaign's runs, the calibration runs (empty cup,
known mass), ``effmass sweep`` and ``effmass replay``.
"""

from __future__ import annotations

from collections.abc import Callable

from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.runner import SweepRunner
from effmass.app.storage.runfile import RunFileWriter


def sweep_to_file(rig, writer: RunFileWriter, plan: FrequencyPlan, settings: SweepSettings,
                  cup_mass=0.0, start_index: int = 0, calibrations=(), metadata=None,
                  progress: Callable | None = None, execute: Callable | None = None):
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

    Returns
    -------
    app.runner.RunSummary
        The writer is closed whatever ends the sweep.
    """
    subscribers = [writer] + ([progress] if progress is not None else [])
    runner = SweepRunner(rig, plan, settings, cup_mass=cup_mass, clock=rig.clock,
                         subscribers=subscribers, calibrations={r.kind: r for r in calibrations})
    try:
        if execute is not None:
            return execute(runner, start_index, metadata)
        return runner.run(start_index=start_index, metadata=metadata)
    finally:
        writer.close()  # a no-op after RunStop; keeps the lock from outliving a failure
