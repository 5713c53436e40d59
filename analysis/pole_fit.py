"""Pole extraction by name: the one entry point that picks the method for a spectrum.

``fit_poles`` validates and reflects the spectrum once (``analysis.prepare``) and hands it to
the robust default (``analysis.poles``) or to the paper's route (``analysis.reference``).
"""

from __future__ import annotations

from effmass.analysis.blas import single_threaded_blas
from effmass.analysis.errors import AnalysisError
from effmass.analysis.poles import DEFAULTS, fit_default
from effmass.analysis.prepare import prepare
from effmass.analysis.reference import fit_reference


def fit_poles(spectrum, method="default", **options):
    """Extract the poles and residues of a spectrum (paper Eq. pd).

    Parameters
    ----------
    spectrum : analysis.spectrum.Spectrum
        The measured effective mass.
    method : {"default", "reference"}
        ``"default"``: AAA start, spurious-pole removal, weighted least-squares refinement.
        ``"reference"``: the paper's Bulirsch-Stoer + Muller route (``analysis.reference``).
    **options
        For "default", any of ``DEFAULTS``; for "reference", passed to ``fit_reference``.

    Returns
    -------
    analysis.result.PoleFit

    Raises
    ------
    InvalidSpectrumError
        The data cannot be analysed.
    FitError
        No resonance, or no fit the method can vouch for.
    AnalysisError
        Unknown method or option.
    """
    prepared = prepare(spectrum)
    if method == "reference":
        return fit_reference(prepared, **options)
    if method != "default":
        raise AnalysisError(f"unknown pole-extraction method {method!r}; use 'default' or 'reference'")
    unknown = set(options) - set(DEFAULTS)
    if unknown:
        raise AnalysisError(f"unknown option(s) {sorted(unknown)} for method 'default'; known: {sorted(DEFAULTS)}")
    with single_threaded_blas():
        return fit_default(prepared, **{**DEFAULTS, **options})
