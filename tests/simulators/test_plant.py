"""The Plant: waveforms, F/a against the truth, transients, distortion, shaker, thread safety."""

import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from effmass.simulators.plant.cup import CupGeometry, ShakerPlant
from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.sample import EmptyCup, SolidMass
from effmass.simulators.plant.transient import ModalSegment, ModalSystem, synthesize
from tests.simulators.plant_cases import (
    DT,
    TUNGSTEN,
    N,
    force_over_acceleration_error,
    make_plant,
    measured_mass,
    record,
    settle_error,
    sine_fit,
)


@pytest.mark.parametrize("noise", [0.0, 1.0, 10.0])
@pytest.mark.parametrize("f_hz", [300.0, 5770.0, 12000.0])
def test_force_over_acceleration_gives_back_the_true_mass(noise, f_hz):
    err, bound, _ = force_over_acceleration_error(noise, f_hz)
    assert err < bound


def test_app_estimation_reads_the_plant_in_the_same_convention():
    """The one place that makes samples (rig.py) and the one that reads them (estimation.py)."""
    from effmass.app.estimation import effective_mass, fit_sines

    plant, clock = make_plant()
    plant.set_generator(5500.0, 1.0, 0.0, True)
    clock.advance(0.2)
    t0 = clock.now()
    volts = plant.acquire(t0, N, DT)
    s = plant.sensors
    rows = np.stack([volts["force"] / s.force.volts_per_unit,
                     volts["accel1"] / s.accel1.volts_per_unit,
                     volts["accel2"] / s.accel2.volts_per_unit])
    fit = fit_sines(rows, DT, 5500.0, t0=t0)
    est = effective_mass(*fit.amplitude, plant.cup_mass_kg, *fit.amplitude_std)
    err = abs(est.mass - plant.true_mass(5500.0))
    assert err < 5 * est.mass_std


def test_reference_masses():
    for sample, expected in ((EmptyCup(), 0.0), (SolidMass(0.0523), 0.0523)):
        plant, clock = make_plant(sample, noise=0.0)
        plant.set_generator(2000.0, 1.0, 0.0, True)
        clock.advance(0.5)
        volts, t = record(plant, clock)
        mass = measured_mass(plant, volts, 2000.0, t)[0]
        assert mass == pytest.approx(expected, abs=1e-9)


def test_accelerometers_differ_but_average_to_the_cup_acceleration():
    plant, clock = make_plant(SolidMass(0.05), noise=0.0)
    plant.set_generator(14000.0, 1.0, 0.0, True)
    clock.advance(0.5)
    volts, t = record(plant, clock)
    s = plant.sensors
    a1 = sine_fit(volts["accel1"], 14000.0, t)[0] / s.accel1.volts_per_unit
    a2 = sine_fit(volts["accel2"], 14000.0, t)[0] / s.accel2.volts_per_unit
    force = sine_fit(volts["force"], 14000.0, t)[0] / s.force.volts_per_unit
    assert 1e-3 < abs(a1 / a2 - 1) < 0.2
    assert force / (0.5 * (a1 + a2)) == pytest.approx(plant.cup_mass_kg + 0.05, rel=1e-9)


def test_phasor_convention_of_the_drive_monitor():
    plant, clock = make_plant(noise=0.0)
    clock.advance(1.0)
    t_change = clock.now()
    plant.set_generator(1000.0, 2.0, 0.25, True, phase_continuous=False)   # phase 0 at t_change
    volts, t = record(plant, clock, n=10000)
    phasor = sine_fit(volts["drive"], 1000.0, t - t_change, harmonics=1)[0]
    assert phasor == pytest.approx(1.0 + 0j, abs=1e-9)        # v = Re(P) cos + Im(P) sin
    assert volts["drive"].mean() == pytest.approx(0.25, abs=1e-3)
    clock.advance(0.25e-3)                                     # a quarter period later
    plant.set_generator(1000.0, 2.0, 0.25, True)               # phase-continuous: no jump
    volts2, t2 = record(plant, clock, n=10000)
    assert sine_fit(volts2["drive"], 1000.0, t2 - t_change, harmonics=1)[0] == pytest.approx(1.0, abs=1e-9)


def test_record_spanning_a_change_matches_the_pieces():
    plant, clock = make_plant(noise=0.0)
    plant.set_generator(3000.0, 1.0, 0.0, True)
    clock.advance(0.01)
    t0 = clock.now()
    clock.advance(0.004)
    plant.set_generator(3010.0, 1.0, 0.0, True, phase_continuous=False)
    whole = plant.acquire(t0, 8000, DT)
    first = plant.acquire(t0, 4000, DT)
    second = plant.acquire(t0 + 4000 * DT, 4000, DT)
    for key in whole:
        np.testing.assert_allclose(whole[key], np.concatenate([first[key], second[key]]),
                                   atol=1e-12)


def test_output_off_rings_down_to_silence():
    plant, clock = make_plant(noise=0.0)
    plant.set_generator(5000.0, 1.0, 0.0, True)
    clock.advance(0.1)
    plant.set_generator(5000.0, 1.0, 0.0, False)
    just_after, _ = record(plant, clock, n=2000)
    clock.advance(2.0)
    later, _ = record(plant, clock, n=2000)
    assert np.max(np.abs(just_after["force"])) > 1e-2
    assert np.max(np.abs(later["force"])) < 1e-9
    assert np.all(later["drive"] == 0)


def test_short_settle_is_measurably_wrong_and_long_settle_right():
    short, long_ = settle_error(0.2e-3, False), settle_error(50e-3, False)
    continuous = settle_error(0.2e-3, True)
    assert short > 1e-2
    assert long_ < 1e-4
    assert continuous < short / 5


def test_shaker_suspension_rings_after_switch_on():
    plant, clock = make_plant(SolidMass(0.05), noise=0.0)
    plant.set_generator(100.0, 1.0, 0.0, True, phase_continuous=False)
    early, t = record(plant, clock, n=20000, dt=5e-6)             # first 0.1 s
    clock.advance(1.0)
    late, t_late = record(plant, clock, n=40000, dt=5e-6)
    phasors = sine_fit(late["accel1"], 100.0, t_late)           # steady state (same segment)
    steady = sum((p * np.exp(-2j * np.pi * (k + 1) * 100.0 * t)).real for k, p in enumerate(phasors))
    ring = np.abs(early["accel1"] - steady)
    late_ring = np.abs(late["accel1"] - sum(
        (p * np.exp(-2j * np.pi * (k + 1) * 100.0 * t_late)).real for k, p in enumerate(phasors)))
    # the 28 Hz suspension (Q 2) rings for tens of ms after the switch-on
    assert ring[:4000].max() > 0.05 * np.abs(steady).max()
    assert ring[-2000:].max() < ring[:4000].max() / 10
    assert late_ring.max() < 1e-6 * np.abs(steady).max()


@settings(deadline=None, max_examples=15)
@given(f1=st.floats(200.0, 14000.0), f2=st.floats(200.0, 14000.0), wait=st.floats(1e-4, 5e-3),
       continuous=st.booleans())
def test_force_and_acceleration_stay_continuous_across_a_change(f1, f2, wait, continuous):
    plant, clock = make_plant(noise=0.0)
    plant.set_generator(f1, 1.0, 0.0, True)
    clock.advance(wait)
    t_change = clock.now()
    plant.set_generator(f2, 1.0, 0.0, True, phase_continuous=continuous)
    eps = 1e-12                                                  # the signals' slope x eps is negligible
    before = plant.acquire(t_change - eps, 1, eps)               # the old segment's last sample
    after = plant.acquire(t_change, 1, eps)                      # the new segment's first
    for key in ("force", "accel1", "accel2"):
        scale = np.max(np.abs(plant.acquire(t_change, 200, 2e-6)[key]))
        assert abs(after[key][0] - before[key][0]) < 1e-5 * scale


def test_transient_matches_direct_integration():
    poles = np.array([2 * np.pi * (1000 - 50j), 2 * np.pi * (2500 - 300j), -2j * np.pi * 800])
    residues = np.array([-3000.0 + 200j, -800.0 - 100j, 400j])
    system = ModalSystem(poles, residues)
    w1, w2, t1 = 2 * np.pi * 900.0, 2 * np.pi * 1300.0, 2.3e-3
    x1, x2 = 0.5 * (1.0 + 0.3j), 0.5 * (-0.4 + 1.0j)        # phase jump at t1
    seg1 = ModalSegment.start(system, 0.0, [x1], [w1], None)
    seg2 = ModalSegment.start(system, t1, [x2], [w2], seg1)

    def drive(t):
        x, w, tk = (x1, w1, 0.0) if t < t1 else (x2, w2, t1)
        return 2 * (x * np.exp(-1j * w * (t - tk))).real

    def rhs(t, y):
        return -1j * poles * y - 1j * residues * drive(t)

    t_end = 6e-3
    ref = solve_ivp(rhs, (0, t1), np.zeros(3, complex), rtol=1e-10, atol=1e-12, dense_output=True)
    ref2 = solve_ivp(rhs, (t1, t_end), ref.y[:, -1], rtol=1e-10, atol=1e-12, dense_output=True)
    t = np.linspace(t1, t_end, 200)
    expected = 2 * ref2.sol(t).sum(axis=0).real
    out = np.zeros((1, t.size))
    x, s = seg2.output()
    synthesize(x[None, :], s, 0.0, t[1] - t[0], np.array([1e-300]), out)
    np.testing.assert_allclose(out[0], expected, atol=1e-6 * np.max(np.abs(expected)))


def test_distortion_grows_with_drive_level():
    levels = []
    for vpp in (0.5, 2.0):
        plant, clock = make_plant(SolidMass(0.05), noise=0.0)
        plant.set_generator(1000.0, vpp, 0.0, True)
        clock.advance(0.5)
        volts, t = record(plant, clock, n=20000)
        h = sine_fit(volts["accel1"], 1000.0, t)
        levels.append(np.abs(h[1:] / h[0]))
    (h2_low, h3_low), (h2_high, h3_high) = levels
    assert h2_high / h2_low == pytest.approx(4.0, rel=0.02)
    assert h3_high / h3_low == pytest.approx(16.0, rel=0.05)


def test_shaker_transfer_needs_level_control():
    shaker = ShakerPlant()
    w = 2 * np.pi * np.geomspace(100, 15000, 200)
    db = 20 * np.log10(np.abs(shaker.transfer(w)) / (shaker.sensitivity_ms2_per_v * shaker.amplifier_gain))
    assert db.max() - db.min() > 10 and db.max() < 10 and db.min() > -10


def test_cup_mass_from_geometry():
    cup = CupGeometry()
    parts = cup.mass_parts_kg()
    assert cup.mass_kg == pytest.approx(sum(parts.values()))
    assert 0.04 < cup.mass_kg < 0.07                       # aluminium: ~55 g
    steel = CupGeometry(body_density_kg_m3=7850.0)
    assert steel.mass_kg > 2 * cup.mass_kg


def test_cap_turns_drive_the_sample_stress():
    plant, _ = make_plant(turns=0.0)
    assert plant.stress_pa == 0.0 and plant.sample_stress_pa == plant.min_stress_pa
    turns = plant.cap.turns_for(plant.press.displacement_for_stress(44.8e3))
    plant.cap_turns = turns
    assert plant.cap_turns == turns
    assert plant.stress_pa == pytest.approx(44.8e3, rel=1e-9)
    f = np.arange(3000.0, 9000.0, 5.0)
    peak = f[np.argmax(plant.true_mass(f).imag)]
    assert peak == pytest.approx(TUNGSTEN.omega_star(44.8e3).real / (2 * np.pi), abs=10)


def test_launcher_dicts():
    plant, _ = make_plant()
    limits = plant.shaker_limits_dict()
    assert limits["amplifier_gain"] == 10.0 and limits["max_drive_vpp"] == 4.0
    sensors = plant.sensor_file_dict()
    assert sensors["force"]["sensitivity_mv_per_n"] == pytest.approx(112.4)
    assert set(sensors["accel1"]) == {"model", "serial", "sensitivity_mv_per_ms2", "conditioner_gain"}


def test_concurrent_use_is_safe():
    plant, clock = make_plant()
    errors = []

    def reader():
        try:
            for _ in range(20):
                plant.acquire(clock.now(), 4096, DT)
        except Exception as exc:
            errors.append(exc)

    threads = [threading.Thread(target=reader) for _ in range(2)]
    for th in threads:
        th.start()
    for k in range(40):
        plant.set_generator(1000.0 + k, 1.0, 0.0, True)
        clock.advance(1e-3)
    for th in threads:
        th.join(timeout=10)
    assert not errors and not any(th.is_alive() for th in threads)


@pytest.mark.parametrize("call, match", [
    (lambda p: p.set_generator(0.0, 1.0, 0.0, True), "frequency_hz"),
    (lambda p: p.set_generator(1e3, -1.0, 0.0, True), "amplitude_vpp"),
    (lambda p: p.set_generator(1e3, 1.0, float("nan"), True), "offset_v"),
    (lambda p: p.acquire(0.0, 0, 1e-6), "record length"),
    (lambda p: p.acquire(0.0, 10, -1e-6), "dt"),
    (lambda p: p.acquire(float("inf"), 10, 1e-6), "t0"),
    (lambda p: setattr(p, "cap_turns", float("nan")), "cap turns"),
])
def test_bad_requests_are_refused(call, match):
    plant, _ = make_plant()
    with pytest.raises(PlantParameterError, match=match):
        call(plant)
