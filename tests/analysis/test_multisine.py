"""The odd random-phase multisine and the line estimator: against known truth, their noise
against the scatter of repeated records, and the distortion they flag."""

import numpy as np
import pytest

from effmass.analysis.errors import AnalysisError
from effmass.analysis.model import oscillator_pole, pole_expansion
from effmass.analysis.multisine import estimate_lines, minimise_crest_factor, odd_multisine

N = 4000          # samples per 0.2 s period: 20 kSa/s
MS = odd_multisine(100.0, 3000.0, seed=3)
POLE, RES = oscillator_pole(0.05, 1200.0, 6.0)


def _record(ms, periods, noise, seed, cubic=0.0):
    """Acceleration a(t) = the multisine (m/s^2); force F = M_true * a per line plus, with
    ``cubic``, a term in a^3 (odd distortion); white noise on both."""
    rng = np.random.default_rng(seed)
    a = np.tile(ms.samples(N), periods) * 10.0
    spec = np.fft.rfft(a.reshape(periods, N), axis=1)
    k = np.arange(spec.shape[1])
    m_true = pole_expansion(2 * np.pi * k * ms.f0_hz, [POLE], [RES])
    # The DFT convention's e^{+i w t} phasor is the conjugate of the analysis' one.
    force = np.fft.irfft(spec * np.conj(m_true), N, axis=1).ravel()
    force = force + cubic * a**3
    return (force + noise * rng.standard_normal(force.size),
            a + noise * 0.01 * rng.standard_normal(a.size))


def test_the_multisine_is_odd_with_one_detection_line_per_group():
    assert np.all(MS.lines % 2 == 1) and np.all(MS.detection_odd % 2 == 1)
    assert not np.intersect1d(MS.lines, MS.detection_odd).size
    assert MS.detection_odd.size == (MS.lines.size + MS.detection_odd.size) // 4
    assert MS.frequencies_hz[0] >= 100.0 and MS.frequencies_hz[-1] <= 3000.0


def test_clipping_lowers_the_crest_factor():
    better = minimise_crest_factor(MS, N)
    assert better.crest_factor(N) < MS.crest_factor(N) - 0.5
    assert better.crest_factor(N) < 2.2
    np.testing.assert_array_equal(better.lines, MS.lines)


def test_the_line_masses_are_the_truth_within_their_std_and_the_std_is_the_scatter():
    truth = pole_expansion(2 * np.pi * MS.frequencies_hz, [POLE], [RES])
    est = [estimate_lines(*_record(MS, 8, 0.05, seed), N, MS) for seed in range(12)]
    z = np.array([(e.mass - truth) / e.mass_std for e in est])
    # The variance is estimated with 2 (P - 1) = 14 degrees of freedom: E z^2 = 14 / 12.
    assert np.mean(np.abs(z) ** 2) == pytest.approx(14 / 12, rel=0.1)
    scatter = np.std([e.mass for e in est], axis=0, ddof=1)
    assert np.median(scatter / est[0].mass_std) == pytest.approx(1.0, rel=0.2)
    assert not np.any(est[0].distortion_flagged)


def test_odd_distortion_is_flagged_where_it_exceeds_the_noise():
    quiet = estimate_lines(*_record(MS, 8, 0.05, 0), N, MS)
    bent = estimate_lines(*_record(MS, 8, 0.05, 0, cubic=1.5e-3), N, MS)
    assert np.all(bent.distortion_flagged) and not np.any(quiet.distortion_flagged)
    assert np.all(bent.distortion_rel > 0) and np.all(np.isfinite(bent.distortion_ratio))


def test_partial_periods_are_refused():
    f, a = _record(MS, 3, 0.0, 0)
    with pytest.raises(AnalysisError, match="whole periods"):
        estimate_lines(f[:-5], a[:-5], N, MS)
    with pytest.raises(AnalysisError, match="no odd harmonic"):
        odd_multisine(101.0, 104.0)


def _at(one_period, times, period_s):
    """A band-limited periodic signal (one period of ``N`` samples) at any ``times`` (s)."""
    spectrum = np.fft.rfft(one_period)
    k = np.nonzero(np.abs(spectrum) > 1e-12 * np.abs(spectrum).max())[0]
    weights = spectrum[k] * np.where(k == 0, 1.0, 2.0) / one_period.size
    return (np.exp(2j * np.pi * np.outer(times / period_s, k)) @ weights).real


def _offset_record(clock_error, periods=8, noise=1e-4, seed=4):
    """`_record`'s waveforms sampled by a scope clock fast by ``clock_error``: its samples are
    ``dt / (1 + e)`` apart in the generator's time; the same noise draw for every offset."""
    f1, a1 = _record(MS, 1, 0.0, 0)
    t = np.arange(periods * N) * (MS.period_s / N) / (1 + clock_error)
    rng = np.random.default_rng(seed)
    return (_at(f1, t, MS.period_s) + noise * rng.standard_normal(t.size),
            _at(a1, t, MS.period_s) + noise * 0.01 * rng.standard_normal(t.size))


@pytest.mark.parametrize("clock_error", [2e-6, -1.5e-6])
def test_a_scope_clock_off_the_generators_is_estimated_and_raises_no_distortion(clock_error):
    """Uncorrected, the lines of a scope clock off by ppm leak onto the detection lines far
    above a low noise; with the drift estimated, the distortion per band is that of locked
    clocks with the same noise, and the masses keep their truth within their std."""
    force, accel = _offset_record(clock_error)
    assert np.sum(estimate_lines(force, accel, N, MS, clock_error=0.0).distortion_flagged) >= 6
    est = estimate_lines(force, accel, N, MS)
    assert abs(est.clock_error - clock_error) < 3 * est.clock_error_std < 1e-10
    locked = estimate_lines(*_offset_record(0.0), N, MS, clock_error=0.0)
    np.testing.assert_allclose(est.distortion_ratio, locked.distortion_ratio, rtol=1e-3)
    np.testing.assert_array_equal(est.distortion_flagged, locked.distortion_flagged)
    truth = pole_expansion(2 * np.pi * MS.frequencies_hz, [POLE], [RES])
    z = np.abs(est.mass - truth) / est.mass_std
    assert np.median(z) < 1.2 and np.quantile(z, 0.99) < 4


def test_locked_clocks_give_a_clock_error_of_zero_within_its_std():
    est = estimate_lines(*_record(MS, 4, 1e-4, 5), N, MS)
    assert abs(est.clock_error) < 4 * est.clock_error_std < 1e-11
