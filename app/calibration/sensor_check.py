"""Known-mass check: a solid mass in the cup must read as itself, flat over frequency.

A rigid mass moves with the cup, so ``M(f) = F/a - M_c`` must equal it at every frequency
(paper Eq. meff with no internal modes); a deviation points at a sensor sensitivity, the cup
mass or a resonance of the fixture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.app.errors import CalibrationError
from effmass.app.records import CalibrationRecord
from effmass.common.checks import positive


@dataclass(frozen=True)
class SensorCheck:
    """Result of a known-mass check (masses in kg, frequencies in Hz)."""

    known_mass_kg: float
    tolerance: float
    mean_kg: float
    max_relative_error: float
    worst_frequency_hz: float
    passed: bool
    record: CalibrationRecord

    def require(self) -> None:
        """Raise CalibrationError unless the check passed."""
        if not self.passed:
            raise CalibrationError(
                f"the known mass {self.known_mass_kg * 1e3:.2f} g reads {self.max_relative_error:.1%} "
                f"off at {self.worst_frequency_hz:g} Hz (tolerance {self.tolerance:.1%}); check the "
                "sensor file sensitivities and the cup-mass calibration, then repeat the check")


def check_known_mass(frequency_hz, mass_kg, known_mass_kg: float, tolerance: float = 0.02,
                     source: str = "") -> SensorCheck:
    """Compare a measured ``M(f)`` of a solid mass with its weighed value.

    Parameters
    ----------
    frequency_hz : array_like, shape (n,)
        Frequencies in Hz.
    mass_kg : array_like of complex, shape (n,)
        Measured ``M = F/a - M_c`` in kg.
    known_mass_kg : float
        Weighed mass in kg.
    tolerance : float
        Largest accepted ``|M(f) - m| / m`` at any frequency.
    source : str
        Where the sweep came from.

    Returns
    -------
    SensorCheck
        ``passed`` is ``max_f |M(f) - m| / m <= tolerance``.
    """
    positive(known_mass_kg, "known mass", CalibrationError, unit="kg")
    if not 0 < tolerance < 1:
        raise CalibrationError(f"tolerance {tolerance!r} must be a fraction in (0, 1)")
    f = np.asarray(frequency_hz, dtype=float)
    m = np.asarray(mass_kg, dtype=complex)
    if f.ndim != 1 or m.shape != f.shape:
        raise CalibrationError("known-mass check: frequency and mass must be 1-D of one length")
    good = np.isfinite(f) & np.isfinite(m)
    if not good.any():
        raise CalibrationError(f"known-mass sweep {source!r} holds no finite points; repeat it")
    f, m = f[good], m[good]
    error = np.abs(m - known_mass_kg) / known_mass_kg
    worst = int(np.argmax(error))
    values = {"known_mass_kg": float(known_mass_kg), "tolerance": float(tolerance),
              "mean_kg": float(np.mean(m.real)), "max_relative_error": float(error[worst]),
              "worst_frequency_hz": float(f[worst]), "passed": float(error[worst] <= tolerance)}
    units = {"known_mass_kg": "kg", "tolerance": "1", "mean_kg": "kg", "max_relative_error": "1",
             "worst_frequency_hz": "Hz", "passed": "1"}
    record = CalibrationRecord(kind="sensor_check", values=values, units=units, source=source)
    return SensorCheck(known_mass_kg=float(known_mass_kg), tolerance=float(tolerance),
                       mean_kg=values["mean_kg"], max_relative_error=values["max_relative_error"],
                       worst_frequency_hz=values["worst_frequency_hz"],
                       passed=bool(error[worst] <= tolerance), record=record)
