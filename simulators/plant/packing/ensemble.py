"""One case of a packing ensemble: a noisy M(f) of a packing, its pole fit, the errors in std.

``coverage_case`` is the unit of work the ensemble benchmark (bench/packing_coverage.py) sends
to Dask workers: pure inputs (packing size, material, seed, stress, noise level, noise seed,
cache folder), a plain dict out, so it pickles by name and runs on any worker.
"""

from __future__ import annotations

import numpy as np

from effmass.analysis.errors import AnalysisError
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.synthetic import noisy_spectrum, standard_grid_hz
from effmass.simulators.plant.packing.cache import PackingCache
from effmass.simulators.plant.packing.geometry import PackingSpec
from effmass.simulators.plant.packing.sample import PackingSample

SECONDARY_SHARE = 0.1     # fitted poles with |A| above this share of |A*| are scored as secondary


def _scored(found, std, true) -> dict:
    return {"re_error": float(found.real - true.real), "im_error": float(found.imag - true.imag),
            "re_std": float(std.real), "im_std": float(std.imag)}


def coverage_case(n_grains: int, material: str, seed: int, stress_pa: float, noise_rel: float,
                  noise_seed: int, cache_folder: str | None = None) -> dict:
    """Fit one noisy spectrum of a packing and score omega* and the secondary poles against truth.

    Parameters
    ----------
    n_grains, material, seed : int, str, int
        The packing (``PackingSpec``).
    stress_pa : float
        Cap stress, Pa.
    noise_rel : float
        Complex noise std relative to ``max |M|`` (``analysis.synthetic.noisy_spectrum``).
    noise_seed : int
        Seed of the noise.
    cache_folder : str, optional
        Packing cache folder (default: ``cache.default_folder()``).

    Returns
    -------
    dict
        The case's parameters, ``"star"`` (errors and stated std of Re and Im of omega*,
        rad/s), ``"secondary"`` (the same per fitted secondary pole against the nearest exact
        mode), or ``"error"`` (the analysis' message when the fit failed).
    """
    sample = PackingSample(PackingSpec(n_grains, material, seed=seed), cache=PackingCache(cache_folder))
    poles, residues = sample.poles_residues(stress_pa)
    spectrum, _ = noisy_spectrum(standard_grid_hz(), poles, residues, noise_rel, seed=noise_seed,
                                 source=f"packing {material} N={n_grains} seed {seed}")
    case = {"n_grains": n_grains, "material": material, "seed": seed, "stress_pa": stress_pa,
            "noise_rel": noise_rel, "noise_seed": noise_seed}
    try:
        fit = fit_poles(spectrum)
    except AnalysisError as exc:
        return {**case, "error": str(exc)}
    exact, _ = sample.exact_poles_residues(stress_pa)
    true_star = sample.omega_star(stress_pa)
    case["star"] = _scored(fit.omega_star, fit.omega_star_std, true_star)
    # Whether the fit took the same mode for omega* (not a neighbour of similar weight).
    case["star_identified"] = bool(exact[np.argmin(np.abs(exact - fit.omega_star))] == true_star)
    big = np.abs(fit.residues) >= SECONDARY_SHARE * abs(fit.residues[fit.star_index])
    secondary = []
    for k in np.flatnonzero(big):
        if k == fit.star_index or not 0 < fit.poles[k].real < 2 * np.pi * fit.f_hz[-1]:
            continue
        true = exact[np.argmin(np.abs(exact - fit.poles[k]))]
        secondary.append(_scored(fit.poles[k], fit.pole_std[k], true))
    case["secondary"] = secondary
    return case
