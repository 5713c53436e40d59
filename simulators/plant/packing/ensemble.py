"""One case of a packing ensemble: a noisy M(f) of a packing, its pole fit, the errors in std.

``coverage_case`` is the unit of work the ensemble benchmark (bench/packing_coverage.py) sends
to Dask workers: pure inputs (packing size, material, seed, stress, noise level, noise seed,
cache folder), a plain dict out, so it pickles by name and runs on any worker.
"""

from __future__ import annotations

import numpy as np

from effmass.analysis.crb import cramer_rao
from effmass.analysis.errors import AnalysisError, FitError
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.prepare import prepare
from effmass.analysis.synthetic import noisy_spectrum, standard_grid_hz
from effmass.simulators.plant.packing.cache import PackingCache
from effmass.simulators.plant.packing.geometry import PackingSpec
from effmass.simulators.plant.packing.sample import PackingSample

SECONDARY_SHARE = 0.1     # fitted poles with |A| above this share of |A*| are scored as secondary
CRB_SHARE = 0.1           # exact modes with |A| above this share of |A*| are free in the bound


def _scored(found, std, true) -> dict:
    return {"re_error": float(found.real - true.real), "im_error": float(found.imag - true.imag),
            "re_std": float(std.real), "im_std": float(std.imag)}


def _crb_star(prepared, exact, residues, free):
    """``{"re", "im"}``: the bound on the std of omega*'s Re and Im (rad/s) with the exact
    modes ``free`` (a mask; omega* first among them) free and the others known; None where
    the Fisher information is singular (modes closer than the data can separate)."""
    try:
        bound = cramer_rao(prepared, exact[free], residues[free]).pole_std[0]
    except FitError:
        return None
    return {"re": float(bound.real), "im": float(bound.imag)}


def coverage_case(n_grains: int, material: str, seed: int, stress_pa: float, noise_rel: float,
                  noise_seed: int, cache_folder: str | None = None, fit_options: dict | None = None) -> dict:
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
    fit_options : dict, optional
        Options of the analysis' default method (``analysis.poles.DEFAULTS``).

    Returns
    -------
    dict
        The case's parameters, ``"star"`` (errors and stated std of Re and Im of omega*,
        rad/s, against the simulator's omega*: the analysis' rule on the exact modes),
        ``"star_identified"`` (whether the exact mode nearest the fit's omega* is that one),
        ``"crb_star"`` (the Cramer-Rao bound of Re and Im of the exact omega*, rad/s, with
        the exact in-band modes holding ``CRB_SHARE`` of its residue or more free and the
        rest known; None where singular), ``"crb_star_alone"`` (the same with omega* alone
        free: the floor no estimator beats), ``"secondary"`` (errors and std per fitted
        secondary pole against the nearest exact mode), or ``"error"`` (the analysis'
        message when the fit failed).
    """
    sample = PackingSample(PackingSpec(n_grains, material, seed=seed), cache=PackingCache(cache_folder))
    poles, residues = sample.poles_residues(stress_pa)
    spectrum, _ = noisy_spectrum(standard_grid_hz(), poles, residues, noise_rel, seed=noise_seed,
                                 source=f"packing {material} N={n_grains} seed {seed}")
    case = {"n_grains": n_grains, "material": material, "seed": seed, "stress_pa": stress_pa,
            "noise_rel": noise_rel, "noise_seed": noise_seed, "fit_options": dict(fit_options or {})}
    try:
        fit = fit_poles(spectrum, **(fit_options or {}))
    except AnalysisError as exc:
        return {**case, "error": str(exc)}
    exact, exact_residues = sample.exact_poles_residues(stress_pa)
    true_star = sample.omega_star(stress_pa)
    case["star"] = _scored(fit.omega_star, fit.omega_star_std, true_star)
    # Whether the fit took the same mode for omega* (not a neighbour of similar weight).
    case["star_identified"] = bool(exact[np.argmin(np.abs(exact - fit.omega_star))] == true_star)
    order = np.argsort(exact != true_star, kind="stable")     # omega* first
    exact, exact_residues = exact[order], exact_residues[order]
    prepared = prepare(spectrum)
    big = np.abs(exact_residues) >= CRB_SHARE * abs(exact_residues[0])
    case["crb_star"] = _crb_star(prepared, exact, exact_residues, big & (exact.real > 0))
    case["crb_star_alone"] = _crb_star(prepared, exact, exact_residues, np.arange(exact.size) == 0)
    big = np.abs(fit.residues) >= SECONDARY_SHARE * abs(fit.residues[fit.star_index])
    secondary = []
    for k in np.flatnonzero(big):
        if k == fit.star_index or not 0 < fit.poles[k].real < 2 * np.pi * fit.f_hz[-1]:
            continue
        true = exact[np.argmin(np.abs(exact - fit.poles[k]))]
        secondary.append(_scored(fit.poles[k], fit.pole_std[k], true))
    case["secondary"] = secondary
    return case
