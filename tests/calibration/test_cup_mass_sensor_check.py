"""Cup mass from an empty-cup sweep and the known-mass check, on synthetic phasors."""

import numpy as np
import pytest

from effmass.app.calibration.cup_mass import CupMassCalibration, calibrate_cup_mass
from effmass.app.calibration.sensor_check import check_known_mass
from effmass.app.errors import CalibrationError

F_HZ = np.arange(100.0, 2000.0, 100.0)
CUP_KG = 0.0523


def _empty_cup(rng, tilt=0.0):
    a1 = 10.0 * np.exp(1j * rng.uniform(0, 2 * np.pi, F_HZ.size))
    a2 = a1 * (1 + 0.02j)
    mass = CUP_KG * (1 + tilt * F_HZ / F_HZ[-1]) + rng.normal(0, 1e-5, F_HZ.size)
    return a1, a2, mass * (a1 + a2) / 2


def test_constant_cup_mass_is_the_mean_of_f_over_a():
    a1, a2, force = _empty_cup(np.random.default_rng(0))
    cal = calibrate_cup_mass(F_HZ, force, a1, a2, source="empty.h5")
    assert cal.mass_kg == pytest.approx(CUP_KG, abs=1e-5)
    assert 0 < cal.std_kg < 3e-5
    np.testing.assert_allclose(cal.mass_at([150.0, 5000.0]), CUP_KG, atol=1e-5)
    assert not cal.is_table and cal.record.source == "empty.h5"


def test_table_follows_frequency_and_refuses_outside_its_range(tmp_path):
    a1, a2, force = _empty_cup(np.random.default_rng(1), tilt=0.01)
    cal = calibrate_cup_mass(F_HZ, force, a1, a2, form="table")
    expected = CUP_KG * (1 + 0.01 * 1550.0 / F_HZ[-1])
    assert cal.mass_at(1550.0) == pytest.approx(expected, abs=2e-5)
    with pytest.raises(CalibrationError, match="covers 100..1900 Hz"):
        cal.mass_at(5000.0)
    again = CupMassCalibration.from_record(type(cal.record).load(cal.record.save(tmp_path / "c.json")))
    np.testing.assert_array_equal(again.mass_at(F_HZ), cal.mass_at(F_HZ))


def test_bad_cup_sweeps_are_refused():
    a1, a2, force = _empty_cup(np.random.default_rng(2))
    with pytest.raises(CalibrationError, match="signs"):
        calibrate_cup_mass(F_HZ, -force, a1, a2)
    with pytest.raises(CalibrationError, match="usable"):
        calibrate_cup_mass(F_HZ, force * np.nan, a1, a2)
    with pytest.raises(CalibrationError, match="form"):
        calibrate_cup_mass(F_HZ, force, a1, a2, form="spline")


def test_known_mass_passes_when_flat_and_fails_with_a_resonance():
    rng = np.random.default_rng(3)
    known = 0.2
    flat = known * (1 + rng.normal(0, 2e-3, F_HZ.size))
    check = check_known_mass(F_HZ, flat, known, tolerance=0.02)
    assert check.passed and check.mean_kg == pytest.approx(known, rel=3e-3)
    check.require()
    bumped = flat * (1 + 0.1 * np.exp(-((F_HZ - 1200) / 100) ** 2))
    bad = check_known_mass(F_HZ, bumped, known)
    assert not bad.passed and bad.worst_frequency_hz == 1200.0
    assert bad.record.kind == "sensor_check" and bad.record.values["passed"] == 0.0
    with pytest.raises(CalibrationError, match="at 1200 Hz"):
        bad.require()
    with pytest.raises(CalibrationError, match="known mass"):
        check_known_mass(F_HZ, flat, -1.0)
