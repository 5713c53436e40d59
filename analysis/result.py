"""The result of a pole extraction: :class:`PoleFit`, and :func:`assemble_fit` that builds it.

Every extractor (the default in ``analysis.poles``, the paper's in ``analysis.reference``)
ends with :func:`assemble_fit`, so that the sorting, the choice of the characteristic pole
``omega*``, the reconstruction and the goodness-of-fit figures are defined once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.analysis.errors import FitError
from effmass.analysis.model import pole_expansion

PARAMS_PER_POLE = 4
"""Real parameters per mirrored pole pair, in covariance order (Re p, Im p, Re A, Im A)."""


@dataclass(frozen=True)
class PoleFit:
    """Poles and residues of the mirrored pole expansion (paper Eq. pd) fitted to one spectrum.

    Attributes
    ----------
    poles : ndarray of complex
        Normal-mode poles ``omega_n`` in rad/s, ``Im < 0``, sorted by ``Re``; one per mirrored
        pair. Background terms that model modes outside the band are in ``background_poles``.
    residues : ndarray of complex
        Residues ``A_n`` in kg rad/s.
    pole_std, residue_std : ndarray of complex
        One-sigma uncertainties: real part = std of ``Re``, imaginary part = std of ``Im``
        (rad/s, kg rad/s). NaN where the method provides none.
    covariance : ndarray of float, shape (4 n, 4 n)
        Covariance of ``(Re p_1, Im p_1, Re A_1, Im A_1, Re p_2, ...)`` in the order of
        ``poles``, marginalised over the background terms; NaN where unavailable.
    omega_star : complex
        The characteristic pole: largest ``|A_n|`` among the poles at the main peak of ``M2``
        (paper Sec. "Stress-dependence of the characteristic frequency"), rad/s.
    omega_star_std : complex
        Its uncertainty, encoded like ``pole_std``.
    star_index : int
        Index of ``omega_star`` in ``poles``.
    f_hz : ndarray of float
        The data's frequencies (Hz) on which ``reconstructed`` and ``remainder`` are given.
    reconstructed : ndarray of complex
        Model ``M`` (modes plus background) at ``f_hz`` in kg.
    remainder : ndarray of complex
        Data minus model at ``f_hz`` in kg (the paper's "Remainder").
    rms_residual : float
        ``sqrt(mean |remainder|^2)`` in kg.
    chi2_reduced : float
        ``chi^2 / dof`` with the noise ``noise_sigma`` (1 by construction when estimated).
    noise_sigma : float
        Complex-noise standard deviation per point in kg: given (median of ``mass_std``) or
        estimated from the residual.
    method : str
        Which extractor produced this fit, with its main settings.
    notes : tuple of str
        What the extractor decided or dropped (spurious poles, estimated noise, ...).
    background_poles, background_residues : ndarray of complex
        Out-of-band terms of the model (rad/s, kg rad/s), not normal modes of the band.
    stress_pa : float or None
        Stress of the run (Pa), copied from the spectrum.
    source : str
        Provenance copied from the spectrum.
    """

    poles: np.ndarray
    residues: np.ndarray
    pole_std: np.ndarray
    residue_std: np.ndarray
    covariance: np.ndarray
    omega_star: complex
    omega_star_std: complex
    star_index: int
    f_hz: np.ndarray
    reconstructed: np.ndarray
    remainder: np.ndarray
    rms_residual: float
    chi2_reduced: float
    noise_sigma: float
    method: str
    notes: tuple
    background_poles: np.ndarray
    background_residues: np.ndarray
    stress_pa: float | None = None
    source: str = ""

    @property
    def abs_omega_star(self):
        """``|omega*|`` in rad/s (paper Eq. omega0: the undamped frequency of the mode)."""
        return float(abs(self.omega_star))

    @property
    def abs_omega_star_std(self):
        """Standard deviation of ``|omega*|`` in rad/s, propagated from the covariance."""
        i = PARAMS_PER_POLE * self.star_index
        block = self.covariance[i : i + 2, i : i + 2]
        grad = np.array([self.omega_star.real, self.omega_star.imag]) / abs(self.omega_star)
        return float(np.sqrt(max(grad @ block @ grad, 0.0)))

    @property
    def f_star_hz(self):
        """``|omega*| / 2 pi`` in Hz."""
        return self.abs_omega_star / (2.0 * np.pi)


def _readonly(values, dtype):
    arr = np.array(values, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


BROAD_RATIO = 1.15
"""Width over the damping parabola's beyond which a fitted pole counts as broadened
(``broadened_poles``): the resolved modes of packings scatter about it by a few percent, the
clusters a fit merged were 1.15-2.2 times broader (docs/bench/packing.md)."""

BROAD_SIGNIFICANCE = 3.0
"""How many std of ``Im`` the excess width of a broadened pole must reach (a poorly
determined pole is not taken for a cluster on its width alone)."""

BROAD_REPLACEMENT_SHARE = 0.3
"""Least residue share of the largest candidate that a mode on the parabola must hold to
stand for ``omega*`` in place of a broadened pole: a main mode broadened by tiny hidden
modes (residues below a tenth of its own) stays ``omega*``."""


def peak_interval(omega_pos, m2):
    """``(lo, hi)``, rad/s: the half-maximum interval of the main peak of ``m2`` on ``omega_pos``."""
    peak = int(np.argmax(m2))
    half = m2[peak] / 2.0
    lo, hi = peak, peak
    while lo > 0 and m2[lo - 1] > half:
        lo -= 1
    while hi < m2.size - 1 and m2[hi + 1] > half:
        hi += 1
    return float(omega_pos[lo]), float(omega_pos[hi])


def broadened_poles(poles, pole_std):
    """Which poles are markedly broader than the damping parabola the others follow.

    With one damping law for all modes (paper Eq. quadratic, ``B = xi K``) every normal mode
    lies on ``|Im omega| = (xi/2) |omega|^2``; ``xi`` is taken as the median of ``2 |Im
    omega_n| / |omega_n|^2`` over the poles (which the few broadened ones do not move). A pole
    more than ``BROAD_RATIO`` times as broad, by ``BROAD_SIGNIFICANCE`` std of its ``Im`` or
    more, is a cluster of modes the fit did not resolve, its residue their sum. None flagged
    with fewer than three poles.

    Parameters
    ----------
    poles : ndarray of complex
        Poles, rad/s.
    pole_std : ndarray of complex
        Their statistical std (``Im`` part: std of ``Im omega_n``), rad/s.

    Returns
    -------
    ndarray of bool
    """
    poles = np.asarray(poles)
    if poles.size < 3:
        return np.zeros(poles.size, dtype=bool)
    width = np.abs(poles.imag)
    parabola = 0.5 * float(np.median(2.0 * width / np.abs(poles) ** 2)) * np.abs(poles) ** 2
    significant = width - parabola > BROAD_SIGNIFICANCE * np.abs(np.asarray(pole_std).imag)
    return (width > BROAD_RATIO * parabola) & significant


def peak_candidates(poles, residues, omega_pos, m2, pole_std=None):
    """Which poles may be the characteristic pole (see :func:`characteristic_index`)."""
    lo, hi = peak_interval(omega_pos, m2)
    inside = (poles.real >= lo) & (poles.real <= hi)
    if not np.any(inside):
        return inside
    resonant = inside & (poles.real >= 2.0 * np.abs(poles.imag))
    if pole_std is not None and np.any(resonant):
        clean = resonant & ~broadened_poles(poles, pole_std)
        if np.any(clean) and (np.max(np.abs(residues[clean]))
                              >= BROAD_REPLACEMENT_SHARE * np.max(np.abs(residues[resonant]))):
            resonant = clean
    return resonant if np.any(resonant) else inside


def characteristic_index(poles, residues, omega_pos, m2, pole_std=None):
    """Index of the characteristic pole ``omega*``.

    The paper's "pole with the largest residue contributing to the resonance frequency at
    the main peak": among the resonant poles (quality factor ``Re/(2|Im|)`` of 1 or more)
    whose ``Re`` lies inside the half-maximum interval of the main peak of ``m2`` (the
    model's ``Im M`` on ``omega_pos``), the one with the largest ``|A_n|``. Without the
    quality-factor condition a broad, nearly overdamped background pole that happens to lie
    under the peak, with a large residue, would be taken for the resonance. Given the fitted
    poles' std, poles broadened beyond the damping parabola (``broadened_poles``: unresolved
    clusters, whose residue is the sum of several modes') are passed over when a mode on the
    parabola holds ``BROAD_REPLACEMENT_SHARE`` of the largest residue there (on packings the
    clusters outweighed the dominant mode in most misidentified fits, docs/bench/packing.md).
    If no resonant pole lies inside, any pole inside; if none, the pole nearest the peak.

    Parameters
    ----------
    poles, residues : ndarray of complex
        Poles (rad/s) and residues (kg rad/s), at least one.
    omega_pos : ndarray of float
        Ascending positive angular frequencies, rad/s.
    m2 : ndarray of float
        ``Im M`` on ``omega_pos``, kg.
    pole_std : ndarray of complex, optional
        Statistical std of the poles (fits); None for exact modes, which lie on their
        parabola.

    Returns
    -------
    int
    """
    candidates = np.flatnonzero(peak_candidates(poles, residues, omega_pos, m2, pole_std))
    if candidates.size == 0:
        return int(np.argmin(np.abs(poles.real - omega_pos[int(np.argmax(m2))])))
    return int(candidates[np.argmax(np.abs(residues[candidates]))])


def _std_pairs(covariance, n):
    var = np.diag(covariance).clip(min=0.0).reshape(n, PARAMS_PER_POLE) if n else np.zeros((0, 4))
    sd = np.sqrt(var)
    return sd[:, 0] + 1j * sd[:, 1], sd[:, 2] + 1j * sd[:, 3]


def assemble_fit(
    prepared,
    poles,
    residues,
    *,
    method,
    covariance=None,
    background_poles=(),
    background_residues=(),
    background_constant=0.0,
    n_params=None,
    notes=(),
):
    """Build a :class:`PoleFit` from fitted poles and residues.

    Parameters
    ----------
    prepared : analysis.prepare.Prepared
        The data the poles were fitted to.
    poles, residues : array_like of complex
        Normal-mode poles (rad/s, ``Im < 0``) and residues (kg rad/s), any order.
    method : str
        Name of the extractor and its settings.
    covariance : ndarray, shape (4 n, 4 n), optional
        Covariance in the input order of ``poles`` with the layout of ``PoleFit.covariance``,
        already in absolute units. None: NaN (method without an uncertainty).
    background_poles, background_residues : array_like of complex
        Out-of-band model terms included in the reconstruction.
    background_constant : float
        Real constant of the model in kg (the mass moving rigidly with the cup), included in
        the reconstruction; 0 when the model has none.
    n_params : int, optional
        Number of real parameters fitted (for the degrees of freedom); default ``4 (n + n_bg)``.
    notes : sequence of str
        Extractor's notes; preparation notes are prepended.

    Returns
    -------
    PoleFit

    Raises
    ------
    FitError
        No pole, a pole in the upper half plane, or a non-finite pole or residue.
    """
    p = np.asarray(poles, dtype=complex).ravel()
    a = np.asarray(residues, dtype=complex).ravel()
    bp = np.asarray(background_poles, dtype=complex).ravel()
    ba = np.asarray(background_residues, dtype=complex).ravel()
    if p.size == 0:
        raise FitError(
            f"no resonance found in {prepared.spectrum.source or 'the spectrum'}: the data are "
            "consistent with noise; check the drive level and the sensor connections"
        )
    if p.shape != a.shape or bp.shape != ba.shape:
        raise FitError(f"{method}: poles and residues differ in number; this is a bug in the extractor")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(a)) and np.all(np.isfinite(bp)) and np.all(np.isfinite(ba))):
        raise FitError(f"{method} produced non-finite poles or residues; try method='reference' or more data")
    if np.any(p.imag >= 0):
        raise FitError(
            f"{method} produced a pole with Im >= 0 ({p[p.imag >= 0][0]:.6g} rad/s), which is not a "
            "damped mode; the data may violate the exp(-i omega t) sign convention"
        )
    order = np.argsort(p.real, kind="stable")
    p, a = p[order], a[order]
    n = p.size
    if covariance is None:
        cov = np.full((PARAMS_PER_POLE * n, PARAMS_PER_POLE * n), np.nan)
    else:
        cov = np.asarray(covariance, dtype=float)
        if cov.shape != (PARAMS_PER_POLE * n,) * 2:
            raise FitError(f"{method}: covariance shape {cov.shape} does not match {n} poles; bug")
        perm = (PARAMS_PER_POLE * order[:, None] + np.arange(PARAMS_PER_POLE)).ravel()
        cov = cov[np.ix_(perm, perm)]
    pole_std, residue_std = _std_pairs(cov, n)

    w = prepared.omega_pos
    model = pole_expansion(w, np.concatenate([p, bp]), np.concatenate([a, ba])) + float(background_constant)
    remainder = prepared.mass_pos - model
    star = characteristic_index(p, a, w, model.imag, pole_std if covariance is not None else None)

    fit_notes = list(prepared.notes) + list(notes)
    n_par = PARAMS_PER_POLE * (n + bp.size) if n_params is None else int(n_params)
    chi2 = 2.0 * np.sum(np.abs(remainder) ** 2 / prepared.sigma_pos**2)
    n_real = 2 * w.size
    if prepared.static_mass_kg is not None:
        m_zero = pole_expansion(0.0, np.concatenate([p, bp]), np.concatenate([a, ba])).real + background_constant
        chi2 += 2.0 * ((m_zero - prepared.static_mass_kg) / prepared.sigma_zero) ** 2
        n_real += 1
    dof = max(n_real - n_par, 1)
    if prepared.noise_known:
        chi2_reduced = float(chi2 / dof)
        noise_sigma = float(np.median(prepared.sigma_pos))
    else:
        chi2_reduced = 1.0
        noise_sigma = float(np.median(prepared.sigma_pos) * np.sqrt(chi2 / dof))
        fit_notes.append(f"noise not given: estimated {noise_sigma:.3g} kg from the residual")

    spectrum = prepared.spectrum
    return PoleFit(
        poles=_readonly(p, complex),
        residues=_readonly(a, complex),
        pole_std=_readonly(pole_std, complex),
        residue_std=_readonly(residue_std, complex),
        covariance=_readonly(cov, float),
        omega_star=complex(p[star]),
        omega_star_std=complex(pole_std[star]),
        star_index=star,
        f_hz=_readonly(prepared.f_hz, float),
        reconstructed=_readonly(model, complex),
        remainder=_readonly(remainder, complex),
        rms_residual=float(np.sqrt(np.mean(np.abs(remainder) ** 2))),
        chi2_reduced=chi2_reduced,
        noise_sigma=noise_sigma,
        method=str(method),
        notes=tuple(fit_notes),
        background_poles=_readonly(bp, complex),
        background_residues=_readonly(ba, complex),
        stress_pa=spectrum.stress_pa,
        source=spectrum.source,
    )
