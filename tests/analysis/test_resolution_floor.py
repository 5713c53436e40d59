"""The fit option ``hidden_modes``: a resolution floor on every pole's std, off by default."""

import numpy as np
import pytest

from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.poles import DEFAULTS
from effmass.analysis.resolution_floor import FLOOR_FACTOR
from effmass.analysis.synthetic import tungsten_case


@pytest.fixture(scope="module")
def fits():
    # The preset's main mode and secondaries with a few tiny remainder modes: several fitted
    # poles, each with its own width, residue and model-order term.
    case = tungsten_case(1e-3, seed=3, remainder=3)
    return case, fit_poles(case.spectrum), fit_poles(case.spectrum, hidden_modes=True)


def test_the_option_is_off_by_default():
    assert DEFAULTS["hidden_modes"] is False


def test_the_added_variance_is_the_floor_of_each_pole(fits):
    _, plain, floored = fits
    assert plain.poles.size >= 2
    gamma = -plain.poles.imag
    # floor_k^2 = (c gamma_k)^2 sigma gamma_k / |A_k|, computed here from the fit's own numbers.
    expected = (FLOOR_FACTOR * gamma) ** 2 * plain.noise_sigma * gamma / np.abs(plain.residues)
    added = np.diag(floored.covariance) - np.diag(plain.covariance)
    i = 4 * np.arange(plain.poles.size)
    np.testing.assert_allclose(added[i], expected, rtol=1e-9)
    np.testing.assert_allclose(added[i + 1], expected, rtol=1e-9)
    # Residues' variances and every covariance between parameters are the fit's own.
    rest = np.ones(added.size, dtype=bool)
    rest[i] = rest[i + 1] = False
    assert np.all(added[rest] == 0.0)
    off = ~np.eye(added.size, dtype=bool)
    assert np.array_equal(floored.covariance[off], plain.covariance[off])
    np.testing.assert_allclose(floored.pole_std.real ** 2, plain.pole_std.real ** 2 + expected, rtol=1e-9)
    np.testing.assert_allclose(floored.pole_std.imag ** 2, plain.pole_std.imag ** 2 + expected, rtol=1e-9)
    assert floored.omega_star_std == floored.pole_std[floored.star_index]


def test_poles_and_residues_are_unchanged_only_their_std_grows(fits):
    case, plain, floored = fits
    assert np.array_equal(floored.poles, plain.poles)
    assert np.array_equal(floored.residues, plain.residues)
    assert np.array_equal(floored.residue_std, plain.residue_std)
    assert floored.omega_star == plain.omega_star and floored.star_index == plain.star_index
    assert np.all(floored.pole_std.real >= plain.pole_std.real)
    assert np.all(floored.pole_std.imag >= plain.pole_std.imag)
    assert floored.omega_star_std.real > plain.omega_star_std.real
    assert floored.omega_star_std.imag > plain.omega_star_std.imag
    # The fit without the option states a std that covers the truth (the accuracy tests'
    # cases); the floor only widens it.
    assert abs((plain.omega_star - case.omega_star).real) < 4 * plain.omega_star_std.real


def test_the_fit_says_so_and_stays_immutable(fits):
    _, plain, floored = fits
    assert not any("resolution floor" in note for note in plain.notes)
    (note,) = [n for n in floored.notes if n.startswith("resolution floor for hidden modes: ")]
    floor_hz = np.sqrt(floored.omega_star_std.real ** 2 - plain.omega_star_std.real ** 2) / (2 * np.pi)
    assert f"{floor_hz:.3g} Hz" in note
    assert floored.notes[: len(plain.notes)] == plain.notes
    for arr in (floored.covariance, floored.pole_std):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0
