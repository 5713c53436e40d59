"""Closed-loop drive level of a stepped-sine sweep (pure functions).

The drive for the next step is computed from the response just measured, as a vibration
controller's auto-level does: ``drive_next = drive * target(f_next) / achieved``, left alone
inside a dead band of ``level_tolerance_db``, changed by at most ``max_step_db`` per step
(ramp-rate limit) and never above ``max_drive_vpp``. The controlled quantity is the cup
acceleration ``a = (a1 + a2)/2``; a displacement target ``x`` becomes ``a = w^2 x``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from effmass.app.plan import SweepSettings

OK, ADJUST, ALARM, ABORT = "ok", "adjust", "alarm", "abort"


@dataclass(frozen=True)
class LevelStep:
    """Verdict on one measured point and the drive for the next record.

    ``status`` is "ok" (inside the dead band), "adjust" (outside it, inside the alarm
    window), "alarm" (beyond ``alarm_db``) or "abort" (beyond ``abort_db``).
    ``error_db = 20 log10(achieved / target)`` at the measured frequency.
    """

    drive_vpp: float
    error_db: float
    status: str


def _db(ratio: float) -> float:
    return 20.0 * math.log10(ratio) if ratio > 0 else -math.inf


def level_step(settings: SweepSettings, drive_vpp: float, achieved_ms2: float,
               frequency_hz: float, next_frequency_hz: float | None = None) -> LevelStep:
    """Judge the level of a measured point and choose the next drive.

    Parameters
    ----------
    settings : SweepSettings
        Target, dead band, ramp limit, maximum drive, alarm and abort windows.
    drive_vpp : float
        Generator amplitude of the measured point, V peak-to-peak.
    achieved_ms2 : float
        Measured cup acceleration amplitude ``|a|``, m/s^2.
    frequency_hz : float
        Frequency of the measured point, Hz.
    next_frequency_hz : float, optional
        Frequency of the next record (default: the same, for a re-measurement).

    Returns
    -------
    LevelStep
        The next drive assumes the drive-to-acceleration gain changes little between
        neighbouring frequencies, which holds for 10 Hz steps well inside a resonance width.
    """
    f_next = frequency_hz if next_frequency_hz is None else next_frequency_hz
    achieved = abs(float(achieved_ms2)) if math.isfinite(achieved_ms2) else 0.0
    error = _db(achieved / float(settings.target_acceleration(frequency_hz)))
    if abs(error) <= settings.level_tolerance_db:
        status = OK
    elif abs(error) <= settings.alarm_db:
        status = ADJUST
    elif abs(error) <= settings.abort_db:
        status = ALARM
    else:
        status = ABORT
    predicted = _db(achieved / float(settings.target_acceleration(f_next)))
    if abs(predicted) <= settings.level_tolerance_db:
        return LevelStep(float(drive_vpp), error, status)
    change_db = min(max(-predicted, -settings.max_step_db), settings.max_step_db)
    drive = min(drive_vpp * 10.0 ** (change_db / 20.0), settings.max_drive_vpp)
    return LevelStep(float(drive), error, status)
