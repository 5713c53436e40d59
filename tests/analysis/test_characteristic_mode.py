"""Which fitted pole is omega*, and how sure: broadened clusters and rivals at the main peak."""

import numpy as np
import pytest

from effmass.analysis.model import oscillator_pole, pole_expansion
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.poles import _broadening, _order_spread, _which_pole_spread
from effmass.analysis.prepare import prepare
from effmass.analysis.result import assemble_fit, broadened_poles, characteristic_index
from effmass.analysis.synthetic import noisy_spectrum, standard_grid_hz

W = 2 * np.pi * np.linspace(100.0, 15000.0, 1490)


def _on_parabola(mass_kg, f0_hz, q_at_5khz=8.0, scale=1.0):
    """A mode on one damping parabola (Q proportional to 1/f0), ``scale`` times as broad."""
    return oscillator_pole(mass_kg, f0_hz, q_at_5khz * 5000.0 / f0_hz / scale)


def _pick(modes, pole_std=None):
    poles = np.array([p for p, _ in modes])
    residues = np.array([a for _, a in modes])
    m2 = pole_expansion(W, poles, residues).imag
    return characteristic_index(poles, residues, W, m2, pole_std)


def test_a_pole_broader_than_the_damping_parabola_is_passed_over_for_omega_star():
    # A merged cluster (1.6 times the parabola's width, the largest residue) next to a mode on
    # the parabola holding about half of it, and modes elsewhere on the parabola.
    modes = [_on_parabola(0.03, 5500.0), _on_parabola(0.06, 5900.0, scale=1.6),
             _on_parabola(0.01, 9000.0), _on_parabola(0.01, 12000.0)]
    small_std = np.full(4, 1.0 + 1.0j)
    assert broadened_poles(np.array([p for p, _ in modes]), small_std).tolist() == [False, True, False, False]
    assert _pick(modes, small_std) == 0
    # Exact modes (no std) and poorly determined widths: the paper's rule as it stands.
    assert _pick(modes) == 1
    assert _pick(modes, np.full(4, 1e4 + 1e4j)) == 1


def test_a_main_mode_broadened_by_tiny_hidden_modes_stays_omega_star():
    modes = [_on_parabola(0.06, 5800.0, scale=1.5), _on_parabola(0.002, 5600.0), _on_parabola(0.003, 6100.0),
             _on_parabola(0.01, 11000.0)]
    assert _pick(modes, np.full(4, 1.0 + 1.0j)) == 0


def _fit(modes, noise_rel=1e-4):
    spectrum, _ = noisy_spectrum(standard_grid_hz(), [p for p, _ in modes], [a for _, a in modes], noise_rel, seed=3)
    return fit_poles(spectrum)


def test_a_rival_of_omega_star_at_the_main_peak_enters_its_std():
    # Two resolved modes at the main peak whose residues differ by 15 %: which one is omega*
    # the rule decides, not the data; the std spans both, in Re and Im.
    modes = [_on_parabola(0.05, 5600.0), _on_parabola(0.043, 6200.0), _on_parabola(0.01, 10000.0)]
    fit = _fit(modes)
    others = fit.poles[np.arange(fit.poles.size) != fit.star_index]
    rival = others[np.argmin(np.abs(others - fit.omega_star))]
    assert abs(rival.real - fit.omega_star.real) > 2 * np.pi * 400
    assert min(fit.omega_star_std.real, fit.omega_star_std.imag) >= abs(rival - fit.omega_star)
    assert any("may hold the largest mode" in note for note in fit.notes)


def test_a_clearly_weaker_neighbour_is_no_rival():
    # The close pair of the analysis benchmark (residue ratio 0.53): the statistical std stands.
    modes = [oscillator_pole(0.06, 5780.0, 7.9), oscillator_pole(0.03, 6100.0, 7.9)]
    fit = _fit(modes, 1e-3)
    assert not any("may hold the largest mode" in note for note in fit.notes)
    assert abs(fit.omega_star - modes[0][0]) < 5 * abs(fit.omega_star_std)


def test_a_broadened_pole_passed_over_for_omega_star_is_its_rival():
    # The cluster may hold the dominant mode (a packing's did, 1.1 kHz from the mode taken).
    modes = [_on_parabola(0.03, 5500.0), _on_parabola(0.06, 5900.0, scale=1.6),
             _on_parabola(0.01, 9000.0), _on_parabola(0.01, 12000.0)]
    poles, residues = np.array([p for p, _ in modes]), np.array([a for _, a in modes])
    spectrum, _ = noisy_spectrum(standard_grid_hz(), poles, residues, 1e-4, seed=3)
    fit = assemble_fit(prepare(spectrum), poles, residues, method="test", covariance=np.eye(16))
    assert fit.omega_star == poles[0]
    # Its residue is twice omega*'s: omega* may be either of the two.
    variance, n_candidates = _which_pole_spread(fit, residues_agree=True, clusters=False)
    assert n_candidates == 1
    assert variance == pytest.approx(abs(poles[1] - poles[0]) ** 2, rel=1e-12)
    # As clusters of comparable modes: the mean over the two.
    variance, n_candidates = _which_pole_spread(fit, residues_agree=True, clusters=True)
    assert n_candidates == 1
    assert variance == pytest.approx(abs(poles[1] - poles[0]) ** 2 / 2, rel=1e-12)


def test_a_weak_candidate_weighs_in_proportion_for_clusters_whose_residues_depend_on_the_model():
    modes = [_on_parabola(0.06, 5600.0), _on_parabola(0.006, 6000.0), _on_parabola(0.01, 12000.0)]
    poles, residues = np.array([p for p, _ in modes]), np.array([a for _, a in modes])
    spectrum, _ = noisy_spectrum(standard_grid_hz(), poles, residues, 1e-4, seed=3)
    fit = assemble_fit(prepare(spectrum), poles, residues, method="test", covariance=np.eye(12))
    share = abs(residues[1]) / abs(residues[0])
    assert fit.omega_star == poles[0] and 0.02 < share < 0.3
    # A tenth of omega*'s residue is no rival, nor where the models agree on the residues;
    # for clusters whose residues depend on the model the neighbour may hold the largest
    # mode, weighted by its share over 0.3.
    assert _which_pole_spread(fit, residues_agree=False, clusters=False) == (0.0, 0)
    assert _which_pole_spread(fit, residues_agree=True, clusters=True) == (0.0, 0)
    weight = share / 0.3
    moment, n_candidates = _which_pole_spread(fit, residues_agree=False, clusters=True)
    assert n_candidates == 1
    assert moment == pytest.approx(weight * abs(poles[1] - poles[0]) ** 2 / (1 + weight), rel=1e-9)


def _assembled(modes, std_hz=1.0):
    poles, residues = np.array([p for p, _ in modes]), np.array([a for _, a in modes])
    spectrum, _ = noisy_spectrum(standard_grid_hz(), poles, residues, 1e-4, seed=3)
    cov = np.eye(4 * poles.size) * (2 * np.pi * std_hz) ** 2
    return assemble_fit(prepare(spectrum), poles, residues, method="test", covariance=cov)


def test_a_pole_broader_than_the_damping_parabola_by_its_merged_modes_widens_its_std_if_asked():
    # Modes on one parabola and one 1.3 times as broad, as a cluster of merged modes fits.
    modes = [_on_parabola(0.06, 5800.0, scale=1.3), _on_parabola(0.02, 4000.0), _on_parabola(0.02, 9000.0),
             _on_parabola(0.01, 12000.0)]
    fit = _assembled(modes)
    excess = _broadening(fit)
    k = fit.star_index
    width = abs(fit.poles[k].imag)
    # The envelope is the parabola up to the 2 std the narrowest pole may hide.
    assert excess[k] == pytest.approx(0.3 / 1.3 * width, abs=2 * 2 * np.pi * 1.0 * 1.3)
    assert np.all(excess[np.arange(excess.size) != k] == 0.0)
    plain, asked = _order_spread(fit, []), _order_spread(fit, [], proportional_damping=True)
    assert plain.omega_star_std == fit.omega_star_std
    assert asked.omega_star_std.real == pytest.approx(np.hypot(fit.omega_star_std.real, excess[k]), rel=1e-12)
    assert asked.omega_star_std.imag == pytest.approx(np.hypot(fit.omega_star_std.imag, excess[k]), rel=1e-12)
    assert any("broader than the damping parabola" in note for note in asked.notes)


def test_modes_on_one_parabola_keep_their_std_with_proportional_damping():
    modes = [_on_parabola(0.06, 5800.0), _on_parabola(0.02, 4000.0), _on_parabola(0.02, 9000.0)]
    fit = _assembled(modes)
    asked = _order_spread(fit, [], proportional_damping=True)
    assert np.allclose(asked.pole_std, fit.pole_std, rtol=1e-12)
