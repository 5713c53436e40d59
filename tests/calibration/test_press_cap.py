"""Press power law and cap map on a synthetic cycle with a known exponent."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.app.calibration.cap import CapCalibration
from effmass.app.calibration.press import PressCalibration, PressCycle, calibrate_press
from effmass.app.errors import CalibrationError
from effmass.common.stress_path import LoadBranch
from tests.calibration.synthetic_press import ALPHA, CONTACT_M, SET_M, TRAVEL_M, load_stress, press_cycle, unload_stress


@pytest.fixture(scope="module")
def calibration():
    return calibrate_press(press_cycle(), sample_height_m=24.8e-3)


def test_exponent_and_contact_are_recovered(calibration):
    assert calibration.alpha == pytest.approx(ALPHA, abs=0.01)
    assert 0 < calibration.alpha_std < 0.01
    values = calibration.record.values
    assert abs(values["alpha_load"] - ALPHA) < 3 * values["alpha_load_std"] + 2e-3
    assert values["contact_m"] == pytest.approx(CONTACT_M, abs=5e-6)
    assert values["unload_origin_m"] == pytest.approx(CONTACT_M + SET_M, abs=1e-5)
    # Strain and displacement give one exponent; the strain prefactor is c h^alpha.
    assert values["prefactor_strain_load"] == pytest.approx(
        values["prefactor_load"] * 24.8e-3 ** values["alpha_load"])


def test_maps_follow_each_branch(calibration):
    x = np.linspace(0.3e-3, 1.25e-3, 7)
    np.testing.assert_allclose(calibration.stress_at(x, LoadBranch.LOAD), load_stress(x), rtol=0.02)
    np.testing.assert_allclose(calibration.stress_at(x, LoadBranch.UNLOAD), unload_stress(x), rtol=0.02,
                               atol=1e3)
    assert calibration.stress_at(0.1e-3, LoadBranch.UNLOAD) == 0.0
    dense = np.linspace(0, calibration.branch_range_m(LoadBranch.LOAD)[1], 500)
    assert np.all(np.diff(calibration.stress_at(dense, LoadBranch.LOAD)) >= 0)


def test_the_load_map_holds_near_first_contact():
    # A campaign's lowest stress is ~1 % of the press travel past contact (44.8 kPa of 6.39
    # MPa); a noiseless, finely read cycle must map it to a fraction of a percent.
    calibration = calibrate_press(press_cycle(noise_n=0.0, n=3000))
    x = TRAVEL_M * np.array([0.005, 0.01, 0.03, 0.1])
    np.testing.assert_allclose(calibration.stress_at(x, LoadBranch.LOAD), load_stress(x), rtol=3e-3)


def test_displacement_outside_the_calibration_is_refused(calibration):
    with pytest.raises(CalibrationError, match="outside the press calibration"):
        calibration.stress_at(2 * TRAVEL_M)
    with pytest.raises(CalibrationError, match="outside"):
        calibration.stress_at(-1e-4)
    with pytest.raises(CalibrationError, match="LoadBranch.LOAD or LoadBranch.UNLOAD"):
        calibration.stress_at(1e-4, "sideways")


def test_cap_turns_map_to_stress_through_the_pitch(calibration):
    cap = CapCalibration(calibration, pitch_m=0.5e-3)
    assert cap.max_turns == pytest.approx(TRAVEL_M / 0.5e-3, rel=1e-3)
    assert cap.stress_for_turns(2.0) == pytest.approx(load_stress(1.0e-3), rel=0.02)
    assert cap.stress_for_turns(2.0, LoadBranch.UNLOAD) == pytest.approx(unload_stress(1.0e-3), rel=0.02)
    assert cap.stress_for_turns(0.0) == 0.0
    for turns in (-0.5, 3.0, float("nan")):
        with pytest.raises(CalibrationError, match="outside the calibrated range"):
            cap.stress_for_turns(turns)
    with pytest.raises(CalibrationError, match="pitch"):
        CapCalibration(calibration, pitch_m=0.0)


def test_record_round_trip_through_json(calibration, tmp_path):
    path = calibration.record.save(tmp_path / "press.json")
    again = PressCalibration.from_record(type(calibration.record).load(path))
    assert again.record == calibration.record
    assert again.alpha == calibration.alpha
    np.testing.assert_array_equal(again.stress_at([0.5e-3]), calibration.stress_at([0.5e-3]))


def test_curves_that_cannot_be_calibrated():
    x = np.linspace(0, 1e-3, 40)
    with pytest.raises(CalibrationError, match="record both a load and an unload"):
        calibrate_press(PressCycle(x, 100 * x / 1e-3))
    with pytest.raises(CalibrationError, match="non-finite"):
        PressCycle(np.r_[x, np.nan], np.r_[x, 1.0])
    with pytest.raises(CalibrationError, match="at least"):
        PressCycle(x[:5], x[:5])


@settings(deadline=None, max_examples=15)
@given(alpha=st.floats(1.0, 1.6), noise=st.floats(0.0, 0.5), seed=st.integers(0, 1000))
def test_any_exponent_is_recovered(alpha, noise, seed):
    x_load = np.linspace(0, 1e-3, 150)
    x_unload = np.linspace(1e-3, 0.2e-3, 150)[1:]
    x = np.concatenate([x_load, x_unload])
    stress = np.concatenate([3e5 * (x_load / 1e-3) ** alpha,
                             3e5 * (np.clip(x_unload - 1e-4, 0, None) / 0.9e-3) ** alpha])
    area = np.pi * 0.0254**2 / 4
    force = stress * area + np.random.default_rng(seed).normal(0, noise + 1e-9, x.size)
    fit = calibrate_press(PressCycle(x + 2e-4, force))
    # Within the fit's own (honest) uncertainty, and within the paper's precision class.
    assert abs(fit.alpha - alpha) < 5 * fit.alpha_std + 2e-3
    assert fit.alpha_std < 0.01
