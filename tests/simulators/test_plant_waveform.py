"""An arbitrary periodic waveform (a multisine) played through the plant: the drive monitor
shows the waveform, and each line's force over acceleration is the sample's M plus M_c."""

import numpy as np
import pytest

from effmass.analysis.multisine import estimate_lines, odd_multisine
from effmass.simulators.clock import SimClock
from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.rig import Plant
from effmass.simulators.plant.sample import SampleModel

N = 8000                       # samples per 0.2 s period: 40 kSa/s
MS = odd_multisine(100.0, 8000.0, seed=2)


def _lines(ms, n):
    spectrum = np.fft.rfft(ms.samples(n))
    k = np.arange(1, spectrum.size)
    keep = np.abs(spectrum[1:]) > 1e-9 * np.abs(spectrum).max()
    return list(zip(k[keep], np.conj(2 * spectrum[1:][keep] / n)))


def _plant():
    clock = SimClock(fast=True)
    plant = Plant(SampleModel.preset("tungsten"), clock, seed=0)
    plant.set_generator(MS.f0_hz, 1.0, 0.0, True, harmonics=_lines(MS, N))
    return clock, plant


def test_the_drive_monitor_shows_the_waveform():
    clock, plant = _plant()
    clock.advance(0.5)
    t0 = round(clock.now() / MS.period_s) * MS.period_s
    drive = plant.acquire(t0, N, MS.period_s / N)["drive"]
    noise = plant.sensors.drive_noise_v
    assert np.max(np.abs(drive - 0.5 * MS.samples(N))) < 6 * noise


@pytest.mark.parametrize("clock_error", [3e-6, -2e-6, 4e-4])
def test_the_drive_monitor_shows_the_waveform_at_a_scope_clocks_instants(clock_error):
    """Samples ``dt / (1 + e)`` apart (a scope clock off the generator's; 4e-4 is past the
    drift's Taylor series and goes line by line): the waveform at those very instants."""
    clock, plant = _plant()
    clock.advance(0.5)
    t0 = round(clock.now() / MS.period_s) * MS.period_s
    dt = MS.period_s / N / (1 + clock_error)
    drive = plant.acquire(t0, 3 * N, dt)["drive"]
    tau = np.arange(3 * N) * dt
    expected = sum((x * np.exp(-2j * np.pi * k * MS.f0_hz * tau)).real for k, x in _lines(MS, N))
    noise = plant.sensors.drive_noise_v
    assert np.max(np.abs(drive - 0.5 * expected)) < 6 * noise


def test_each_line_answers_with_the_samples_effective_mass():
    clock, plant = _plant()
    settle = 6 * MS.period_s                 # whole periods: the transients are gone
    rec = plant.acquire(settle, 8 * N, MS.period_s / N)
    s = plant.sensors
    force = rec["force"] / s.force.volts_per_unit
    accel = 0.5 * (rec["accel1"] / s.accel1.volts_per_unit + rec["accel2"] / s.accel2.volts_per_unit)
    est = estimate_lines(force, accel, N, MS, cup_mass_kg=plant.cup_mass_kg)
    truth = plant.true_mass(est.f_hz)
    z = np.abs(est.mass - truth) / est.mass_std
    assert np.median(z) < 1.5 and np.quantile(z, 0.99) < 5
    assert not np.any(est.distortion_flagged)


def test_a_waveform_needs_positive_harmonics():
    clock = SimClock(fast=True)
    plant = Plant(SampleModel.preset("tungsten"), clock, seed=0)
    with pytest.raises(PlantParameterError, match="positive"):
        plant.set_generator(5.0, 1.0, 0.0, True, harmonics=[(0, 1.0)])


def _sine_mass(plant, clock, f_hz, vpp):
    plant.set_generator(f_hz, vpp, 0.0, True)
    clock.advance(0.3)
    n, dt = 4000, 1.0 / (40 * f_hz)
    rec = plant.acquire(clock.now(), n, dt)
    s = plant.sensors
    t = np.arange(n) * dt
    basis = np.exp(-2j * np.pi * f_hz * t)
    force = 2 * np.mean(rec["force"] / s.force.volts_per_unit * np.conj(basis))
    accel = 2 * np.mean(rec["accel1"] / s.accel1.volts_per_unit * np.conj(basis))
    return force / accel - plant.cup_mass_kg, abs(accel)


def test_the_softening_mode_moves_down_with_the_drive_level_and_can_be_off():
    clock = SimClock(fast=True)
    plant = Plant(SampleModel.preset("tungsten"), clock, seed=0, softening=0.05)
    star = plant.sample.omega_star(plant.sample_stress_pa)
    f = abs(star) / (2 * np.pi) * 0.97          # below the resonance: softening raises |M|
    low, a_low = _sine_mass(plant, clock, f, 0.02)
    high, a_high = _sine_mass(plant, clock, f, 0.1)
    assert a_high > 4 * a_low
    assert abs(high) > abs(low) * 1.05
    linear = Plant(SampleModel.preset("tungsten"), SimClock(fast=True), seed=0)
    lo2, _ = _sine_mass(linear, linear.clock, f, 0.02)
    hi2, _ = _sine_mass(linear, linear.clock, f, 0.1)
    assert abs(hi2 - lo2) < 0.01 * abs(lo2)


def test_a_multisine_on_the_softening_plant_shows_distortion_where_the_mode_is():
    clock = SimClock(fast=True)
    plant = Plant(SampleModel.preset("tungsten"), clock, seed=0, softening=0.02)
    plant.set_generator(MS.f0_hz, 0.2, 0.0, True, harmonics=_lines(MS, N))
    rec = plant.acquire(6 * MS.period_s, 8 * N, MS.period_s / N)
    s = plant.sensors
    force = rec["force"] / s.force.volts_per_unit
    accel = 0.5 * (rec["accel1"] / s.accel1.volts_per_unit + rec["accel2"] / s.accel2.volts_per_unit)
    est = estimate_lines(force, accel, N, MS, cup_mass_kg=plant.cup_mass_kg)
    f_star = abs(plant.sample.omega_star(plant.sample_stress_pa)) / (2 * np.pi)
    band = np.searchsorted(est.band_edges_hz, f_star) - 1
    assert est.distortion_flagged[band]
    assert not np.any(est.distortion_flagged[:3])    # far below the mode: noise only
