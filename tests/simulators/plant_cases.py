"""Plant set-ups and measurements shared by the plant tests and ``bench.plant_bench``.

Each function drives a `simulators.plant.rig.Plant` on a fast simulated clock and measures
from its records what a test bounds and the benchmark reports.
"""

import numpy as np

from effmass.simulators.clock import SimClock
from effmass.simulators.plant.rig import Plant
from effmass.simulators.plant.sample import SampleModel
from effmass.simulators.plant.sensors import SensorSuite

N = 65536
DT = 1e-6
TUNGSTEN = SampleModel.preset("tungsten")


def sine_fit(y, f_hz, t, harmonics=3):
    """Least-squares phasors (exp(-i w t): Re cos + Im sin) of y at f_hz and its harmonics."""
    cols = [np.ones_like(t)]
    for k in range(1, harmonics + 1):
        cols += [np.cos(2 * np.pi * k * f_hz * t), np.sin(2 * np.pi * k * f_hz * t)]
    coef = np.linalg.lstsq(np.stack(cols, axis=1), y, rcond=None)[0]
    return coef[1::2] + 1j * coef[2::2]


def measured_mass(plant, volts, f_hz, t):
    """F/a_avg - M_c from the record, with the sensor-file sensitivities."""
    s = plant.sensors
    force = sine_fit(volts["force"], f_hz, t)[0] / s.force.volts_per_unit
    a1 = sine_fit(volts["accel1"], f_hz, t)[0] / s.accel1.volts_per_unit
    a2 = sine_fit(volts["accel2"], f_hz, t)[0] / s.accel2.volts_per_unit
    return force / (0.5 * (a1 + a2)) - plant.cup_mass_kg, force, 0.5 * (a1 + a2)


def make_plant(sample=TUNGSTEN, noise=1.0, turns=0.04, **kw):
    clock = SimClock(fast=True)
    plant = Plant(sample, clock, seed=1, sensors=SensorSuite().with_noise(noise), **kw)
    plant.cap_turns = turns
    return plant, clock


def record(plant, clock, n=N, dt=DT):
    t0 = clock.now()
    return plant.acquire(t0, n, dt), t0 + dt * np.arange(n)


def force_over_acceleration_error(noise, f_hz):
    """(|M_meas - M_true|, 5x its standard error, |M_true|) in kg, steady state at f_hz.

    The standard error of a least-squares phasor is noise * sqrt(2/n), in physical units.
    """
    plant, clock = make_plant(noise=noise)
    plant.set_generator(f_hz, 1.0, 0.0, True)
    clock.advance(0.2)
    volts, t = record(plant, clock)
    mass, force, accel = measured_mass(plant, volts, f_hz, t)
    truth = plant.true_mass(f_hz)
    s = plant.sensors
    sd_f = s.force.noise_v * np.sqrt(2 / N) / s.force.volts_per_unit
    sd_a = s.accel1.noise_v * np.sqrt(1 / N) / s.accel1.volts_per_unit
    rel = np.hypot(sd_f / abs(force), sd_a / abs(accel))
    bound = 5 * rel * abs(truth + plant.cup_mass_kg) + 1e-9 * abs(truth)
    return abs(mass - truth), bound, abs(truth)


def settle_error(settle_s, phase_continuous):
    """Relative error of F/a - M_c after a 10 Hz step onto the main resonance."""
    plant, clock = make_plant(noise=1.0)
    plant.set_generator(5760.0, 1.0, 0.0, True)
    clock.advance(0.50013)                     # not a whole number of cycles: phases differ
    plant.set_generator(5770.0, 1.0, 0.0, True, phase_continuous=phase_continuous)
    clock.advance(settle_s)
    volts, t = record(plant, clock, n=8192)
    truth = plant.true_mass(5770.0)
    return abs(measured_mass(plant, volts, 5770.0, t)[0] - truth) / abs(truth)
