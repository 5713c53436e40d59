"""Press cycles from the emulated Mark-10 stand and from a CSV export recover alpha."""

import numpy as np
import pytest

from effmass.app.calibration.cap import CapCalibration
from effmass.app.calibration.press import calibrate_press
from effmass.app.calibration.press_data import PressProcedure, press_curve_from_csv, record_press_cycle
from effmass.app.clock import SimulatedClock
from effmass.app.errors import CalibrationError
from effmass.drivers.press import Press
from effmass.simulators.control import ControlClient
from tests.calibration.synthetic_press import ALPHA, press_cycle


@pytest.fixture
def stand(simulated_rig):
    """The simulated rig's press and clock (fast mode), closed afterwards."""
    with Press.open(simulated_rig.resources["press"]) as press, \
            SimulatedClock(ControlClient.from_address(simulated_rig.resources["control"])) as clock:
        yield simulated_rig, press, clock


def test_emulated_press_cycle_gives_the_plants_exponent(stand):
    rig, press, clock = stand
    curve = record_press_cycle(press, clock, PressProcedure(force_limit_n=1500.0))
    plant = rig.press.press
    assert curve.force_n.max() == pytest.approx(1500.0, abs=20.0)
    assert curve.force_n[-1] < 1.0  # unloaded at the end
    cal = calibrate_press(curve)
    values = cal.record.values
    assert values["alpha_load"] == pytest.approx(plant.load_exponent, abs=0.005)
    assert values["alpha_unload"] == pytest.approx(plant.unload_exponent, abs=0.005)
    assert cal.alpha == pytest.approx(plant.alpha, abs=0.005)
    assert values["contact_m"] == pytest.approx(rig.press.fixture.contact_travel_m, abs=2e-5)
    # The cap map agrees with the plant's own law on the load branch.
    cap = CapCalibration(cal, pitch_m=1e-3)
    turns = 0.8 * cap.max_turns
    expected = plant.load_stress_pa(turns * 1e-3)
    assert cap.stress_for_turns(turns) == pytest.approx(expected, rel=0.01)


def test_a_cycle_that_never_reverses_times_out(stand):
    _, press, clock = stand
    slow = PressProcedure(speed_mm_per_min=1.0, max_duration_s=5.0)
    with pytest.raises(CalibrationError, match="still loading after 5 s"):
        record_press_cycle(press, clock, slow)
    assert press.status().startswith("S")  # stopped on the way out


def test_csv_export_with_tension_negative_force(tmp_path):
    curve = press_cycle(noise_n=0.1, n=200)
    rows = "\n".join(f"{t:.3f},{x * 1e3:.5f},{-f:.4f}" for t, x, f in
                     zip(np.arange(curve.force_n.size) * 0.1, curve.displacement_m, curve.force_n))
    path = tmp_path / "bluehill.csv"
    path.write_text("Results table 1\nTime (s),Extension (mm),Load (N)\n" + rows + "\n")
    cal = calibrate_press(press_curve_from_csv(path))
    assert cal.alpha == pytest.approx(ALPHA, abs=0.01)
    assert cal.record.source == str(path)


def test_bad_csv_and_bad_procedure(tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("nothing here\n")
    with pytest.raises(CalibrationError, match="cannot use the press export"):
        press_curve_from_csv(path)
    with pytest.raises(CalibrationError, match="release_force_n"):
        PressProcedure(force_limit_n=1.0, release_force_n=2.0)
    with pytest.raises(CalibrationError, match="speed_mm_per_min"):
        PressProcedure(speed_mm_per_min=float("nan"))
