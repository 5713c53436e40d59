import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.app.errors import MeasurementError
from effmass.app.estimation import complex_amplitude, effective_mass, fit_halves, fit_sines


def _sine(x, f, t, dc=0.0, k=1):
    w = 2 * np.pi * f * k
    return dc + x.real * np.cos(w * t) + x.imag * np.sin(w * t)


@settings(deadline=None, max_examples=60)
@given(cycles=st.floats(1.3, 50.0), spc=st.floats(12.0, 40.0),
       amp=st.floats(1e-3, 1e3), phase=st.floats(-np.pi, np.pi),
       dc_ratio=st.floats(-5.0, 5.0), t0=st.floats(0.0, 10.0))
def test_three_parameter_fit_recovers_amplitude_phase_and_dc(cycles, spc, amp, phase, dc_ratio, t0):
    f = 1000.0
    dt = 1 / (spc * f)
    n = int(cycles * spc)
    t = t0 + dt * np.arange(n)
    x = amp * np.exp(1j * phase)
    y = _sine(x, f, t, dc=dc_ratio * amp)
    got, dc, rms = complex_amplitude(y, dt, f, t0)
    assert abs(got - x) <= 1e-8 * amp
    assert dc == pytest.approx(dc_ratio * amp, abs=1e-8 * amp)
    assert rms <= 1e-8 * amp


@settings(deadline=None, max_examples=30)
@given(cycles=st.floats(2.1, 30.0), h2=st.floats(0.0, 0.3), h3=st.floats(0.0, 0.3))
def test_harmonic_fit_gives_thd_and_an_unbiased_fundamental(cycles, h2, h3):
    f, dt = 2500.0, 1 / (20 * 2500.0)
    t = dt * np.arange(int(cycles * 20))
    x = 0.8 - 0.3j
    y = _sine(x, f, t, 0.05) + _sine(h2 * abs(x) + 0j, f, t, k=2) + _sine(1j * h3 * abs(x), f, t, k=3)
    fit = fit_sines(y, dt, f)
    assert abs(fit.amplitude[0] - x) < 1e-9
    assert fit.thd[0] == pytest.approx(np.hypot(h2, h3), abs=1e-9)


def test_channels_are_fitted_together_and_noise_gives_snr_and_standard_error():
    rng = np.random.default_rng(1)
    f, dt, n = 777.0, 1e-5, 5000
    t = dt * np.arange(n)
    xs = np.array([1.0 + 0.5j, -0.2 + 0.1j, 0.03j])
    sigma = 0.01
    trials = []
    for _ in range(200):
        y = np.stack([_sine(x, f, t) for x in xs]) + rng.normal(0, sigma, (3, n))
        trials.append(fit_sines(y, dt, f))
    est = np.array([tr.amplitude for tr in trials])
    spread = np.sqrt(np.mean(np.abs(est - xs) ** 2, axis=0))
    reported = np.mean([tr.amplitude_std for tr in trials], axis=0)
    np.testing.assert_allclose(reported, spread, rtol=0.15)
    np.testing.assert_allclose(reported, sigma * np.sqrt(2 * 2 / n), rtol=0.05)
    snr = trials[0].snr_db
    np.testing.assert_allclose(snr, 20 * np.log10(np.abs(xs) / np.sqrt(2) / sigma), atol=0.3)


def test_mass_and_its_propagated_standard_error():
    rng = np.random.default_rng(2)
    force, a1, a2, mc = 3.0 - 1.0j, 10.0 + 0.2j, 9.8 + 0.1j, 0.05
    s_f, s_a = 0.01, 0.05
    truth = effective_mass(force, a1, a2, mc)
    assert truth.mass == pytest.approx(force / ((a1 + a2) / 2) - mc)

    def noisy(s, size):
        return s / np.sqrt(2) * (rng.normal(size=size) + 1j * rng.normal(size=size))

    m = [effective_mass(force + noisy(s_f, None), a1 + noisy(s_a, None),
                        a2 + noisy(s_a, None), mc).mass for _ in range(4000)]
    spread = np.sqrt(np.mean(np.abs(np.array(m) - truth.mass) ** 2))
    predicted = effective_mass(force, a1, a2, mc, s_f, s_a, s_a).mass_std
    assert predicted == pytest.approx(spread, rel=0.1)


@pytest.mark.parametrize("samples, dt, f, words", [
    (np.array([1.0, np.nan, 2.0, 3.0, 4.0]), 1e-3, 10.0, "NaN"),
    (np.ones(100), 0.0, 10.0, "positive"),
    (np.ones(100), 1e-3, 600.0, "Nyquist"),
    (np.ones(3), 1e-3, 10.0, "cannot fit"),
])
def test_bad_records_raise_measurement_error(samples, dt, f, words):
    with pytest.raises(MeasurementError, match=words):
        fit_sines(samples, dt, f)


def test_zero_acceleration_is_refused():
    with pytest.raises(MeasurementError, match="acceleration"):
        effective_mass(1.0, 0j, 0j, 0.1)


@settings(deadline=None, max_examples=30)
@given(cycles=st.floats(3.0, 40.0), decay=st.floats(0.0, 0.5))
def test_halves_agree_on_a_steady_sine_and_differ_under_a_decaying_transient(cycles, decay):
    f, dt = 1000.0, 1 / 16000.0
    t = dt * np.arange(int(cycles * 16))
    steady = _sine(0.5 + 0.2j, f, t, dc=0.1)
    first, second = fit_halves(steady, dt, f)
    assert abs(first.amplitude[0] - second.amplitude[0]) < 1e-9
    # A transient at a nearby mode frequency, decaying over the record.
    transient = decay * np.exp(-t / (t[-1] / 3)) * np.cos(2 * np.pi * 1.3 * f * t)
    a, b = fit_halves(steady + transient, dt, f)
    # Over many cycles the off-frequency transient leaks less (as 1/cycles) into either fit.
    if decay > 0.05 and cycles <= 20:
        assert abs(a.amplitude[0] - b.amplitude[0]) > 1e-3
    with pytest.raises(MeasurementError, match="too short"):
        fit_halves(steady[:7], dt, f)
