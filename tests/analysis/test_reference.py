"""The paper's reference method (Bulirsch-Stoer + Muller + subtraction) on known truth."""

import numpy as np
import pytest

from effmass.analysis.errors import AnalysisError, FitError
from effmass.analysis.model import oscillator_pole
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.prepare import prepare
from effmass.analysis.reference import fit_reference
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.synthetic import noisy_spectrum, tungsten_case


def _match(found, truth):
    return np.array([np.argmin(np.abs(found - p)) for p in truth])


def test_exact_on_clean_data():
    case = tungsten_case(noise_rel=0.0, give_std=False)
    fit = fit_reference(prepare(case.spectrum), draws=5)
    assert fit.poles.size == case.poles.size
    idx = _match(fit.poles, case.poles)
    np.testing.assert_allclose(fit.poles[idx], case.poles, rtol=1e-6)
    np.testing.assert_allclose(fit.residues[idx], case.residues, rtol=1e-6)
    assert fit.omega_star == pytest.approx(case.omega_star, rel=1e-9)
    assert fit.method.startswith("reference")
    assert np.all(np.isfinite(fit.pole_std))


def test_noisy_data_recover_the_main_poles_within_the_monte_carlo_error():
    case = tungsten_case(noise_rel=1e-3, seed=3)
    fit = fit_reference(prepare(case.spectrum), draws=20, seed=1)
    star = fit.omega_star
    assert abs(star / case.omega_star - 1) < 2e-3
    z_re = (star - case.omega_star).real / fit.omega_star_std.real
    z_im = (star - case.omega_star).imag / fit.omega_star_std.imag
    assert abs(z_re) < 4 and abs(z_im) < 4
    # The two strongest secondary modes are found too, with an honest error.
    for k in (1, 2):
        j = int(np.argmin(np.abs(fit.poles - case.poles[k])))
        dev = fit.poles[j] - case.poles[k]
        assert abs(dev.real) < 4 * fit.pole_std[j].real + 1e-3 * abs(case.poles[k])
    assert any("Monte-Carlo" in note for note in fit.notes)


def test_noise_amplification_is_visible_in_the_error():
    # Ten times the noise gives a clearly larger Monte-Carlo error on omega*.
    errs = []
    for noise in (1e-4, 1e-3):
        case = tungsten_case(noise_rel=noise, seed=0)
        errs.append(abs(fit_reference(prepare(case.spectrum), draws=10).omega_star_std))
    assert 3.0 < errs[1] / errs[0] < 30.0


def test_fit_poles_dispatches_to_the_reference_method():
    case = tungsten_case(noise_rel=0.0, give_std=False, secondary=())
    fit = fit_poles(case.spectrum, method="reference", draws=5)
    assert fit.poles.size == 1
    assert fit.omega_star == pytest.approx(case.omega_star, rel=1e-9)


def test_all_points_option_and_linearised_uncertainty():
    f = np.arange(100.0, 15000.0, 100.0)
    case = tungsten_case(noise_rel=1e-4, f_hz=f, secondary=((8600.0, 4.0),))
    fit = fit_reference(prepare(case.spectrum), nodes=None, uncertainty="linearised")
    assert "all points" in fit.method
    assert fit.omega_star == pytest.approx(case.omega_star, rel=1e-3)
    assert np.all(fit.pole_std.real > 0)
    assert any("Cramer-Rao" in note for note in fit.notes)


def test_pure_noise_has_no_peak():
    f = np.arange(100.0, 15000.0, 10.0)
    rng = np.random.default_rng(0)
    mass = 0.1 + 1e-3 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    spectrum = Spectrum(f, mass, mass_std=np.full(f.size, 1.4e-3), static_mass_kg=0.1)
    with pytest.raises(FitError, match="no peak"):
        fit_reference(prepare(spectrum))


def test_single_mode_without_noise_information():
    p, a = oscillator_pole(0.05, 4000.0, 10.0)
    spectrum, _ = noisy_spectrum(np.arange(100.0, 15000.0, 10.0), [p], [a], 1e-4, give_std=False)
    fit = fit_reference(prepare(spectrum), draws=8)
    assert fit.poles.size == 1
    assert fit.poles[0] == pytest.approx(p, rel=1e-3)
    assert fit.residues[0] == pytest.approx(a, rel=1e-2)


@pytest.mark.parametrize(
    ("options", "word"),
    [
        ({"nodes": 2}, "nodes"),
        ({"stride": 0}, "stride"),
        ({"max_poles": 0}, "max_poles"),
        ({"min_snr": -1.0}, "min_snr"),
        ({"draws": 2}, "draws"),
        ({"uncertainty": "bootstrap"}, "uncertainty"),
        ({"max_iterations": 1}, "max_iterations"),
        ({"nodes": "many"}, "nodes"),
        ({"window": 3}, "unknown option"),
    ],
)
def test_bad_options_raise(options, word):
    case = tungsten_case(noise_rel=0.0, give_std=False, secondary=())
    with pytest.raises(AnalysisError, match=word):
        fit_reference(prepare(case.spectrum), **options)
