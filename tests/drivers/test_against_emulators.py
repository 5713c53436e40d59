"""The drivers against the emulators of simulators/ over real localhost sockets."""

import math

import numpy as np
import pytest

from effmass.drivers.digitizer import Digitizer
from effmass.drivers.errors import ConnectionFailed, InstrumentReportedError, LimitError
from effmass.drivers.press import Press
from effmass.drivers.sensors import load_sensor_file
from effmass.drivers.shaker import Shaker
from effmass.drivers.waveform_generator import WaveformGenerator


@pytest.fixture
def generator(simulated_rig):
    with WaveformGenerator.open(simulated_rig.resources["generator"], timeout_s=2.0) as gen:
        yield gen


@pytest.fixture
def scope(simulated_rig):
    with Digitizer.open(simulated_rig.resources["digitizer"], timeout_s=5.0) as digitizer:
        yield digitizer


def phasor(volts: np.ndarray, dt: float, t0: float, frequency_hz: float) -> complex:
    """Least-squares c cos + s sin + d at a known frequency -> c + i s (exp(-i w t))."""
    t = t0 + dt * np.arange(len(volts))
    w = 2 * math.pi * frequency_hz
    basis = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    (c, s, _), *_ = np.linalg.lstsq(basis, volts, rcond=None)
    return complex(c, s)


def test_generator_identity_settings_and_error_queue(generator):
    assert generator.identity.split(",")[1].startswith("335")
    generator.load = math.inf
    assert generator.load == math.inf
    generator.frequency = 1234.5
    assert generator.frequency == pytest.approx(1234.5)
    generator.amplitude_unit = "VPP"
    generator.amplitude = 0.5
    assert generator.amplitude == pytest.approx(0.5)
    generator.output = True
    assert generator.output is True
    generator.output_off()
    assert generator.output is False
    with pytest.raises(InstrumentReportedError) as err:
        generator.write("FREQ:BOGUS 3")
        generator.check_errors("FREQ:BOGUS 3")
    assert err.value.code < 0


def test_shaker_drive_measured_mass_matches_the_plant(simulated_rig, simulated_rig_config, generator, scope):
    sensors = load_sensor_file(simulated_rig_config.parent / "sensors.toml")
    shaker = Shaker.from_config(generator, simulated_rig.plant.shaker_limits_dict(),
                                sleep=simulated_rig.clock.advance)
    frequency = 1500.0
    shaker.set_drive(frequency, 0.5)
    simulated_rig.clock.advance(0.2)              # let the transient decay
    for ch in sensors.channels.values():
        scope.setup_channel(ch, 2.0, coupling="AC")
    dt, n = scope.set_record(20 / frequency, 4000)
    scope.digitize(sensors.channels.values())
    capture = scope.fetch(sensors.channels.values())
    assert capture.n == n and capture.dt == pytest.approx(dt, rel=1e-6)
    if any(capture.overload.values()):
        for ch, over in capture.overload.items():
            if over:
                scope.range_up(ch)
        scope.digitize(sensors.channels.values())
        capture = scope.fetch(sensors.channels.values())
    assert not any(capture.overload.values())
    si = sensors.to_si({ch: phasor(v, capture.dt, capture.t0, frequency)
                        for ch, v in capture.volts.items()})
    accel = (si["accel1"] + si["accel2"]) / 2
    shaker.check_response(frequency, accel, si["force"])
    mass = si["force"] / accel - simulated_rig.plant.cup_mass_kg
    truth = complex(simulated_rig.plant.true_mass(frequency))
    assert abs(mass - truth) < 0.01 * abs(truth)
    shaker.ramp_down(steps=2, duration_s=0.01)
    assert generator.output is False


def test_overload_is_flagged_and_range_up_clears_it(simulated_rig, generator, scope):
    shaker = Shaker.from_config(generator, simulated_rig.plant.shaker_limits_dict())
    shaker.set_drive(1000.0, 1.0)
    simulated_rig.clock.advance(0.2)
    scope.setup_channel(1, 0.008)                 # far too sensitive for the force signal
    scope.set_record(0.01, 1000)
    scope.digitize([1])
    assert scope.fetch([1]).overload[1]
    for _ in range(15):
        try:
            scope.range_up(1)
        except LimitError:
            pytest.fail("the force signal overloads even the largest range")
        scope.digitize([1])
        if not scope.fetch([1]).overload[1]:
            break
    assert not scope.fetch([1]).overload[1]
    shaker.safe()


def test_press_identity_readings_and_motion(simulated_rig):
    with Press.open(simulated_rig.resources["press"], timeout_s=1.0) as press:
        assert press.identity.startswith("Mark-10 ESM303 stand + force gauge (status S")
        assert press.identity.endswith("; gauge in N)")
        travel, force = press.read_travel_force()
        assert math.isfinite(travel) and math.isfinite(force)
        press.zero()
        assert abs(press.read_travel()) < 1e-6
        press.move("down", 10.0)
        simulated_rig.clock.advance(6.0)     # 1 mm at 10 mm/min
        moved = press.read_travel()
        press.stop()
        assert abs(moved) == pytest.approx(1e-3, rel=0.05)
        assert press.status()[0] == "S"


def test_stopped_server_gives_a_clear_error(simulated_rig):
    resource = simulated_rig.resources["generator"]
    simulated_rig.servers["generator"].stop()
    with pytest.raises(ConnectionFailed, match="could not open .* for the waveform generator"):
        WaveformGenerator.open(resource, timeout_s=0.5)


@pytest.mark.parametrize("binary", [True, False])
def test_an_arbitrary_waveform_reaches_the_generator_as_a_block_or_as_ascii(generator,
                                                                            simulated_rig, binary):
    """20000 points (the multisine's): their 16-bit codes hold every byte value, the
    terminator's too; the emulator holds exactly the codes the driver rounded."""
    wave = np.sin(2 * np.pi * 37 * np.arange(20000) / 20000) * np.cos(np.arange(20000))
    generator.load_arbitrary("MS1", wave, binary=binary)
    np.testing.assert_array_equal(simulated_rig.generator.arbs["MS1"],
                                  np.round(wave * 32767) / 32767)
    assert b"\n" in (np.round(wave * 32767).astype(">i2").tobytes())
