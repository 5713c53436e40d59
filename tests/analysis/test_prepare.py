"""Spectrum validation and the reflected layout of prepare() (paper Sec. rf)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.analysis.errors import InvalidSpectrumError
from effmass.analysis.model import oscillator_pole, pole_expansion
from effmass.analysis.prepare import MIN_POINTS, prepare
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.synthetic import standard_grid_hz

POLE, RESIDUE = oscillator_pole(0.05, 5800.0, 8.0)


def _mass(f_hz):
    return pole_expansion(2 * np.pi * np.asarray(f_hz), [POLE], [RESIDUE])


def test_standard_plan_becomes_2981_mirrored_points():
    f = standard_grid_hz()
    prepared = prepare(Spectrum(f, _mass(f), static_mass_kg=0.05))
    assert f.size == 1490
    assert prepared.omega.size == 2981
    assert np.all(np.diff(prepared.omega) > 0)
    np.testing.assert_allclose(prepared.omega[:1490], -prepared.omega[1491:][::-1])
    np.testing.assert_allclose(prepared.mass[:1490], np.conj(prepared.mass[1491:][::-1]))
    assert prepared.omega[1490] == 0.0 and prepared.mass[1490] == 0.05
    assert prepared.notes == ()
    assert not prepared.noise_known


def test_without_static_mass_zero_is_not_added_and_said_so():
    f = standard_grid_hz()[:100]
    prepared = prepare(Spectrum(f, _mass(f)))
    assert prepared.omega.size == 200 and 0.0 not in prepared.omega
    assert any("M0" in note for note in prepared.notes)


def test_nan_points_are_dropped_with_a_note():
    f = standard_grid_hz()[:200]
    mass = _mass(f)
    mass[[3, 50, 51]] = np.nan
    std = np.full(f.size, 1e-3)
    std[7] = np.nan
    prepared = prepare(Spectrum(f, mass, mass_std=std, static_mass_kg=0.05))
    assert prepared.f_hz.size == 196
    assert not np.isin(f[[3, 7, 50, 51]], prepared.f_hz).any()
    assert any("dropped 4 of 200" in note for note in prepared.notes)
    assert prepared.noise_known and np.all(prepared.sigma_pos == 1e-3)


@pytest.mark.parametrize("n_valid", [0, MIN_POINTS - 1])
def test_too_few_valid_points_raise(n_valid):
    f = standard_grid_hz()[:50]
    mass = np.full(f.size, np.nan, dtype=complex)
    mass[:n_valid] = 1.0
    with pytest.raises(InvalidSpectrumError, match="finite mass"):
        prepare(Spectrum(f, mass, source="run 7"))


def test_unsorted_grid_is_sorted_and_duplicates_rejected():
    f = np.array([300.0, 100.0, 200.0] + list(np.arange(400.0, 1500.0, 100.0)))
    prepared = prepare(Spectrum(f, _mass(f)))
    assert np.all(np.diff(prepared.f_hz) > 0)
    np.testing.assert_allclose(prepared.mass_pos, _mass(prepared.f_hz))
    assert any("sorted" in note for note in prepared.notes)
    dup = np.append(f, 200.0)
    with pytest.raises(InvalidSpectrumError, match="200 Hz appears more than once"):
        prepare(Spectrum(dup, _mass(dup)))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"f_hz": np.ones((3, 4)), "mass": np.ones((3, 4))}, "must be 1-D"),
        ({"f_hz": [1.0, 2.0], "mass": [1.0]}, "mass has 1 values but f_hz has 2"),
        ({"f_hz": [1.0, np.nan], "mass": [1.0, 2.0]}, "non-finite frequencies"),
        ({"f_hz": [0.0, 2.0], "mass": [1.0, 2.0]}, "must be > 0"),
        ({"f_hz": [1.0, 2.0], "mass": ["a", "b"]}, "cannot be read"),
        ({"f_hz": [1.0, 2.0], "mass": [1.0, 2.0], "mass_std": [1.0, -1.0]}, "mass_std must be > 0"),
        ({"f_hz": [1.0, 2.0], "mass": [1.0, 2.0], "static_mass_kg": -0.1}, "static_mass_kg"),
        ({"f_hz": [1.0, 2.0], "mass": [1.0, 2.0], "stress_pa": np.inf}, "stress_pa"),
        ({"f_hz": [1.0, 2.0], "mass": [1.0, 2.0], "stress_pa": "high"}, "not a number"),
    ],
)
def test_bad_spectra_raise_naming_the_problem(kwargs, message):
    with pytest.raises(InvalidSpectrumError, match=message):
        Spectrum(**kwargs)


def test_prepare_refuses_other_types():
    with pytest.raises(InvalidSpectrumError, match="needs an analysis.spectrum.Spectrum"):
        prepare({"f_hz": [1.0]})


def test_spectrum_and_prepared_arrays_are_read_only():
    f = standard_grid_hz()[:20]
    source = np.array(_mass(f))
    spectrum = Spectrum(f, source, mass_std=1e-3)
    source[0] = 99.0  # the spectrum holds its own copy
    assert spectrum.mass[0] != 99.0
    assert spectrum.mass_std.shape == f.shape
    with pytest.raises(ValueError):
        spectrum.mass[0] = 0.0
    with pytest.raises(ValueError):
        prepare(spectrum).omega[0] = 0.0


@settings(deadline=None, max_examples=40)
@given(
    perm_seed=st.integers(0, 2**31 - 1),
    n=st.integers(MIN_POINTS, 60),
    nan_fraction=st.floats(0.0, 0.5),
    with_m0=st.booleans(),
)
def test_prepare_layout_property(perm_seed, n, nan_fraction, with_m0):
    rng = np.random.default_rng(perm_seed)
    f = np.sort(rng.uniform(50.0, 15000.0, n))
    f = f[np.concatenate([[True], np.diff(f) > 1e-6])]
    mass = _mass(f)
    drop = rng.random(f.size) < nan_fraction
    mass[drop] = np.nan
    order = rng.permutation(f.size)
    spectrum = Spectrum(f[order], mass[order], static_mass_kg=0.05 if with_m0 else None)
    if np.count_nonzero(~drop) < MIN_POINTS:
        with pytest.raises(InvalidSpectrumError):
            prepare(spectrum)
        return
    prepared = prepare(spectrum)
    np.testing.assert_array_equal(prepared.f_hz, f[~drop])
    np.testing.assert_array_equal(spectrum.f_hz[prepared.keep], prepared.f_hz)
    n_pos = prepared.f_hz.size
    assert prepared.omega.size == 2 * n_pos + with_m0
    assert np.all(np.diff(prepared.omega) > 0)
    np.testing.assert_allclose(prepared.mass[:n_pos], np.conj(prepared.mass[-n_pos:][::-1]))
    np.testing.assert_allclose(prepared.omega_pos, 2 * np.pi * prepared.f_hz)
