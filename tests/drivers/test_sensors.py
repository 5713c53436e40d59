"""Sensor file loading and volts <-> SI conversions."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.drivers.errors import SensorFileError
from effmass.drivers.sensors import Accelerometer, ForceGauge, load_sensor_file

GOOD = """
[force]
model = "PCB 208C01"
serial = "LW12345"
sensitivity_mv_per_n = 112.4
conditioner_gain = 1.0

[accel1]
model = "PCB 352C23"
serial = "LW23456"
sensitivity_mv_per_ms2 = 0.51
conditioner_gain = 10.0

[accel2]
model = "PCB 352C23"
serial = "LW23457"
sensitivity_mv_per_g = 5.0
conditioner_gain = 10.0
channel = 4
"""


def write(tmp_path, text):
    path = tmp_path / "sensors.toml"
    path.write_text(text)
    return path


def test_load_good_file(tmp_path):
    sensors = load_sensor_file(write(tmp_path, GOOD))
    assert sensors.force.sensitivity_v_per_unit == pytest.approx(0.1124)
    assert sensors.force.UNIT == "N" and sensors.accel1.UNIT == "m/s^2"
    assert sensors.accel2.sensitivity_v_per_unit == pytest.approx(5e-3 / 9.80665)
    assert sensors.channels == {"force": 1, "accel1": 2, "accel2": 4}
    si = sensors.to_si({1: np.array([0.1124]), 2: np.array([0.051]), 4: 0.5 + 0.5j})
    assert si["force"] == pytest.approx([1.0])
    assert si["accel1"] == pytest.approx([10.0])
    assert si["accel2"] == pytest.approx((0.5 + 0.5j) / (5e-2 / 9.80665))
    moved = sensors.with_channels(accel2=3)
    assert moved.channels["accel2"] == 3 and sensors.channels["accel2"] == 4


@pytest.mark.parametrize("edit, match", [
    (lambda t: t.replace("sensitivity_mv_per_n = 112.4", ""), r"\[force\] lacks sensitivity_mv_per_n"),
    (lambda t: t.replace("112.4", "-1.0"), "sensitivity_mv_per_n = -1.0 must be a positive number"),
    (lambda t: t.replace("0.51", "0"), r"\[accel1\] sensitivity_mv_per_ms2 = 0 must be a positive"),
    (lambda t: t.replace("0.51", '"0.51"'), "sensitivity_mv_per_ms2 = '0.51' is not a number"),
    (lambda t: t.replace("sensitivity_mv_per_g = 5.0", "sensitivity_mv_per_g = 5.0\nsensitivity_mv_per_ms2 = 0.5"),
     r"\[accel2\] gives both"),
    (lambda t: t.replace('serial = "LW23456"', ""), r"\[accel1\] lacks serial"),
    (lambda t: t.replace("[accel2]", "[accelerometer2]"), r"\[accel2\] table is missing"),
    (lambda t: t.replace("channel = 4", "channel = 9"), "channel must be 1-4"),
    (lambda t: t.replace("conditioner_gain = 10.0", "conditioner_gain = nan", 1),
     "conditioner_gain = nan is not finite"),
    (lambda t: t + "\n[[[", "not valid TOML"),
])
def test_bad_files_name_file_sensor_and_key(tmp_path, edit, match):
    path = write(tmp_path, edit(GOOD))
    with pytest.raises(SensorFileError, match=match) as err:
        load_sensor_file(path)
    assert str(path) in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(SensorFileError, match="cannot read sensor file .*nope.toml"):
        load_sensor_file(tmp_path / "nope.toml")


sensitivities = st.floats(min_value=1e-6, max_value=1e3, allow_nan=False)
gains = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False)
values = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(sensitivities, gains, values, st.sampled_from([ForceGauge, Accelerometer]))
def test_to_si_inverts_to_volts(sensitivity, gain, value, kind):
    sensor = kind("m", "s", sensitivity, gain)
    volts = sensor.to_volts(value)
    assert volts == pytest.approx(value * sensitivity * gain, rel=1e-12)
    assert sensor.to_si(volts) == pytest.approx(value, rel=1e-9, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.floats(min_value=1e-3, max_value=1e3, allow_nan=False), gains)
def test_mv_per_g_equals_mv_per_ms2_over_g(tmp_path_factory, mv_per_g, gain):
    base = GOOD.replace("conditioner_gain = 10.0\nchannel", f"conditioner_gain = {gain!r}\nchannel")
    as_g = base.replace("sensitivity_mv_per_g = 5.0", f"sensitivity_mv_per_g = {mv_per_g!r}")
    as_ms2 = base.replace("sensitivity_mv_per_g = 5.0",
                          f"sensitivity_mv_per_ms2 = {mv_per_g / 9.80665!r}")
    folder = tmp_path_factory.mktemp("s")
    a = load_sensor_file(write(folder, as_g)).accel2
    b = load_sensor_file(write(folder, as_ms2)).accel2
    assert math.isclose(a.volts_per_unit, b.volts_per_unit, rel_tol=1e-12)
    assert a.to_si(1.0) == pytest.approx(9.80665e3 / (mv_per_g * gain))
