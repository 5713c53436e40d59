"""Cup-mass calibrations of an ideal cup, for tests that need a valid record, not a measurement."""

import numpy as np

from effmass.app.calibration.cup_mass import calibrate_cup_mass

F_HZ = np.linspace(100.0, 15000.0, 20)


def constant_cup(mass_kg: float, f_hz=F_HZ):
    """The calibration an empty-cup sweep of a cup of ``mass_kg`` at every frequency of
    ``f_hz`` gives: force ``mass_kg`` (N) at an acceleration of 1 m/s^2 on both accelerometers."""
    n = len(f_hz)
    return calibrate_cup_mass(f_hz, np.full(n, mass_kg + 0j), np.ones(n), np.ones(n))


def save_constant_cup(path, mass_kg: float):
    """``path``, holding the record of :func:`constant_cup` ``(mass_kg)``."""
    constant_cup(mass_kg).record.save(path)
    return path
