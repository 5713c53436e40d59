"""Hostile but valid spectra with a known truth: the analysis explains them or says it cannot.

* one damped mode on a constant offset (the mass moving rigidly with the cup): the default
  fit takes the constant into its model (it was biased by 0.4 % at a residual ~190 times the
  noise without it);
* a flat mass whose stated noise is sqrt(2) too small: no resonance is declared (the scatter
  between neighbouring points is checked against the stated noise first);
* a spectrum no pole model explains (a 9.8 g step where two calibrations join): flagged, in
  the table, the JSON and the exit code of ``effmass analyze``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from effmass.analysis.command import analyze
from effmass.analysis.errors import FitError
from effmass.analysis.model import oscillator_pole, pole_expansion
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.poles import scatter_excess
from effmass.analysis.prepare import prepare
from effmass.analysis.report import to_json
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.textio import write_spectrum_text
from effmass.app.cli import main

F_HZ = np.arange(100.0, 15000.0, 10.0)


def _noise(sigma, seed):
    rng = np.random.default_rng(seed)
    return sigma * (rng.normal(size=F_HZ.size) + 1j * rng.normal(size=F_HZ.size)) / np.sqrt(2)


def _mode(f0_hz):
    return oscillator_pole(0.08, f0_hz, 8.0)


@pytest.mark.parametrize("f0_hz", [2000.0, 5000.0, 8000.0, 12000.0])
def test_a_mode_on_a_constant_offset_is_fitted_with_the_constant(f0_hz):
    pole, residue = _mode(f0_hz)
    mass = pole_expansion(2 * np.pi * F_HZ, [pole], [residue]) + 0.02 + _noise(1e-4, 0)
    spectrum = Spectrum(F_HZ, mass, mass_std=np.full(F_HZ.size, 1e-4), stress_pa=1e5,
                        static_mass_kg=0.1)
    fit = fit_poles(spectrum)
    error = fit.omega_star - pole
    assert abs(error.real) < 3 * fit.omega_star_std.real and abs(error.imag) < 3 * fit.omega_star_std.imag
    assert abs(error) < 1e-5 * abs(pole)
    assert any("background constant 0.02 kg" in note for note in fit.notes)
    assert fit.chi2_reduced == pytest.approx(1.0, abs=0.1)
    assert not analyze([spectrum]).runs[0].unexplained


def test_without_an_offset_no_constant_is_added():
    pole, residue = _mode(5000.0)
    mass = pole_expansion(2 * np.pi * F_HZ, [pole], [residue]) + _noise(1e-4, 0)
    fit = fit_poles(Spectrum(F_HZ, mass, mass_std=np.full(F_HZ.size, 1e-4), static_mass_kg=0.08))
    assert not any("constant" in note for note in fit.notes)


@pytest.mark.parametrize("seed", range(6))
def test_a_flat_mass_with_an_optimistic_noise_gives_no_resonance(seed):
    mass = 0.1 + _noise(1e-3, seed)
    spectrum = Spectrum(F_HZ, mass, mass_std=np.full(F_HZ.size, 1e-3 / np.sqrt(2)), stress_pa=1e5,
                        static_mass_kg=0.1)
    assert scatter_excess(prepare(spectrum)) == pytest.approx(np.sqrt(2), rel=0.06)
    with pytest.raises(FitError, match="no resonance"):
        fit_poles(spectrum)


def test_the_scatter_check_leaves_a_right_noise_alone():
    pole, residue = _mode(5000.0)
    mass = pole_expansion(2 * np.pi * F_HZ, [pole], [residue]) + _noise(1e-4, 3)
    prepared = prepare(Spectrum(F_HZ, mass, mass_std=np.full(F_HZ.size, 1e-4)))
    assert scatter_excess(prepared) == pytest.approx(1.0, abs=0.06)


def _stepped():
    """One mode, and 9.8 g more from 7100 Hz on (a resume with another cup mass); a 50 Hz grid
    keeps the many poles the search adds to follow the step cheap."""
    f = F_HZ[::5]
    pole, residue = _mode(5000.0)
    mass = pole_expansion(2 * np.pi * f, [pole], [residue]) + _noise(1e-4, 0)[::5]
    mass[140:] += 0.0098
    return Spectrum(f, mass, mass_std=np.full(f.size, 1e-4), stress_pa=1e5,
                    static_mass_kg=0.08, source="stepped.csv")


def test_a_spectrum_the_model_cannot_explain_is_flagged(tmp_path, capsys):
    result = analyze([_stepped()])
    run = result.runs[0]
    assert run.unexplained and run.residual_ratio > 5
    doc = to_json(result)
    assert doc["runs"][0]["unexplained"] is True
    assert doc["runs"][0]["residual_over_scatter"] > 5

    path = tmp_path / "stepped.csv"
    write_spectrum_text(_stepped(), path)
    code = main(["analyze", str(path), "--json", str(tmp_path / "a.json")])
    out, _ = capsys.readouterr()
    assert code == 1
    assert f"WARNING: {path}: the fit leaves a residual" in out
    assert json.loads((tmp_path / "a.json").read_text())["runs"][0]["unexplained"] is True


def test_a_clean_spectrum_is_not_flagged():
    pole, residue = _mode(5000.0)
    mass = pole_expansion(2 * np.pi * F_HZ, [pole], [residue]) + _noise(1e-4, 1)
    run = analyze([Spectrum(F_HZ, mass, mass_std=np.full(F_HZ.size, 1e-4), stress_pa=1e5,
                            static_mass_kg=0.08)]).runs[0]
    assert not run.unexplained and run.residual_ratio == pytest.approx(1.0, abs=0.15)
