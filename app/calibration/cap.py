"""Cap turns -> stress: the thread pitch turns rotations into displacement, the press map
(:mod:`app.calibration.press`) turns displacement into stress (paper Appendix).

Turns are counted from the cap orientation of first contact with the plug, the same origin
as the press map's displacement. On the unload branch the press calibration's own unload
curve is used; it started from the press cycle's turning point, so after turning back from
a smaller displacement the true stress lies between the two branches and the stored value
is an approximation (exact on the load branch and when the turning points agree).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from effmass.app.calibration.press import PressCalibration
from effmass.app.errors import CalibrationError
from effmass.common.checks import positive
from effmass.common.stress_path import LoadBranch

# The simulated and the reference cup: M33x1 thread, 1 mm of travel per turn.
DEFAULT_PITCH_M = 1.0e-3


@dataclass(frozen=True)
class CapCalibration:
    """Map of cap turns to stress.

    Parameters
    ----------
    press : PressCalibration
        Stress-displacement maps of the sample in this cup.
    pitch_m : float
        Axial travel of the cap per turn, m.
    """

    press: PressCalibration
    pitch_m: float = DEFAULT_PITCH_M

    def __post_init__(self):
        positive(self.pitch_m, "thread pitch", CalibrationError, unit="m",
                 hint="give the cap's travel per turn, e.g. 1e-3 for an M33x1 thread")

    @property
    def max_turns(self) -> float:
        """Largest turn count the press calibration covers."""
        return self.press.branch_range_m(LoadBranch.LOAD)[1] / self.pitch_m

    def displacement_for_turns(self, turns: float) -> float:
        """Axial displacement in m from first contact after ``turns`` rotations."""
        t = float(turns)
        if not math.isfinite(t) or t < 0 or t > self.max_turns * (1 + 1e-9):
            raise CalibrationError(
                f"{turns!r} cap turns is outside the calibrated range 0 to {self.max_turns:.3f} "
                f"turns ({self.pitch_m * 1e3:g} mm per turn); count turns from first contact "
                "and stay below the press calibration's largest displacement")
        return t * self.pitch_m

    def stress_for_turns(self, turns: float, branch: LoadBranch = LoadBranch.LOAD) -> float:
        """Stress in Pa after ``turns`` rotations on ``branch`` of the press map."""
        return float(self.press.stress_at(self.displacement_for_turns(turns), branch))
