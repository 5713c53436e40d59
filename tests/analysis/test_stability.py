"""Stress cases of the default extractor: each must give the right characteristic pole within
its reported uncertainty, or a typed error; never a confident wrong pole, never a hang."""

import numpy as np
import pytest

from effmass.analysis.errors import FitError, InvalidSpectrumError
from effmass.analysis.model import oscillator_pole
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.synthetic import noisy_spectrum, parabola_mode, standard_grid_hz, tungsten_case

MAIN = oscillator_pole(0.06, 5780.0, 7.9)
SECOND = parabola_mode(8600.0, 4.0)
PULL_LIMIT = 4.5
"""|error| / reported std allowed per component (one case among ~25 at 4.5 sigma: ~1e-4)."""


def _spectrum(f_hz, modes, noise_rel, seed=0, give_std=True):
    poles = np.array([p for p, _ in modes])
    residues = np.array([a for _, a in modes])
    spectrum, _ = noisy_spectrum(f_hz, poles, residues, noise_rel, seed=seed, give_std=give_std)
    return spectrum


def _assert_found(fit, true_pole):
    err = fit.omega_star - true_pole
    std = fit.omega_star_std
    assert np.isfinite(std.real) and std.real > 0 and std.imag > 0
    assert abs(err.real) < PULL_LIMIT * std.real, f"Re off by {err.real / std.real:.1f} std"
    assert abs(err.imag) < PULL_LIMIT * std.imag, f"Im off by {err.imag / std.imag:.1f} std"


@pytest.mark.parametrize(
    "modes",
    [
        pytest.param([MAIN, oscillator_pole(0.03, 6100.0, 7.9)], id="closer-than-width"),
        pytest.param([MAIN, oscillator_pole(0.03, 6000.0, 20.0)], id="sharp-neighbour"),
        pytest.param([oscillator_pole(0.06, 150.0, 8.0), oscillator_pole(0.01, 5000.0, 8.0)], id="low-edge"),
        pytest.param([oscillator_pole(0.06, 14900.0, 8.0), oscillator_pole(0.01, 5000.0, 8.0)], id="high-edge"),
        pytest.param(
            [MAIN, oscillator_pole(6e-4, 9000.0, 8.0), oscillator_pole(6e-6, 11000.0, 5.0),
             oscillator_pole(6e-8, 3000.0, 8.0)],
            id="residues-over-six-decades",
        ),
    ],
)
def test_hard_pole_sets(modes):
    fit = fit_poles(_spectrum(standard_grid_hz(), modes, 1e-3))
    _assert_found(fit, modes[0][0])


@pytest.mark.parametrize("q_factor", [2.0, 5.0, 50.0, 500.0])
def test_quality_factor_from_2_to_500(q_factor):
    pole, residue = oscillator_pole(0.06, 5780.0, q_factor)
    fit = fit_poles(_spectrum(standard_grid_hz(), [(pole, residue)], 1e-3))
    _assert_found(fit, pole)


@pytest.mark.parametrize("noise_rel", [0.05, 0.1])
def test_noise_up_to_ten_percent(noise_rel):
    fit = fit_poles(_spectrum(standard_grid_hz(), [MAIN, SECOND], noise_rel, seed=3))
    _assert_found(fit, MAIN[0])


@pytest.mark.parametrize(
    "missing",
    [
        pytest.param(np.random.default_rng(0).random(1490) < 0.1, id="ten-percent-nan"),
        pytest.param(slice(500, 600), id="gap-below-peak"),
        pytest.param(slice(545, 615), id="gap-over-peak"),
    ],
)
def test_missing_points(missing):
    spectrum = _spectrum(standard_grid_hz(), [MAIN, SECOND], 1e-3)
    mass = np.array(spectrum.mass)
    mass[missing] = np.nan
    holed = Spectrum(spectrum.f_hz, mass, spectrum.mass_std, static_mass_kg=spectrum.static_mass_kg)
    fit = fit_poles(holed)
    assert any("dropped" in note for note in fit.notes)
    _assert_found(fit, MAIN[0])


@pytest.mark.parametrize(
    "f_hz",
    [
        pytest.param(np.geomspace(100.0, 15000.0, 300), id="log-spaced"),
        pytest.param(np.linspace(5000.0, 6600.0, 30), id="30-points"),
        pytest.param(np.linspace(5300.0, 6300.0, 12), id="12-points"),
    ],
)
def test_non_uniform_and_short_grids(f_hz):
    fit = fit_poles(_spectrum(f_hz, [MAIN, SECOND], 1e-3))
    _assert_found(fit, MAIN[0])


def test_too_short_a_grid_is_a_typed_error():
    with pytest.raises(InvalidSpectrumError, match="at least 10"):
        fit_poles(_spectrum(np.linspace(5300.0, 6300.0, 8), [MAIN], 1e-3))


@pytest.mark.parametrize("give_std", [True, False])
@pytest.mark.parametrize("seed", range(6))
def test_pure_noise_is_no_resonance(seed, give_std):
    # A "mode" 1e6 times below the noise: the data are noise.
    spectrum = _spectrum(standard_grid_hz(), [oscillator_pole(1e-9, 5000.0, 8.0)], 1e6, seed, give_std)
    with pytest.raises(FitError, match="no resonance"):
        fit_poles(spectrum)


def test_nan_everywhere_is_a_typed_error():
    f = standard_grid_hz()
    with pytest.raises(InvalidSpectrumError, match="finite mass"):
        fit_poles(Spectrum(f, np.full(f.size, np.nan + 0j)))


def _with_std(spectrum, factor):
    return Spectrum(spectrum.f_hz, spectrum.mass, spectrum.mass_std * factor,
                    static_mass_kg=spectrum.static_mass_kg)


@pytest.mark.parametrize("understated", [1.15, 4.0])
def test_understated_noise_widens_the_uncertainty(understated):
    honest = _spectrum(standard_grid_hz(), [MAIN, SECOND], 1e-3, seed=2)
    plain = fit_poles(honest)
    scaled = fit_poles(_with_std(honest, 1 / understated))
    assert any("scaled up" in note for note in scaled.notes)
    # Never more confident than the fit with the true noise (a 4x understated noise also lets
    # the BIC admit extra poles, which widens it further).
    assert scaled.omega_star_std.real > 0.95 * plain.omega_star_std.real
    assert scaled.omega_star_std.imag > 0.95 * plain.omega_star_std.imag
    _assert_found(scaled, MAIN[0])


def test_degenerate_background_pair_is_repaired():
    # This draw's first refinement sends the background pair to |p| ~ 4x the band, where it
    # makes every residual proposal degenerate; the repair drops the pair that carries the
    # degeneracy instead of a mode.
    case = tungsten_case(1e-2, seed=100, background=3)
    fit = fit_poles(case.spectrum)
    assert fit.poles.size >= 4
    _assert_found(fit, case.omega_star)
