"""The adaptive design: its Fisher information is the Cramer-Rao bound's, its greedy updates
are exact, it spends its time at the pole, and its prediction matches the fits it plans."""

import numpy as np
import pytest

from effmass.analysis.crb import cramer_rao
from effmass.analysis.design import (
    PoleModel,
    design_stage,
    greedy_points,
    information_rows,
    noise_at,
    noise_density,
    predicted_covariance,
    relative_std,
)
from effmass.analysis.errors import AnalysisError
from effmass.analysis.model import oscillator_pole, static_mass
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.prepare import prepare
from effmass.analysis.synthetic import noisy_spectrum

P1, A1 = oscillator_pole(0.08, 5000.0, 8.0)
P2, A2 = oscillator_pole(0.02, 9000.0, 5.0)
POLES, RESIDUES = np.array([P1, P2]), np.array([A1, A2])
MODEL = PoleModel(POLES, RESIDUES, np.array([1.0, 0.05]), 0)
GRID = np.arange(100.0, 15000.0, 10.0)


def test_the_predicted_covariance_is_the_cramer_rao_bound():
    f = GRID[::7]
    spectrum, sigma = noisy_spectrum(f, POLES, RESIDUES, 1e-3)
    bound = cramer_rao(prepare(spectrum), POLES, RESIDUES)
    cov = predicted_covariance(MODEL, 2 * np.pi * f, np.full(f.size, sigma), sigma)
    np.testing.assert_allclose(cov, bound.covariance, rtol=1e-6, atol=0)


def test_the_greedy_updates_equal_the_covariance_recomputed_from_all_points():
    f0 = GRID[::40]
    sigma0 = np.full(f0.size, 1e-4)
    cov0 = predicted_covariance(MODEL, 2 * np.pi * f0, sigma0)
    cand = GRID[5::40]
    sigma = np.full(cand.size, 2e-4)
    rows = information_rows(MODEL, 2 * np.pi * cand, sigma)
    chosen, cov, spent = greedy_points(MODEL, cov0, rows, 1.0 / cand, budget_s=0.01)
    assert 0 < chosen.size < cand.size and spent <= 0.01
    again = predicted_covariance(MODEL, 2 * np.pi * np.concatenate([f0, cand[chosen]]),
                                 np.concatenate([sigma0, sigma[chosen]]))
    np.testing.assert_allclose(cov, again, rtol=1e-8, atol=1e-12 * np.abs(again).max())


def test_the_design_measures_at_the_modes_and_stops_at_the_target():
    f0 = GRID[::60]
    sigma0 = np.full(f0.size, 3e-4)
    record = 10.0 / f0
    cand = GRID[~np.isin(GRID, f0)]
    cost = lambda f, m: (10.0 + m) / f + 1e-3  # noqa: E731
    before = relative_std(MODEL, predicted_covariance(MODEL, 2 * np.pi * f0, sigma0),
                          0)
    target = before / 3
    design = design_stage(MODEL, f0, sigma0, record, cand, cost, cycle_options=(10.0, 40.0),
                          budget_s=10.0, target_rel_std=target)
    assert design.rel_std_before == pytest.approx(before)
    assert design.rel_std_after <= target < design.rel_std_before
    width_hz = abs(POLES.imag) / (2 * np.pi)
    distance = np.abs(design.f_hz[:, None] - POLES.real / (2 * np.pi))
    assert np.all(np.any(distance < 4 * width_hz, axis=1))  # on the modes, none on the flat
    width_hz = width_hz[0]
    # The same gain from the standard grid's points near the pole costs more time.
    assert design.cost_s < np.sum(cost(cand[np.abs(cand - 5000) < 4 * width_hz], 10.0))


def test_the_noise_density_follows_the_record_length():
    f = np.array([100.0, 200.0, 400.0])
    nu_f, nu = noise_density(f, np.array([1.0, 2.0, 4.0]), np.array([4.0, 1.0, 0.25]))
    np.testing.assert_allclose(nu, 4.0)
    assert noise_at([150.0, 1000.0], nu_f, nu) == pytest.approx([4.0, 4.0])


def test_points_that_do_not_determine_the_model_are_refused():
    with pytest.raises(AnalysisError, match="do not determine"):
        predicted_covariance(MODEL, 2 * np.pi * GRID[:2], np.ones(2))


def test_the_prediction_matches_the_scatter_of_the_fits_it_plans():
    """Repeated noisy spectra on a designed grid: the std of the fitted |omega*| is the
    predicted (Cramer-Rao) one, and the fits' own std agree with it."""
    one = PoleModel(np.array([P1]), np.array([A1]), np.array([1.0]), 0)
    f0 = GRID[::50]
    spectrum, sigma = noisy_spectrum(f0, [P1], [A1], 3e-3)
    cand = GRID[~np.isin(GRID, f0)]
    design = design_stage(one, f0, np.full(f0.size, sigma), 10.0 / f0, cand,
                          lambda f, m: (10.0 + m) / f, cycle_options=(10.0,), budget_s=0.05,
                          target_rel_std=0.0, static_mass_sigma=sigma)
    f = np.sort(np.concatenate([f0, design.f_hz]))
    stds, values = [], []
    for seed in range(24):
        s, sig = noisy_spectrum(f, [P1], [A1], 3e-3, seed=seed)
        fit = fit_poles(s)
        values.append(fit.abs_omega_star)
        stds.append(fit.abs_omega_star_std)
    predicted = relative_std(one, predicted_covariance(one, 2 * np.pi * f, np.full(f.size, sig),
                                                       sig), 0) * abs(P1)
    assert static_mass([P1], [A1]) > 0
    assert np.std(values, ddof=1) == pytest.approx(predicted, rel=0.4)
    assert np.median(stds) == pytest.approx(predicted, rel=0.2)
