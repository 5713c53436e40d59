"""Campaign analysis: pole fits per run, damping per run, stress scaling across runs.

Used by ``effmass analyze`` (wired in ``app/cli.py``): :func:`load_inputs` gathers spectra
from text files and run files, :func:`analyze` turns them into a :class:`CampaignAnalysis`,
and :mod:`analysis.report` prints and serialises it.

Choices made here (documented for the operator):

* A run whose pole fit fails is listed in ``CampaignAnalysis.failed`` with the reason; the
  others are analysed.  All runs failing raises the first failure.
* Damping per run: parabola fit (paper Eq. quadratic) over the run's poles, weighted by the
  pole uncertainties when all are finite, else by ``|A_n|``; the circle fit (Eq. cost_function)
  needs three poles or more.
* Scaling: the characteristic power law uses the runs on the load branch of the stress path
  (``Spectrum.branch`` LOAD or unknown; all runs, with a note, if that leaves fewer than two
  stresses), as the paper's Table does.  When both the load and the unload runs span two
  stresses or more, their exponents are compared (paper Fig. up-down).
* Second mode: in each run the next mode up from ``omega*``: the lowest pole inside the band,
  clear of ``omega*`` by both half-widths, resolved (its std under its half-width) and with a
  residue at least ``SECOND_MODE_MIN_RESIDUE`` of ``omega*``'s. Its power law is fitted over
  the runs that have one (paper Fig. othermodes), without those whose ratio ``|omega_2| /
  |omega*|`` is more than ``SECOND_MODE_RATIO_TOLERANCE`` from the runs' median: another mode
  taken for it there. (The largest residue above ``omega*``, used before, changed identity
  when a mode left the band at high stress: Omega' 0.09 +- 0.05 for the demo's 0.15.)
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from effmass.analysis.damping import circle_fit, parabola_fit
from effmass.analysis.damping_models import damping_model_of, hidden_modes_of
from effmass.analysis.errors import AnalysisError, FitError, InputFormatError
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.scaling import collapse_quality, exponents, power_law_fit, reversibility
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.textio import read_spectrum_text
from effmass.common.checks import non_negative, positive
from effmass.common.stress_path import LoadBranch

SECOND_MODE_MIN_RESIDUE = 0.1
"""Least ``|A_2| / |A*|`` of the second mode: the remainder's tiny modes stay far below."""

SECOND_MODE_RATIO_TOLERANCE = 0.15
"""Largest relative departure of a run's ``|omega_2| / |omega*|`` from the campaign's median
(a physical mode's ratio drifts by a few percent over a stress series, as ``sigma^dOmega'``)."""

UNEXPLAINED_RATIO = 3.0
"""Largest rms residual of a fit, in units of the data's point-to-point scatter, reported as
a plain result (the plant's runs stay below 1.7); above it the run is flagged."""

TEXT_SUFFIXES = (".csv", ".txt")
RUN_SUFFIXES = (".h5", ".hdf5")
OVERRIDABLE = ("stress_pa", "static_mass_kg", "metadata")
TEXT_REQUIRED = ("stress_pa", "static_mass_kg")
"""What a text spectrum must give (or an override supply): the README's required inputs."""


@dataclass(frozen=True)
class RunAnalysis:
    """One run: its spectrum, pole fit and damping.

    Attributes
    ----------
    spectrum : analysis.spectrum.Spectrum
    fit : analysis.result.PoleFit
    parabola : analysis.damping.ParabolaFit or None
        None when no uncertainty on ``xi`` can be had (reason in ``notes``).
    circle : analysis.damping.CircleFit or None
        None with fewer than three poles or when the cost has no minimum.
    second_mode_index : int or None
        Index in ``fit.poles`` of the second mode (module docstring), or None.
    notes : tuple of str
    """

    spectrum: Spectrum
    fit: object
    parabola: object
    circle: object
    second_mode_index: int | None
    notes: tuple

    @property
    def residual_ratio(self):
        """rms of the fit's residual over the noise the data show (the point-to-point
        scatter, as :func:`analysis.prepare.noise_level` estimates it from the data alone)."""
        data = np.asarray(self.fit.reconstructed) + np.asarray(self.fit.remainder)
        if data.size < 5:
            return float("nan")
        scatter = float(np.median(np.abs(np.diff(data, n=4))) / (np.sqrt(70.0) * np.sqrt(np.log(2.0))))
        floor = 1e-14 * float(np.max(np.abs(data)))
        return float(self.fit.rms_residual / max(scatter, floor))

    @property
    def unexplained(self):
        """Whether the model leaves a residual far above the data's noise (``residual_ratio``
        above ``UNEXPLAINED_RATIO``): structure the fit did not explain, so its poles are
        not to be trusted as they stand."""
        return bool(self.residual_ratio > UNEXPLAINED_RATIO)

    @property
    def quality_factor(self):
        """``Q = Re(omega*) / (2 |Im omega*|)`` of the characteristic mode."""
        w = self.fit.omega_star
        return float(w.real / (2.0 * abs(w.imag)))


@dataclass(frozen=True)
class ScalingAnalysis:
    """Stress scaling across runs (paper Sec. "Stress-dependence" and the Table).

    Attributes
    ----------
    characteristic : analysis.scaling.PowerLawFit
        ``|omega*|(sigma)``.
    exponents : analysis.scaling.Exponents or None
        ``Omega, delta`` from the press ``alpha`` (None without it).
    second_mode, second_mode_exponents : PowerLawFit, Exponents or None
    collapse : analysis.scaling.Collapse or None
    reversibility : analysis.scaling.Reversibility or None
    runs_used : tuple of str
        Sources of the runs in the characteristic fit.
    notes : tuple of str
    """

    characteristic: object
    exponents: object
    second_mode: object
    second_mode_exponents: object
    collapse: object
    reversibility: object
    runs_used: tuple
    notes: tuple


@dataclass(frozen=True)
class CampaignAnalysis:
    """The analysis of a set of runs.

    Attributes
    ----------
    runs : tuple of RunAnalysis
        Analysed runs in input order.
    failed : tuple of (str, str)
        ``(source, reason)`` of the runs whose fit failed.
    scaling : ScalingAnalysis or None
        None with fewer than two distinct stresses (reason in ``notes``).
    method : str
        Pole-extraction method asked for.
    press_alpha, press_alpha_std : float or None
    notes : tuple of str
    damping_model : {"free", "proportional"}
        ``"proportional"`` when the fit took the damping to be proportional to the stiffness
        (``fit_options`` ``proportional_damping=True``, ``B = xi K``), else ``"free"``.
    hidden_modes : bool
        Whether the fit took the sample to hide modes closer than the data separate
        (``fit_options`` ``hidden_modes=True``: a resolution floor on every pole's std).
    """

    runs: tuple
    failed: tuple
    scaling: ScalingAnalysis | None
    method: str
    press_alpha: float | None
    press_alpha_std: float | None
    notes: tuple
    damping_model: str = "free"
    hidden_modes: bool = False


def load_inputs(paths, reader_for_h5=None, overrides=None):
    """Gather spectra from files and campaign folders.

    A folder contributes all its ``*.h5``/``*.hdf5`` run files and ``*.csv``/``*.txt`` text
    files, sorted by name (not recursive).  Files dispatch by extension: text files through
    :func:`analysis.textio.read_spectrum_text`, run files through ``reader_for_h5`` (the
    storage reader, passed in so that the analysis does not import the application).
    Every spectrum's ``source`` is its path as given (a run file's own name moves to
    ``metadata["reader_source"]``).

    Parameters
    ----------
    paths : sequence of str or os.PathLike
        Files and folders, in the order wanted.
    reader_for_h5 : callable, optional
        ``reader_for_h5(path) -> Spectrum``.
    overrides : dict, optional
        Values applied to every spectrum: ``stress_pa``, ``static_mass_kg`` (replace) and
        ``metadata`` (merged over the file's).

    Returns
    -------
    list of Spectrum

    Raises
    ------
    InputFormatError
        Missing path, empty folder, unknown extension, run file without a reader, a text
        spectrum without ``stress_pa`` or ``static_mass_kg`` (and no override for it).
    AnalysisError
        Unknown override.
    """
    overrides = dict(overrides or {})
    unknown = set(overrides) - set(OVERRIDABLE)
    if unknown:
        raise AnalysisError(f"unknown override(s) {sorted(unknown)}; allowed: {', '.join(OVERRIDABLE)}")
    files = []
    for given in paths:
        path = Path(given)
        if path.is_dir():
            suffixes = TEXT_SUFFIXES + RUN_SUFFIXES
            found = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in suffixes)
            if not found:
                raise InputFormatError(f"{given}: folder holds no run files (*.h5) or text spectra (*.csv, *.txt)")
            files.extend(found)
        elif path.is_file():
            files.append(given)
        else:
            raise InputFormatError(f"{given}: no such file or folder; check the path")
    if not files:
        raise InputFormatError("no input given; name run files, text spectra or campaign folders")
    spectra = [_apply(_read_one(p, reader_for_h5), overrides) for p in files]
    for path, spectrum in zip(files, spectra):
        missing = [key for key in TEXT_REQUIRED if getattr(spectrum, key) is None]
        if missing and Path(path).suffix.lower() in TEXT_SUFFIXES:
            raise InputFormatError(
                f"{path}: no {' and no '.join(missing)}; add '# {missing[0]}: VALUE' before the header "
                f"or give --{missing[0].replace('_', '-')} on the command line")
    return spectra


def _read_one(path, reader_for_h5):
    suffix = Path(path).suffix.lower()
    if suffix in TEXT_SUFFIXES:
        return read_spectrum_text(path)
    if suffix in RUN_SUFFIXES:
        if reader_for_h5 is None:
            raise InputFormatError(f"{path}: run files need the storage reader; call through 'effmass analyze'")
        spectrum = reader_for_h5(path)
        if not isinstance(spectrum, Spectrum):
            raise InputFormatError(f"{path}: the run-file reader returned {type(spectrum).__name__}, not a Spectrum")
        if spectrum.source == str(path):
            return spectrum
        # Reports name every run by the input path as given; the reader's own name is kept.
        return dataclasses.replace(
            spectrum, source=str(path), metadata={**spectrum.metadata, "reader_source": spectrum.source}
        )
    raise InputFormatError(
        f"{path}: unknown extension {suffix or '(none)'!r}; use .h5 run files or .csv/.txt text spectra"
    )


def _apply(spectrum, overrides):
    if not overrides:
        return spectrum
    changes = {k: v for k, v in overrides.items() if k != "metadata"}
    if "metadata" in overrides:
        changes["metadata"] = {**spectrum.metadata, **dict(overrides["metadata"])}
    return dataclasses.replace(spectrum, **changes)


def analyze(spectra, *, press_alpha=None, press_alpha_std=None, method="default", fit_options=None,
            shear_modulus_pa=None, mapper=map):
    """Analyse a campaign: pole fit and damping per run, stress scaling across runs.

    Parameters
    ----------
    spectra : sequence of Spectrum
        One per run.
    press_alpha, press_alpha_std : float, optional
        Constitutive exponent ``sigma ~ (phi - phi_c)^alpha`` from the press calibration and
        its standard error; both or neither.
    method : {"default", "reference"}
        Pole extraction (:func:`analysis.pole_fit.fit_poles`).
    fit_options : dict, optional
        Options of the extraction method.
    shear_modulus_pa : float, optional
        ``G_g`` to normalise the stress in the power law.
    mapper : callable, optional
        ``mapper(func, spectra)``: the results of ``func`` on each spectrum, in order. The
        built-in ``map`` (default) fits the runs one after the other; ``effmass analyze
        --scheduler`` passes one that runs them as tasks on a Dask cluster
        (``app.task_map``). The per-run work is a pure function of the spectrum, so the
        result does not depend on where it ran.

    Returns
    -------
    CampaignAnalysis

    Raises
    ------
    AnalysisError
        No spectra, a non-Spectrum input, ``alpha`` without its error, or every run failing.
    """
    spectra = list(spectra)
    if not spectra:
        raise AnalysisError("no spectra to analyse; give at least one run")
    for s in spectra:
        if not isinstance(s, Spectrum):
            raise AnalysisError(f"analyze() needs Spectrum objects, got {type(s).__name__}; use load_inputs()")
    if (press_alpha is None) != (press_alpha_std is None):
        raise AnalysisError("give the press exponent alpha together with its standard error (alpha_std)")
    if press_alpha is not None:
        hint = "take alpha and its error from the press calibration, e.g. 1.15 +- 0.01"
        positive(press_alpha, "press alpha", AnalysisError, hint=hint)
        non_negative(press_alpha_std, "press alpha_std", AnalysisError, hint=hint)
    runs, failed, errors = [], [], []
    per_run = functools.partial(analyse_run, method=method, fit_options=dict(fit_options or {}))
    for spectrum, outcome in zip(spectra, mapper(per_run, spectra)):
        if isinstance(outcome, FitError):
            failed.append((spectrum.source, str(outcome)))
            errors.append(outcome)
        else:
            runs.append(outcome)
    if not runs:
        raise errors[0]
    notes = [f"{src}: fit failed ({why})" for src, why in failed]
    scaling = None
    stresses = {r.spectrum.stress_pa for r in runs if r.spectrum.stress_pa}
    if len(stresses) >= 2:
        try:
            scaling = _scaling(runs, press_alpha, press_alpha_std, shear_modulus_pa)
        except FitError as exc:
            notes.append(f"no stress scaling: {exc}")
    else:
        notes.append(f"no stress scaling: {len(stresses)} distinct stress(es) > 0 among the analysed runs")
    return CampaignAnalysis(
        runs=tuple(runs),
        failed=tuple(failed),
        scaling=scaling,
        method=str(method),
        press_alpha=None if press_alpha is None else float(press_alpha),
        press_alpha_std=None if press_alpha_std is None else float(press_alpha_std),
        notes=tuple(notes),
        damping_model=damping_model_of(fit_options),
        hidden_modes=hidden_modes_of(fit_options),
    )


def analyse_run(spectrum, *, method, fit_options):
    """One run's share of :func:`analyze`: its pole fit and damping, or the FitError saying why
    it has none (returned, not raised, so that a task on another machine reports it alike).

    Returns
    -------
    RunAnalysis or FitError
    """
    try:
        fit = fit_poles(spectrum, method=method, **fit_options)
    except FitError as exc:
        return exc
    return _run_analysis(spectrum, fit)


def _run_analysis(spectrum, fit):
    notes = []
    std = np.asarray(fit.pole_std)
    by_error = np.all(np.isfinite(std.real)) and np.all(std.imag > 0)
    parabola = _attempt(
        notes,
        "no damping parabola",
        parabola_fit,
        fit.poles,
        residues=fit.residues,
        pole_std_rad_s=std if by_error else None,
        weighting="uncertainty" if by_error else "residue",
    )
    circle = _attempt(notes, "no damping circle", circle_fit, fit.poles, fit.residues) if fit.poles.size >= 3 else None
    return RunAnalysis(
        spectrum=spectrum,
        fit=fit,
        parabola=parabola,
        circle=circle,
        second_mode_index=_second_mode(fit),
        notes=tuple(notes),
    )


def _attempt(notes, label, func, *args, **kwargs):
    """``func(*args, **kwargs)``, or None with the reason appended to ``notes`` on a FitError."""
    try:
        return func(*args, **kwargs)
    except FitError as exc:
        notes.append(f"{label}: {exc}")
        return None


def _second_mode(fit):
    star = fit.omega_star
    top = 2.0 * np.pi * float(np.max(fit.f_hz))
    p, a = fit.poles, np.abs(fit.residues)
    resolved = np.abs(fit.pole_std) < np.abs(p.imag)
    above = np.flatnonzero((p.real > star.real + abs(star.imag) + np.abs(p.imag)) & (p.real <= top) & resolved
                           & (a >= SECOND_MODE_MIN_RESIDUE * a[fit.star_index]))
    if above.size == 0:
        return None
    return int(above[np.argmin(p.real[above])])


def _same_second_mode(runs, notes):
    """The runs whose second mode keeps the campaign's median ratio to ``omega*``."""
    ratio = np.array([_second(r)[0] / r.fit.abs_omega_star for r in runs])
    keep = np.abs(ratio / np.median(ratio) - 1.0) <= SECOND_MODE_RATIO_TOLERANCE
    if not np.all(keep):
        notes.append(f"second mode: {np.count_nonzero(~keep)} run(s) left out whose |omega_2|/|omega*| is off "
                     f"the median {np.median(ratio):.3g} by more than {SECOND_MODE_RATIO_TOLERANCE:.0%}")
    return [r for r, k in zip(runs, keep) if k]


def _series(runs, omega_of):
    """``(stress, |omega|, std or None)`` of runs, std only when every run has a finite one."""
    stress = np.array([r.spectrum.stress_pa for r in runs])
    values = [omega_of(r) for r in runs]
    w = np.array([v[0] for v in values])
    sd = np.array([v[1] for v in values])
    return stress, w, (sd if np.all(np.isfinite(sd)) else None)


def _star(run):
    return run.fit.abs_omega_star, run.fit.abs_omega_star_std


def _second(run):
    k = run.second_mode_index
    p, sd = run.fit.poles[k], run.fit.pole_std[k]
    return abs(p), float(np.hypot(p.real * sd.real, p.imag * sd.imag) / abs(p))


def _distinct(runs):
    return len({r.spectrum.stress_pa for r in runs})


def _scaling(runs, alpha, alpha_std, shear_modulus_pa):
    notes = []
    staged = [r for r in runs if r.spectrum.stress_pa]
    loading = [r for r in staged if r.spectrum.branch is not LoadBranch.UNLOAD]
    used = loading if _distinct(loading) >= 2 else staged
    if len(used) > len(loading):
        notes.append(f"characteristic fit: fewer than two stresses on the load branch, so the "
                     f"{len(used) - len(loading)} unload run(s) are pooled in")
    main = power_law_fit(*_series(used, _star), shear_modulus_pa=shear_modulus_pa)
    with_second = [r for r in used if r.second_mode_index is not None]
    if with_second:
        with_second = _same_second_mode(with_second, notes)
    second = None
    if _distinct(with_second) >= 2:
        second = _attempt(notes, "no second-mode power law", power_law_fit, *_series(with_second, _second),
                          shear_modulus_pa=shear_modulus_pa)
    else:
        notes.append("no second-mode power law: fewer than two stresses with a second mode in the band")
    exps = second_exps = None
    if alpha is not None:
        exps = exponents(main.omega_prime, main.omega_prime_std, alpha, alpha_std)
        if second is not None:
            second_exps = exponents(second.omega_prime, second.omega_prime_std, alpha, alpha_std)
    collapse = _attempt(
        notes,
        "no collapse measure",
        collapse_quality,
        [r.spectrum.f_hz for r in used],
        [r.spectrum.mass for r in used],
        [r.spectrum.static_mass_kg for r in used],
        [r.fit.abs_omega_star for r in used],
    )
    rev = None
    load = [r for r in staged if r.spectrum.branch is LoadBranch.LOAD]
    unload = [r for r in staged if r.spectrum.branch is LoadBranch.UNLOAD]
    if _distinct(load) >= 2 and _distinct(unload) >= 2:
        rev = _attempt(notes, "no load/unload comparison", reversibility, _series(load, _star),
                       _series(unload, _star))
    elif unload:
        notes.append(f"no load/unload comparison: {_distinct(load)} load and {_distinct(unload)} unload "
                     "stress(es); each branch needs two")
    return ScalingAnalysis(
        characteristic=main,
        exponents=exps,
        second_mode=second,
        second_mode_exponents=second_exps,
        collapse=collapse,
        reversibility=rev,
        runs_used=tuple(r.spectrum.source for r in used),
        notes=tuple(notes),
    )
