import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from effmass.app.level_control import level_step
from effmass.app.plan import SweepSettings


def _gain(f):
    """Drive-to-acceleration gain (m/s^2 per Vpp) of a shaker with a load resonance."""
    return 40.0 * np.abs(1.0 / (1.0 - (f / 5800.0) ** 2 - 1j * f / (5800.0 * 8.0)))


@hsettings(deadline=None, max_examples=40)
@given(gain=st.floats(0.5, 500.0), start=st.floats(1e-3, 1.0))
def test_loop_converges_into_the_dead_band_from_any_start(gain, start):
    s = SweepSettings(level_value=10.0, level_tolerance_db=0.5, max_step_db=6.0, max_drive_vpp=2.0,
                      initial_drive_vpp=min(start, 2.0))
    drive = s.initial_drive_vpp
    need = 10.0 / gain
    for _ in range(30):
        step = level_step(s, drive, gain * drive, 1000.0)
        assert abs(20 * math.log10(step.drive_vpp / drive)) <= 6.0 + 1e-9
        assert step.drive_vpp <= 2.0
        if step.status == "ok":
            break
        drive = step.drive_vpp
    if need <= 2.0 * 10 ** (-0.5 / 20):
        assert step.status == "ok"
    elif step.status != "ok":  # unreachable: the drive sits at its hard maximum, error reported
        assert drive == 2.0 and step.error_db < -0.5


def test_tracking_through_a_resonance_keeps_the_level_within_tolerance():
    s = SweepSettings(level_value=10.0, level_tolerance_db=0.5, max_step_db=3.0, max_drive_vpp=4.0)
    f = np.arange(100.0, 14990.0, 10.0)
    drive = 10.0 / _gain(f[0])
    errors = []
    for f0, f1 in zip(f[:-1], f[1:]):
        step = level_step(s, drive, _gain(f0) * drive, f0, f1)
        errors.append(step.error_db)
        drive = step.drive_vpp
    assert max(abs(e) for e in errors) < 1.0


def test_displacement_target_scales_the_acceleration_with_omega_squared():
    s = SweepSettings(level_kind="displacement", level_value=1e-6, level_tolerance_db=0.2)
    w = 2 * np.pi * 1000.0
    at_target = level_step(s, 1.0, w**2 * 1e-6, 1000.0, 1010.0)
    assert at_target.status == "ok" and at_target.error_db == pytest.approx(0.0, abs=1e-9)
    # The next frequency needs (1010/1000)^2 more acceleration: about +0.17 dB, inside 0.2 dB.
    assert at_target.drive_vpp == 1.0
    far = level_step(s, 1.0, w**2 * 1e-6, 1000.0, 1100.0)
    assert far.drive_vpp == pytest.approx((1100 / 1000) ** 2)


@pytest.mark.parametrize("ratio_db, status", [(0.2, "ok"), (-2.0, "adjust"), (4.0, "alarm"),
                                               (-5.9, "alarm"), (7.0, "abort")])
def test_status_windows(ratio_db, status):
    s = SweepSettings(level_value=10.0)
    step = level_step(s, 0.5, 10.0 * 10 ** (ratio_db / 20), 500.0)
    assert step.status == status
    assert step.error_db == pytest.approx(ratio_db)


def test_no_response_ramps_up_at_the_rate_limit_and_aborts():
    s = SweepSettings(level_value=10.0, max_step_db=6.0)
    step = level_step(s, 0.1, 0.0, 500.0)
    assert step.status == "abort" and step.error_db == -math.inf
    assert step.drive_vpp == pytest.approx(0.1 * 10 ** (6 / 20))
    assert level_step(s, 0.1, math.nan, 500.0).drive_vpp == step.drive_vpp
