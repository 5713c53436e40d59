"""Monte-Carlo accuracy of the default extractor against the truth and the Cramer-Rao bound.

Targets (issue 4): the characteristic pole unbiased, ``|bias| < 0.5 CRB``, with a scatter
within ``1.1 CRB``, and an honest reported uncertainty (spread of error/std near 1). With
``N`` draws the estimates themselves scatter (bias by ``~1/sqrt(N)`` CRB, a spread ratio
by ``~1/sqrt(2N)``), so each target is checked with a two-standard-error allowance: the test
fails when the estimator is significantly worse than the target, not by bad luck.
"""

import numpy as np
import pytest

from effmass.analysis.crb import cramer_rao
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.prepare import prepare
from effmass.analysis.refine import refine
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.synthetic import tungsten_case
from effmass.simulators.plant.sample import SampleModel


def _monte_carlo(noise_rel, draws, **case_options):
    """Errors of omega* in CRB units and in reported-std units over ``draws`` noise draws."""
    truth = tungsten_case(noise_rel, seed=0, **case_options)
    bound = cramer_rao(prepare(truth.spectrum), truth.poles, truth.residues).pole_std[truth.star_index]
    err, std = [], []
    for seed in range(draws):
        case = tungsten_case(noise_rel, seed=1000 + seed, **case_options)
        fit = fit_poles(case.spectrum)
        err.append(fit.omega_star - case.omega_star)
        std.append(fit.omega_star_std)
    err, std = np.array(err), np.array(std)
    in_crb = err.real / bound.real + 1j * err.imag / bound.imag
    pulls = err.real / std.real + 1j * err.imag / std.imag
    return in_crb, pulls


def _assert_targets(in_crb, pulls, bias_target=0.5, spread_target=1.1):
    n = in_crb.size
    for part in (np.real, np.imag):
        errors, pull = part(in_crb), part(pulls)
        spread = errors.std(ddof=1)
        assert abs(errors.mean()) < bias_target + 2.0 * spread / np.sqrt(n), f"bias {errors.mean():.2f} CRB"
        assert spread < spread_target * (1.0 + 2.0 / np.sqrt(2 * n)), f"scatter {spread:.2f} CRB"
        assert 0.7 < pull.std(ddof=1) < 1.4, f"error/std spread {pull.std(ddof=1):.2f}"


@pytest.mark.parametrize("noise_rel", [1e-3, 1e-2, 3e-2])
def test_characteristic_pole_is_efficient_and_unbiased(noise_rel):
    in_crb, pulls = _monte_carlo(noise_rel, draws=40)
    _assert_targets(in_crb, pulls)


def test_remainder_below_the_noise_does_not_bias():
    # 50 tiny modes (peaks 1e-4..1e-3 of max |M|): harmless at 1 % noise (see docs/bench).
    in_crb, pulls = _monte_carlo(1e-2, draws=25, remainder=50)
    _assert_targets(in_crb, pulls)


def test_broad_background_above_the_band_is_absorbed():
    in_crb, pulls = _monte_carlo(1e-3, draws=25, background=3)
    # The background pair costs precision the bound (background known) does not charge.
    _assert_targets(in_crb, pulls, spread_target=1.35)


@pytest.mark.parametrize(
    ("preset", "stress_pa"), [("tungsten", 1e6), ("glass", 3e5), ("steel", 6.39e6)]
)
def test_many_mode_plant_sample_is_covered_by_its_std(preset, stress_pa):
    # The plant's samples (78-108 modes: tiny ones under the main peak, a broad background)
    # at the demo's noise (~1e-4 of max |M|): the bias from the structure the model absorbs
    # must be inside the reported std (model-order spread), and omega* the main mode.
    model = SampleModel.preset(preset)
    f_hz = np.arange(100.0, 14991.0, 10.0)
    truth, omega_star = model.effective_mass(f_hz, stress_pa), model.omega_star(stress_pa)
    std = np.full(f_hz.size, 4e-5)
    rng = np.random.default_rng(11)
    pulls = []
    for _ in range(3):
        noise = (rng.standard_normal(f_hz.size) + 1j * rng.standard_normal(f_hz.size)) * std / np.sqrt(2.0)
        spectrum = Spectrum(f_hz, truth + noise, mass_std=std, stress_pa=stress_pa,
                            static_mass_kg=model.static_mass_kg)
        fit = fit_poles(spectrum)
        err = fit.omega_star - omega_star
        assert abs(err) < abs(omega_star.imag) / 4.0, "omega* is not the main mode"
        pulls.append([err.real / fit.omega_star_std.real, err.imag / fit.omega_star_std.imag])
    pulls = np.array(pulls)
    assert np.all(np.abs(pulls) < 3.0), f"error/std {np.round(pulls, 2).tolist()}"


def test_secondary_modes_and_residues_of_many_mode_packings_are_covered():
    # The unresolved modes bias every pole and residue, not only omega*: the model-order term
    # must cover them too (docs/bench/notes.md).
    f_hz = np.arange(100.0, 14991.0, 10.0)
    pulls = []
    for preset, stress in (("tungsten", 1e6), ("glass", 3e5)):
        model = SampleModel.preset(preset)
        poles, residues = model.poles_residues(stress)
        std = np.full(f_hz.size, 4e-5)
        rng = np.random.default_rng(7)
        noise = (rng.standard_normal(f_hz.size) + 1j * rng.standard_normal(f_hz.size)) * std / np.sqrt(2.0)
        fit = fit_poles(Spectrum(f_hz, model.effective_mass(f_hz, stress) + noise, mass_std=std,
                                 stress_pa=stress, static_mass_kg=model.static_mass_kg))
        for p, a in zip(poles[:6], residues[:6]):
            k = np.argmin(np.abs(fit.poles - p))
            if p.real < 2 * np.pi * f_hz[-1] and abs(fit.poles[k] - p) < abs(p.imag) / 2:
                ep, ea = fit.poles[k] - p, fit.residues[k] - a
                pulls.append([ep.real / fit.pole_std[k].real, ep.imag / fit.pole_std[k].imag,
                              ea.real / fit.residue_std[k].real, ea.imag / fit.residue_std[k].imag])
    pulls = np.array(pulls)
    assert len(pulls) >= 8
    assert np.all(np.sqrt(np.mean(pulls**2, axis=0)) < 2.5), np.round(np.sqrt(np.mean(pulls**2, axis=0)), 2)


def test_remainder_under_the_peak_at_low_noise_is_not_identifiable():
    # Why the 0.5 CRB bias target cannot hold with this remainder at 1e-3 noise (docs/bench):
    # fitted with exactly the true resolvable modes, the residual is at the noise, yet
    # omega* is several bounds off; freeing even the nearest remainder mode multiplies the
    # bound by ten.
    case = tungsten_case(1e-3, seed=5, remainder=50)
    prepared = prepare(case.spectrum)
    bound = cramer_rao(prepared, case.poles, case.residues).pole_std[case.star_index]
    oracle = refine(prepared, case.poles)
    assert oracle.chi2 / oracle.dof < 1.1
    err = oracle.poles[np.argmin(np.abs(oracle.poles - case.omega_star))] - case.omega_star
    assert abs(err.real) > 3 * bound.real or abs(err.imag) > 3 * bound.imag
    nearest = np.argmin(np.abs(case.hidden_poles - case.omega_star))
    wider = cramer_rao(prepared, np.append(case.poles, case.hidden_poles[nearest]),
                       np.append(case.residues, case.hidden_residues[nearest])).pole_std[case.star_index]
    assert wider.real > 5 * bound.real and wider.imag > 5 * bound.imag


def test_main_mode_split_by_misfit_is_still_vouched_for():
    # A packing whose residual stays 1.6x above the noise: the main residue is vouched for
    # against the noise, not against the Birge-scaled std, which would take a mode 8e4 times
    # above the noise below min_z std (docs/bench/notes.md).
    model = SampleModel.preset("steel", seed=2)
    f_hz = np.arange(100.0, 14991.0, 10.0)
    std = np.full(f_hz.size, 4e-5)
    rng = np.random.default_rng(2000 + 6390000 % 997)
    noise = (rng.normal(size=f_hz.size) + 1j * rng.normal(size=f_hz.size)) * std / np.sqrt(2.0)
    spectrum = Spectrum(f_hz, model.effective_mass(f_hz, 6.39e6) + noise, mass_std=std,
                        stress_pa=6.39e6, static_mass_kg=model.static_mass_kg)
    fit = fit_poles(spectrum)
    err = fit.omega_star - model.omega_star(6.39e6)
    assert abs(err.real) < 3.0 * fit.omega_star_std.real and abs(err.imag) < 3.0 * fit.omega_star_std.imag


def test_broad_pole_under_the_main_peak_does_not_take_over_omega_star():
    # On this glass packing the order search finds a Q 1.6 pole 2.5 kHz below the main mode,
    # with a larger residue (background it absorbs): it must not become omega*.
    model, stress = SampleModel.preset("glass", seed=3), 2369497.68825487
    f_hz = np.arange(100.0, 14991.0, 10.0)
    std = np.full(f_hz.size, 4e-5)
    rng = np.random.default_rng(300 + int(stress) % 97)
    noise = (rng.normal(size=f_hz.size) + 1j * rng.normal(size=f_hz.size)) * std / np.sqrt(2.0)
    spectrum = Spectrum(f_hz, model.effective_mass(f_hz, stress) + noise, mass_std=std,
                        stress_pa=stress, static_mass_kg=model.static_mass_kg)
    truth = model.omega_star(stress)
    assert abs(fit_poles(spectrum).omega_star - truth) < abs(truth.imag) / 4.0
