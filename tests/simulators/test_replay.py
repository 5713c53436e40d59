"""Replay of a recorded M(f) through the plant: interpolation, file input, errors."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.analysis.spectrum import Spectrum
from effmass.simulators.clock import SimClock
from effmass.simulators.plant.errors import ReplayError
from effmass.simulators.plant.replay import ReplaySample
from effmass.simulators.plant.rig import Plant
from effmass.simulators.plant.sample import SampleModel
from effmass.simulators.plant.sensors import SensorSuite

F_HZ = np.arange(100.0, 15000.0, 10.0)
TRUTH = SampleModel.preset("tungsten")
STRESS = 2.0e5


def recorded():
    return ReplaySample.from_arrays(F_HZ, TRUTH.effective_mass(F_HZ, STRESS), STRESS,
                                    TRUTH.static_mass_kg)


def fit(y, f_hz, t):
    a = np.stack([np.cos(2 * np.pi * f_hz * t), np.sin(2 * np.pi * f_hz * t), np.ones_like(t)], 1)
    c = np.linalg.lstsq(a, y, rcond=None)[0]
    return c[0] + 1j * c[1]


def test_interpolation_hits_recorded_points_and_follows_between():
    replay = recorded()
    np.testing.assert_allclose(replay.effective_mass(F_HZ[::50]), TRUTH.effective_mass(F_HZ[::50], STRESS))
    between = F_HZ[:-1] + 5.0
    err = np.abs(replay.effective_mass(between) - TRUTH.effective_mass(between, STRESS))
    # linear between 10 Hz points: the sharp low remainder peaks (~20 Hz wide) lose most
    assert np.max(err) < 1e-2 * np.max(np.abs(TRUTH.effective_mass(F_HZ, STRESS)))
    assert np.median(err) < 1e-5 * np.max(np.abs(TRUTH.effective_mass(F_HZ, STRESS)))
    assert replay.effective_mass(0.0) == pytest.approx(TRUTH.static_mass_kg)
    assert replay.effective_mass(40e3) == replay.mass[-1]
    assert replay.effective_mass(-1000.0) == np.conj(replay.effective_mass(1000.0))


def test_replay_through_the_plant_gives_back_the_recording():
    clock = SimClock(fast=True)
    plant = Plant(recorded(), clock, seed=2, sensors=SensorSuite().with_noise(0.0))
    plant.set_generator(6000.0, 1.0, 0.0, True)
    clock.advance(0.3)
    t0 = clock.now()
    volts = plant.acquire(t0, 20000, 1e-6)
    t = t0 + 1e-6 * np.arange(20000)
    s = plant.sensors
    force = fit(volts["force"], 6000.0, t) / s.force.volts_per_unit
    accel = 0.5 * (fit(volts["accel1"], 6000.0, t) / s.accel1.volts_per_unit
                   + fit(volts["accel2"], 6000.0, t) / s.accel2.volts_per_unit)
    # the drive's harmonics leak a little into a fundamental-only fit of a 120-cycle record
    assert force / accel - plant.cup_mass_kg == pytest.approx(TRUTH.effective_mass(6000.0, STRESS), rel=1e-4)


def test_from_csv_and_from_spectrum(tmp_path):
    path = tmp_path / "run.csv"
    m = TRUTH.effective_mass(F_HZ, STRESS)
    lines = [f"# stress_pa: {STRESS}", f"# static_mass_kg: {TRUTH.static_mass_kg}",
             "# material: tungsten powder", "f_hz,M1_kg,M2_kg"]
    lines += [f"{float(f)!r},{float(v.real)!r},{float(v.imag)!r}" for f, v in zip(F_HZ, m)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    replay = ReplaySample.from_csv(path)
    assert replay.stress_pa == STRESS and replay.static_mass_kg == pytest.approx(TRUTH.static_mass_kg)
    np.testing.assert_allclose(replay.mass, m, rtol=1e-12)
    spectrum = Spectrum(F_HZ, m, stress_pa=STRESS, static_mass_kg=0.1, source="unit")
    assert ReplaySample.from_spectrum(spectrum).static_mass_kg == 0.1


def test_missing_points_are_dropped():
    m = TRUTH.effective_mass(F_HZ, STRESS).copy()
    m[10] = np.nan
    replay = ReplaySample.from_arrays(F_HZ, m)
    assert replay.f_hz.size == F_HZ.size - 1


@pytest.mark.parametrize("f, m, match", [
    ([1.0, 2.0], [1.0], "one M per frequency"),
    ([1.0, np.nan], [1.0, 2.0], "finite"),
    ([1.0, -2.0], [1.0, 2.0], "> 0"),
    ([1.0], [1.0], "at least 2"),
    ([1.0, 1.0], [1.0, 2.0], "repeated"),
])
def test_bad_arrays_are_refused(f, m, match):
    with pytest.raises(ReplayError, match=match):
        ReplaySample.from_arrays(f, m)


def test_bad_files_and_objects_are_refused(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("f_hz,M1_kg\n1,2\n", encoding="utf-8")
    with pytest.raises(ReplayError, match="bad.csv"):
        ReplaySample.from_csv(bad)
    with pytest.raises(ReplayError, match="cannot replay"):
        ReplaySample.from_csv(tmp_path / "missing.csv")
    with pytest.raises(ReplayError, match="no f_hz"):
        ReplaySample.from_spectrum(object())
    with pytest.raises(ReplayError, match="NaN"):
        recorded().effective_mass([np.nan])


@settings(deadline=None, max_examples=30)
@given(st.lists(st.tuples(st.floats(1.0, 2e4), st.floats(-1.0, 1.0), st.floats(0.0, 1.0)),
                min_size=2, max_size=30, unique_by=lambda r: r[0]))
def test_recorded_points_come_back_exactly(rows):
    f, m1, m2 = (np.array(c) for c in zip(*rows))
    replay = ReplaySample.from_arrays(f, m1 + 1j * m2)
    np.testing.assert_array_equal(replay.effective_mass(f), m1 + 1j * m2)
    np.testing.assert_array_equal(replay.effective_mass(-f), m1 - 1j * m2)
