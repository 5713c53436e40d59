"""Stress scaling: power law, exponent propagation, collapse metric, up/down comparison."""

import numpy as np
import pytest

from effmass.analysis.errors import FitError
from effmass.analysis.model import oscillator_pole, pole_expansion
from effmass.analysis.scaling import (
    THEORY_ROWS,
    collapse_quality,
    exponents,
    power_law_fit,
    reversibility,
)

TWO_PI = 2.0 * np.pi
STRESSES = np.geomspace(44.8e3, 6.39e6, 13)  # the paper's 13 stresses


def _paper_series(rng, rel_noise):
    f_khz = 3.27 * (STRESSES / 1e3) ** 0.15
    omega = TWO_PI * 1e3 * f_khz * (1.0 + rel_noise * rng.normal(size=STRESSES.size))
    return omega, rel_noise * omega


def test_power_law_recovers_the_paper_exponent_within_its_error():
    rng = np.random.default_rng(11)
    inside = 0
    for _ in range(30):
        omega, std = _paper_series(rng, 0.01)
        fit = power_law_fit(STRESSES, omega, std)
        inside += abs(fit.omega_prime - 0.15) < 2.0 * fit.omega_prime_std
        assert fit.r2 > 0.9
    assert inside >= 25
    assert fit.prefactor_khz == pytest.approx(3.27, abs=4 * fit.prefactor_std_khz)
    # The paper's figures: 5.8 kHz at 44.8 kPa and 12.2 kHz at 6.39 MPa.
    assert fit.predict_hz(44.8e3) == pytest.approx(5.78e3, rel=0.03)
    assert fit.predict_hz(6.39e6) == pytest.approx(12.2e3, rel=0.03)


def test_exact_power_law_and_shear_modulus_normalisation():
    omega = TWO_PI * 1e3 * 3.27 * (STRESSES / 1e3) ** 0.15
    fit = power_law_fit(STRESSES, omega, 0.0 * omega)
    assert fit.omega_prime == pytest.approx(0.15, rel=1e-12)
    assert fit.r2 == pytest.approx(1.0)
    g = 160e9
    fit_g = power_law_fit(STRESSES, omega, 0.0 * omega, shear_modulus_pa=g)
    assert fit_g.omega_prime == pytest.approx(0.15, rel=1e-12)
    assert fit_g.normalised_by_shear_modulus
    assert fit_g.prefactor_khz == pytest.approx(3.27 * (g / 1e3) ** 0.15, rel=1e-10)


def test_two_stresses_need_uncertainties():
    with pytest.raises(FitError, match="third stress"):
        power_law_fit([1e5, 1e6], [3e4, 4e4])
    fit = power_law_fit([1e5, 1e6], [3e4, 4e4], [300.0, 400.0])
    assert fit.error_source == "propagated"
    assert fit.omega_prime_std > 0


@pytest.mark.parametrize(
    ("stress", "omega", "word"),
    [([1e5, 1e5], [3e4, 3e4], "two distinct"), ([1e5, -1e6], [3e4, 4e4], "> 0"), ([1e5], [3e4, 4e4], "one per run")],
)
def test_power_law_bad_input(stress, omega, word):
    with pytest.raises(FitError, match=word):
        power_law_fit(stress, omega)


def test_paper_tungsten_exponents():
    e = exponents(0.15, 0.02, 1.15, 0.01)
    assert e.omega == pytest.approx(0.1725)
    assert e.delta == pytest.approx(0.0975)
    assert e.delta_std == pytest.approx(0.02, abs=0.005)
    assert e.delta_deviation_sigmas < -10  # far below mean field, as the paper concludes


def test_exponent_propagation_matches_monte_carlo():
    rng = np.random.default_rng(2)
    op = rng.normal(0.21, 0.02, 200_000)
    al = rng.normal(1.25, 0.05, 200_000)
    e = exponents(0.21, 0.02, 1.25, 0.05)
    assert e.omega_std == pytest.approx(np.std(al * op), rel=0.02)
    assert e.delta_std == pytest.approx(np.std(al * op + (1 - al) / 2), rel=0.02)


def test_theory_rows_are_consistent():
    for _, op, alpha, om, delta in THEORY_ROWS:
        assert om == pytest.approx(alpha * op)
        assert delta == pytest.approx(om + (1 - alpha) / 2)


def test_exponents_reject_bad_alpha():
    with pytest.raises(FitError, match="alpha"):
        exponents(0.15, 0.02, 0.0, 0.01)


def _oscillator_curves(f_star_list):
    f = np.arange(100.0, 15000.0, 10.0)
    out = []
    for fs in f_star_list:
        p, a = oscillator_pole(0.1, fs, 7.0)
        out.append(pole_expansion(TWO_PI * f, [p], [a]))
    return f, out


def test_collapse_metric_is_small_for_self_similar_curves():
    f_star = [4000.0, 5000.0, 6000.0]
    f, curves = _oscillator_curves(f_star)
    col = collapse_quality([f] * 3, curves, [0.1] * 3, [TWO_PI * x for x in f_star])
    assert col.spread_scaled < 1e-3
    assert col.spread_raw > 0.1
    assert col.ratio < 0.01
    wrong = collapse_quality([f] * 3, curves, [0.1] * 3, [TWO_PI * 5000.0] * 3)
    assert wrong.spread_scaled == pytest.approx(wrong.spread_raw, rel=1e-6)


def test_collapse_needs_two_curves():
    f, curves = _oscillator_curves([5000.0])
    with pytest.raises(FitError, match="two or more"):
        collapse_quality([f], curves, [0.1], [TWO_PI * 5000.0])


def test_reversibility_of_identical_paths_and_of_different_ones():
    rng = np.random.default_rng(4)
    up = _paper_series(rng, 0.01)
    down = _paper_series(rng, 0.01)
    rev = reversibility((STRESSES, *up), (STRESSES[::-1], down[0][::-1], down[1][::-1]))
    assert rev.difference_sigmas < 3
    steeper = TWO_PI * 1e3 * 3.27 * (STRESSES / 1e3) ** 0.25
    rev2 = reversibility((STRESSES, *up), (STRESSES, steeper, 0.01 * steeper))
    assert rev2.difference == pytest.approx(0.1, abs=0.03)
    assert rev2.difference_sigmas > 3
