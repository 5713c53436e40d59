"""Damping fits: parabola (Eq. quadratic) and circle (Eqs. circle_plot, cost_function)."""

import numpy as np
import pytest

from effmass.analysis.damping import circle_cost, circle_fit, parabola_fit
from effmass.analysis.errors import FitError

XI_HZ = 2.2e-5  # s, the paper's value in the Hz reading
TWO_PI = 2.0 * np.pi


def _parabola_poles(rng, n, rel_noise):
    re = rng.uniform(3000.0, 14000.0, n)
    im_true = -(XI_HZ / 2.0) * re**2
    sd_im = rel_noise * np.abs(im_true)
    f = re + 1j * (im_true + rng.normal(size=n) * sd_im)
    return TWO_PI * f, TWO_PI * (1.0 + 1j * sd_im)


def test_parabola_recovers_xi_within_its_error():
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(20):
        poles, std = _parabola_poles(rng, 10, 0.1)
        fit = parabola_fit(poles, pole_std_rad_s=std)
        hits += abs(fit.xi_s - XI_HZ) < 2.0 * fit.xi_std_s
    assert hits >= 17  # ~95 % coverage of a 2-sigma interval
    assert fit.xi_rad_s == pytest.approx(fit.xi_s / TWO_PI)
    assert fit.xi_rad_std_s == pytest.approx(fit.xi_std_s / TWO_PI)


def test_parabola_ratios_and_quality_factors_follow_the_hz_reading():
    # Paper: Q ~ 7.8 at 5.8 kHz for xi = 2.2e-5 s with frequencies in Hz.
    f = np.array([5780.0, 12200.0])
    poles = TWO_PI * (f - 1j * (XI_HZ / 2.0) * f**2)
    fit = parabola_fit(poles, residues=[-400.0, -50.0], weighting="residue")
    assert fit.xi_s == pytest.approx(XI_HZ, rel=1e-12)
    assert fit.quality_factors[0] == pytest.approx(1.0 / (XI_HZ * 5780.0), rel=1e-12)
    assert fit.quality_factors[0] == pytest.approx(7.86, abs=0.01)
    np.testing.assert_allclose(fit.xi_over_xi_c, XI_HZ * np.abs(poles / TWO_PI) / 2.0)
    assert fit.weakly_damped


def test_heavily_damped_mode_is_flagged():
    f = np.array([5000.0, 9000.0])
    xi = 1.0 / 9000.0  # Q = 1 at the upper mode
    poles = TWO_PI * (f - 1j * (xi / 2.0) * f**2)
    fit = parabola_fit(poles, residues=[1.0, 1.0], weighting="residue")
    assert not fit.weakly_damped


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"poles_rad_s": []}, "at least one"),
        ({"poles_rad_s": [1000 + 10j]}, "Im < 0"),
        ({"poles_rad_s": [1000 - 10j]}, "pole_std"),
        ({"poles_rad_s": [1000 - 10j], "weighting": "residue"}, "residues"),
        ({"poles_rad_s": [1000 - 10j], "residues": [1.0], "weighting": "residue"}, "one pole"),
        ({"poles_rad_s": [1000 - 10j], "weighting": "median"}, "weighting"),
        ({"poles_rad_s": [np.nan]}, "NaN"),
    ],
)
def test_parabola_bad_input_raises(kwargs, word):
    with pytest.raises(FitError, match=word):
        parabola_fit(**kwargs)


def test_circle_recovers_the_radius_and_brackets_it():
    rng = np.random.default_rng(5)
    radius = 1.0 / XI_HZ
    re = rng.uniform(3000.0, 14000.0, 15)
    f = re - 1j * (radius - np.sqrt(radius**2 - re**2))  # exactly on the circle
    noisy = f * np.exp(1j * 0.05 * rng.normal(size=f.size) * np.angle(f))
    residues = rng.uniform(10.0, 500.0, f.size)
    exact = circle_fit(TWO_PI * f, residues)
    assert exact.radius_hz == pytest.approx(radius, rel=1e-6)
    fit = circle_fit(TWO_PI * noisy, residues)
    lo, hi = fit.radius_band_hz
    assert lo < radius < hi
    assert lo < fit.radius_hz < hi
    assert fit.xi_s == pytest.approx(1.0 / fit.radius_hz)
    assert fit.frequency_unit == "Hz"
    chi_lo = circle_cost(lo, noisy, residues)
    assert chi_lo == pytest.approx(2.0 * fit.chi_min, rel=1e-6)


def test_circle_cost_is_zero_on_the_circle():
    radius = 1.0e4
    theta = -np.array([0.1, 0.3, 0.6])
    f = 2.0 * radius * np.sin(-theta) * np.exp(1j * theta)
    assert circle_cost(radius, f, np.ones(3)) == pytest.approx(0.0, abs=1e-12)


def test_circle_fit_needs_matching_residues():
    with pytest.raises(FitError, match="residue"):
        circle_fit([1000 - 10j, 2000 - 40j], [1.0])
