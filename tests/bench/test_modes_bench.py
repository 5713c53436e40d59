"""The modes bench's noise part of the std of |omega*| (bench/modes_bench.py): checked against
the scatter of fits over noise draws, and its reading in the report, on hand-made cases."""

import dataclasses

import numpy as np
import pytest

from bench.modes_bench import model_of, noise_rel_std, noise_rel_std_at, report, stored_model
from effmass.analysis.model import oscillator_pole
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.synthetic import noisy_spectrum

POLE, RESIDUE = oscillator_pole(0.08, 5000.0, 20.0)
F_HZ = np.arange(3000.0, 7000.0, 20.0)


def test_the_noise_part_is_the_scatter_of_omega_star_over_noise_draws():
    draws = [noisy_spectrum(F_HZ, [POLE], [RESIDUE], 1e-3, seed=seed)[0] for seed in range(200)]
    fits = [fit_poles(s) for s in draws]
    predicted = np.array([noise_rel_std(fit, s) for fit, s in zip(fits, draws)])
    scatter = np.std([fit.abs_omega_star for fit in fits], ddof=1) / abs(POLE)
    # 200 draws know the scatter to 5 % (one std); the prediction barely moves between fits.
    assert np.median(predicted) == pytest.approx(scatter, rel=0.15)
    assert np.ptp(predicted) < 0.01 * np.median(predicted)
    # One clean mode: no model-order term, the stated std is the noise part alone.
    stated = fits[0].abs_omega_star_std / fits[0].abs_omega_star
    assert predicted[0] == pytest.approx(stated, rel=0.01)


def test_the_noise_part_halves_with_the_noise():
    spectrum, _ = noisy_spectrum(F_HZ, [POLE], [RESIDUE], 1e-3, seed=1)
    fit = fit_poles(spectrum)
    quieter = dataclasses.replace(spectrum, mass_std=spectrum.mass_std / 2)
    assert noise_rel_std(fit, quieter) == pytest.approx(noise_rel_std(fit, spectrum) / 2, rel=1e-9)
    assert np.isnan(noise_rel_std(fit, dataclasses.replace(spectrum, mass_std=None)))


def test_a_stored_model_gives_the_noise_part_back_and_the_vague_prior_barely_moves_it():
    spectrum, _ = noisy_spectrum(F_HZ, [POLE], [RESIDUE], 1e-3, seed=2)
    fit = fit_poles(spectrum)
    model = model_of(stored_model(fit))
    assert noise_rel_std_at(model, spectrum) == pytest.approx(noise_rel_std(fit, spectrum), rel=1e-12)
    # The pole is pinned by the points to 1e-5: a prior of its own size adds nothing visible.
    assert noise_rel_std_at(model, spectrum, 1.0) == pytest.approx(noise_rel_std(fit, spectrum), rel=1e-3)
    # Another run's points at the same model: a quarter of them, about twice the std.
    sparse = dataclasses.replace(spectrum, f_hz=spectrum.f_hz[::4], mass=spectrum.mass[::4],
                                 mass_std=spectrum.mass_std[::4])
    assert noise_rel_std_at(model, sparse) == pytest.approx(2 * noise_rel_std(fit, spectrum), rel=0.1)


def _row(mode, seed, sweep_s, rel_std, noise, at_standard):
    row = {"plant": "p", "seed": seed, "mode": mode, "sweep_s": sweep_s, "wall_s": 1.0,
           "points": 10, "rel_std": rel_std, "noise_rel_std": noise,
           "noise_rel_std_ref": at_standard, "f_star_hz": 5000.0, "error_hz": 0.0, "z": 0.0}
    if mode == "multisine":
        row.update(drive_vpp=2.0, crest_factor=2.0, median_line_z=0.83, star_band="1-2",
                   flagged_bands=[], distortion_to_noise=[1.0])
    return row


def test_the_report_counts_the_runs_that_reach_the_standards_noise_std_in_time():
    rows = [_row("standard", 0, 30.0, 1e-3, 2e-4, 2e-4), _row("standard", 1, 30.0, 1e-4, 2e-4, 1e-4),
            # adaptive: both stds in time, then the noise std only; at the standard's model
            # neither; multisine: the noise std only (and at the standard's model), in time;
            # then both, too late
            _row("adaptive", 0, 9.0, 5e-4, 1e-4, 3e-4), _row("adaptive", 1, 9.0, 5e-4, 1e-4, 3e-4),
            _row("multisine", 0, 2.0, 2e-3, 1e-4, 1e-4), _row("multisine", 1, 3.3, 1e-5, 1e-4, 1e-4)]
    text = report(rows, "cmd", "now")
    coverage = "| 2 | 100% | 100% | 100% |"
    assert (f"| p | adaptive {coverage} 0.300, 0.300 | 2.75, 5.00 | 1 of 2 | 0.50, 0.50 | 2 of 2 | "
            "2.25, 3.00 | 0 of 2 |") in text
    assert (f"| p | multisine {coverage} 0.088, 0.110 | 1.05, 2.00 | 1 of 2 | 0.50, 0.50 | 2 of 2 | "
            "0.75, 1.00 | 2 of 2 |") in text
    assert ("- adaptive runs within 0.333 of the standard's time that reach the standard's noise "
            "std, over all plants: 2 of 2 (100%); that reach its stated std: 1 of 2 (50%); that "
            "reach its noise std at the standard's model: 0 of 2 (0%)") in text
    assert ("- multisine runs within 0.1 of the standard's time that reach the standard's noise "
            "std, over all plants: 1 of 2 (50%); that reach its stated std: 0 of 2 (0%); that "
            "reach its noise std at the standard's model: 1 of 2 (50%)") in text
