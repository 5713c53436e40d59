"""What several subcommands share: calibration records, new result files, calibration sweeps."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from effmass.app.calibration.cup_mass import CupMassCalibration, cup_mass_from_run
from effmass.app.errors import StorageError
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.progress import ProgressBar
from effmass.app.records import CalibrationRecord

if TYPE_CHECKING:
    from effmass.app.calibration.press import PressCalibration


def cup_mass_record(path) -> CupMassCalibration:
    return CupMassCalibration.from_record(CalibrationRecord.load(path))


def press_record(path) -> PressCalibration:
    # Imported here: the commands without a press calibration (a sweep) start without scipy.
    from effmass.app.calibration.press import PressCalibration

    return PressCalibration.from_record(CalibrationRecord.load(path))


def writable_new_file(path) -> Path:
    """``path`` as a Path whose folder exists; refuses to overwrite a result."""
    path = Path(path)
    if path.exists():
        raise StorageError(f"{path} exists already; give a new file name (results are never "
                           "overwritten)")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StorageError(f"cannot create the folder {path.parent} ({exc.strerror}); "
                           "choose a writable place") from None
    return path


def _fields_of(cls, stored) -> dict:
    names = {f.name for f in dataclasses.fields(cls)}
    return {k: v for k, v in stored.items() if k in names}


def plan_and_settings_of(run) -> tuple[FrequencyPlan, SweepSettings]:
    """The plan and settings a run file was measured with (to resume it unchanged)."""
    return (FrequencyPlan(**_fields_of(FrequencyPlan, run.plan)),
            SweepSettings(**_fields_of(SweepSettings, run.settings)))


def calibrate_cup(rig, path, plan, settings, form="constant") -> CupMassCalibration:
    """M_c from a sweep of the empty cup stored at ``path`` (M = 0, so F/a = M_c)."""
    from effmass.app.recording import calibration_sweep

    return cup_mass_from_run(calibration_sweep(rig, path, "empty cup", plan, settings,
                                               progress=ProgressBar()), form=form)


def sweep_executor(args):
    """How a sweep runs: under the live window with ``--gui``, else on this thread."""
    if not getattr(args, "gui", False):
        return None

    def live(runner, start_index, metadata):
        from effmass.app.gui.live_view import run_with_live_view
        return run_with_live_view(runner, start_index=start_index, metadata=metadata)

    return live
