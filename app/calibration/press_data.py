"""Where press cycles come from: a load/unload run on the Mark-10 stand, or a CSV export.

The run is time-stepped: move down at the set speed reading travel and force every
``sample_interval_s`` of the rig clock (simulated time on the simulated rig), reverse at the
force or travel limit, move back up until the force has fallen below ``release_force_n``,
stop. The stand is stopped whatever ends the run.
"""

from __future__ import annotations

from dataclasses import dataclass

from effmass.app.calibration.press import PressCycle
from effmass.app.errors import CalibrationError
from effmass.common.checks import positive
from effmass.drivers.errors import CsvFormatError
from effmass.drivers.press_csv import load_press_csv


@dataclass(frozen=True)
class PressProcedure:
    """Settings of a press cycle (SI units except the stand's speed, in its mm/min).

    Parameters
    ----------
    speed_mm_per_min : float
        Crosshead speed both ways.
    force_limit_n : float
        Reverse when ``|force|`` reaches this.
    travel_limit_m : float
        Reverse after this much travel from the start, even without the force limit.
    sample_interval_s : float
        Time between readings.
    release_force_n : float
        The unload ends when ``|force|`` falls below this.
    max_duration_s : float
        Give up (CalibrationError) after this long.
    """

    speed_mm_per_min: float = 60.0
    force_limit_n: float = 1000.0
    travel_limit_m: float = 10e-3
    sample_interval_s: float = 0.05
    release_force_n: float = 1.0
    max_duration_s: float = 900.0

    def __post_init__(self):
        for name in ("speed_mm_per_min", "force_limit_n", "travel_limit_m", "sample_interval_s",
                     "release_force_n", "max_duration_s"):
            positive(getattr(self, name), f"press procedure: {name}", CalibrationError)
        if self.release_force_n >= self.force_limit_n:
            raise CalibrationError(f"press procedure: release_force_n {self.release_force_n} N "
                                   f"must be below force_limit_n {self.force_limit_n} N")


def record_press_cycle(press, clock, procedure: PressProcedure = PressProcedure(),
                       on_reading=None) -> PressCycle:
    """Run one load/unload cycle on the stand and return its curve.

    Parameters
    ----------
    press : drivers.press.Press
        The opened stand, plunger above (or just on) the sample.
    clock : app.clock.RealClock or SimulatedClock
        Paces the readings.
    procedure : PressProcedure
    on_reading : callable, optional
        ``on_reading(travel_m, force_n)`` after each reading, as the stand reports it (for a
        live plot; it must return quickly).

    Returns
    -------
    PressCycle
        Oriented (travel towards the sample positive, compression positive).

    Raises
    ------
    CalibrationError
        If a branch does not end within ``max_duration_s``.
    InstrumentError
        If the stand stops answering (it is sent a stop first).
    """
    travel, force = [], []

    def read() -> float:
        x, f = press.read_travel_force()
        travel.append(x)
        force.append(f)
        if on_reading is not None:
            on_reading(x, f)
        return abs(f)

    deadline = clock.now() + procedure.max_duration_s
    read()
    start = travel[0]
    try:
        press.move("down", procedure.speed_mm_per_min)
        while (read() < procedure.force_limit_n
               and abs(travel[-1] - start) < procedure.travel_limit_m):
            _step(clock, procedure, deadline, "loading")
        press.move("up", procedure.speed_mm_per_min)
        _step(clock, procedure, deadline, "unloading")
        while read() >= procedure.release_force_n:
            _step(clock, procedure, deadline, "unloading")
    finally:
        press.stop()
    return PressCycle.oriented(travel, force, source=f"press {getattr(press, 'identity', '')}")


def _step(clock, procedure: PressProcedure, deadline: float, branch: str) -> None:
    if clock.sleep(procedure.sample_interval_s) > deadline:
        raise CalibrationError(f"the press cycle is still {branch} after "
                               f"{procedure.max_duration_s:g} s; raise max_duration_s or the "
                               "speed, or lower the force limit")


def press_curve_from_csv(path) -> PressCycle:
    """A press cycle from a CSV export of another frame (``drivers.press_csv`` format)."""
    try:
        exported = load_press_csv(path)
    except CsvFormatError as exc:
        raise CalibrationError(f"cannot use the press export {path}: {exc}") from None
    return PressCycle.oriented(exported.displacement_m, exported.force_n, source=exported.source)
