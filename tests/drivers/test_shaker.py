"""Shaker limits, drive sequencing, ramp-down and safe() against recorded exchanges."""

import logging
import math

import pytest

from effmass.drivers.errors import LimitError
from effmass.drivers.shaker import Shaker, ShakerLimits
from effmass.drivers.waveform_generator import WaveformGenerator
from tests.drivers.protocol import expected_protocol

OK = ("SYST:ERR?", '+0,"No error"')
CONFIG = {"amplifier_gain": 10.0, "max_drive_vpp": 4.0, "max_acceleration_ms2": 400.0,
          "max_displacement_m": 2.0e-3, "max_force_n": 100.0, "min_frequency_hz": 5.0,
          "max_frequency_hz": 20000.0}
PREPARE = [("OUTP OFF", None), OK, ("FUNC SIN", None), OK, ("VOLT:UNIT VPP", None), OK,
           ("OUTP:LOAD INF", None), OK, ("OUTP:SYNC ON", None), OK]


def make(gen, sleeps=None):
    return Shaker.from_config(gen, CONFIG, sleep=(sleeps.append if sleeps is not None
                                                  else lambda s: None))


def test_limits_from_config_and_validation():
    limits = ShakerLimits.from_config(CONFIG)
    assert limits.max_force_n == 100.0
    with pytest.raises(LimitError, match="lacks max_force_n"):
        ShakerLimits.from_config({k: v for k, v in CONFIG.items() if k != "max_force_n"})
    with pytest.raises(LimitError, match="max_displacement_m = -1.0 must be a positive number"):
        ShakerLimits.from_config({**CONFIG, "max_displacement_m": -1.0})
    with pytest.raises(LimitError, match="must be below"):
        ShakerLimits.from_config({**CONFIG, "min_frequency_hz": 30000.0})


def test_first_drive_prepares_then_only_frequency_changes_are_single_writes():
    exchanges = PREPARE + [("FREQ 100", None), ("VOLT 1", None), OK, ("OUTP ON", None), OK,
                           ("FREQ 110", None),
                           ("FREQ 120", None), ("VOLT 1.2", None), OK]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        shaker = make(gen)
        shaker.set_drive(100.0, 1.0)
        shaker.set_drive(110.0, 1.0)
        shaker.set_drive(120.0, 1.2)
        assert shaker.output_on and shaker.amplitude_vpp == 1.2
        assert shaker.amplifier_gain == 10.0


@pytest.mark.parametrize("frequency, vpp, match", [
    (100.0, 4.5, "drive amplitude 4.5 Vpp"),
    (2.0, 1.0, "drive frequency 2 Hz"),
    (25000.0, 1.0, "drive frequency 25000 Hz"),
    (100.0, math.nan, "drive amplitude nan"),
    (100.0, 0.0, "0 Vpp cannot be set"),
])
def test_drive_beyond_limits_refused_before_anything_is_sent(frequency, vpp, match):
    with expected_protocol(WaveformGenerator, []) as gen:
        with pytest.raises(LimitError, match=match):
            make(gen).set_drive(frequency, vpp)


def test_check_response_limits():
    with expected_protocol(WaveformGenerator, []) as gen:
        shaker = make(gen)
        shaker.check_response(1000.0, 300.0, 50.0 + 10j)
        with pytest.raises(LimitError, match="acceleration amplitude 500"):
            shaker.check_response(1000.0, 500.0, 1.0)
        with pytest.raises(LimitError, match="force amplitude 120 N"):
            shaker.check_response(1000.0, 1.0, 120.0j)
        # 10 m/s^2 at 5 Hz is 10 / (2 pi 5)^2 = 10.1 mm of stroke
        with pytest.raises(LimitError, match="displacement amplitude 0.0101"):
            shaker.check_response(5.0, 10.0, 1.0)
        with pytest.raises(LimitError):
            shaker.check_response(1000.0, math.nan, 1.0)
        with pytest.raises(LimitError, match="response frequency 0 Hz"):
            shaker.check_response(0.0, 1.0, 1.0)


def test_ramp_down_lowers_amplitude_geometrically_then_output_off():
    sleeps = []
    exchanges = PREPARE + [("FREQ 1000", None), ("VOLT 2", None), OK, ("OUTP ON", None), OK,
                           ("VOLT 0.2", None), ("VOLT 0.02", None), ("VOLT 0.002", None),
                           ("OUTP OFF", None), OK]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        shaker = make(gen, sleeps)
        shaker.set_drive(1000.0, 2.0)
        shaker.ramp_down(steps=3, duration_s=0.3)
    assert sleeps == pytest.approx([0.1] * 3)
    assert not shaker.output_on


def test_safe_logs_and_continues_when_the_generator_is_gone(caplog):
    exchanges = [("OUTP OFF", ConnectionResetError(104, "Connection reset by peer"))]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        shaker = make(gen)
        with caplog.at_level(logging.ERROR, logger="effmass.drivers.shaker"):
            shaker.safe()
    assert "switch the generator output off by hand" in caplog.text


def test_switch_off_reads_the_output_back():
    with expected_protocol(WaveformGenerator, [("OUTP OFF", None), ("OUTP?", "0")]) as gen:
        assert make(gen).switch_off() is True


def test_switch_off_is_not_verified_when_the_generator_still_reports_on(caplog):
    exchanges = [("OUTP OFF", None), ("OUTP?", "1"), ("OUTP OFF", None), ("OUTP?", "1")]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        assert make(gen).switch_off() is False


def test_switch_off_never_raises_on_a_dead_link(caplog):
    exchanges = [("OUTP OFF", ConnectionResetError(104, "reset")), ("OUTP OFF", None),
                 ("OUTP?", "0")]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        with caplog.at_level(logging.WARNING, logger="effmass.drivers.shaker"):
            assert make(gen).switch_off() is True
    assert "attempt 1 of 2" in caplog.text


def test_bad_ramp_duration_still_switches_the_output_off():
    with expected_protocol(WaveformGenerator, [("OUTP OFF", None), OK]) as gen:
        with pytest.raises(LimitError, match="ramp-down duration -1 s"):
            make(gen).ramp_down(duration_s=-1.0)
