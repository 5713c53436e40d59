"""Validate a :class:`~analysis.spectrum.Spectrum` and lay it out for the pole extractors.

Paper Sec. rf: the measured ``M(omega_e)`` is extended to negative frequencies with the
reflection ``M(-omega*) = M(omega)*`` and ``M(0) = M0`` is added, so that the standard
1490-point plan (100..14990 Hz) becomes 2981 points on the real axis. Rational
interpolation (AAA, Bulirsch-Stoer) works on that reflected grid; least-squares fits use
the positive half plus the ``M(0)`` point, because the mirrored half carries no new
information (its noise is the conjugate of the positive half's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.analysis.errors import InvalidSpectrumError
from effmass.analysis.spectrum import Spectrum

MIN_POINTS = 10
"""Fewest valid points a spectrum must keep after dropping NaN."""

MAX_ABS_MASS_KG = 1e4
"""Largest ``|M|`` accepted (kg): ten tonnes in a cup on a shaker is a unit or import error,
and far larger values overflow the squares of the least-squares fits."""


@dataclass(frozen=True)
class Prepared:
    """A spectrum on sorted angular frequencies, with its reflection.

    Attributes
    ----------
    omega : ndarray of float
        Reflected grid in rad/s: ``-omega_pos[::-1]``, then ``0`` if ``M0`` is known, then
        ``omega_pos`` (``2 n + 1`` points with ``M0``, ``2 n`` without).
    mass : ndarray of complex
        ``M`` on ``omega`` in kg (conjugated on the negative half, ``M0`` at 0).
    sigma : ndarray of float
        Complex-noise standard deviation on ``omega`` in kg (``E|noise|^2 = sigma^2``). When the
        spectrum gives none (``noise_known`` False) these are relative weights (all ones times
        the median ``|M|``) and the fits estimate the scale from their residual.
    omega_pos, mass_pos, sigma_pos : ndarray
        The positive-frequency part alone (sorted, NaN dropped), rad/s, kg, kg.
    f_hz : ndarray of float
        ``omega_pos / 2 pi`` in Hz, the data's own grid after sorting and dropping NaN.
    keep : ndarray of int
        Indices into the spectrum's arrays of the points in ``f_hz`` (in that order).
    static_mass_kg : float or None
        ``M0`` used at ``omega = 0`` (kg), None if the spectrum does not give it.
    sigma_zero : float
        Noise standard deviation assigned to the real point ``M(0) = M0`` (kg).
    noise_known : bool
        Whether ``sigma`` comes from the spectrum's ``mass_std``.
    notes : tuple of str
        What preparation changed (points dropped, reordered, no ``M0``).
    spectrum : Spectrum
        The input, for provenance (``source``, ``stress_pa``, ``metadata``).
    """

    omega: np.ndarray
    mass: np.ndarray
    sigma: np.ndarray
    omega_pos: np.ndarray
    mass_pos: np.ndarray
    sigma_pos: np.ndarray
    f_hz: np.ndarray
    keep: np.ndarray
    static_mass_kg: float | None
    sigma_zero: float
    noise_known: bool
    notes: tuple
    spectrum: Spectrum

    @property
    def weight(self):
        """Least-squares weights ``1 / sigma`` on ``omega`` in 1/kg."""
        return 1.0 / self.sigma

    @property
    def band_rad_s(self):
        """``(lowest, highest)`` measured angular frequency in rad/s."""
        return float(self.omega_pos[0]), float(self.omega_pos[-1])


def _readonly(arr):
    arr = np.ascontiguousarray(arr)
    arr.setflags(write=False)
    return arr


def prepare(spectrum):
    """Validate, sort and reflect a spectrum (paper Sec. rf).

    Parameters
    ----------
    spectrum : Spectrum
        The measured effective mass. NaN masses (and NaN ``mass_std``) mark missing points.

    Returns
    -------
    Prepared
        Arrays on the reflected angular-frequency grid and on its positive half.

    Raises
    ------
    InvalidSpectrumError
        Not a Spectrum, duplicate frequencies, or fewer than ``MIN_POINTS`` valid points.
    """
    if not isinstance(spectrum, Spectrum):
        raise InvalidSpectrumError(
            f"prepare() needs an analysis.spectrum.Spectrum, got {type(spectrum).__name__}; "
            "build one with Spectrum(f_hz, mass, ...)"
        )
    notes = []
    valid = np.isfinite(spectrum.mass)
    if spectrum.mass_std is not None:
        valid &= np.isfinite(spectrum.mass_std)
    n_bad = int(np.count_nonzero(~valid))
    if np.count_nonzero(valid) < MIN_POINTS:
        raise InvalidSpectrumError(
            f"only {np.count_nonzero(valid)} of {valid.size} points of {spectrum.source or 'the spectrum'} "
            f"have a finite mass; at least {MIN_POINTS} are needed: re-measure or check the import"
        )
    name = spectrum.source or "the spectrum"
    magnitude = np.abs(spectrum.mass[valid])
    if np.max(magnitude) > MAX_ABS_MASS_KG:
        k = int(np.flatnonzero(valid)[np.argmax(magnitude)])
        raise InvalidSpectrumError(
            f"{name}: |M| = {np.max(magnitude):.3g} kg at {spectrum.f_hz[k]:g} Hz is beyond "
            f"{MAX_ABS_MASS_KG:g} kg; the masses must be in kg (check the units or the import)"
        )
    if not np.any(magnitude):
        raise InvalidSpectrumError(f"{name}: every mass is 0 kg, there is nothing to fit; check that "
                                   "the force channel was recorded")
    if n_bad:
        notes.append(f"dropped {n_bad} of {valid.size} points with NaN mass or mass_std")
    idx = np.flatnonzero(valid)
    order = np.argsort(spectrum.f_hz[idx], kind="stable")
    if np.any(np.diff(order) < 0):
        notes.append("frequencies were not ascending; sorted them")
    idx = idx[order]
    f_hz = spectrum.f_hz[idx]
    dup = np.flatnonzero(np.diff(f_hz) == 0)
    if dup.size:
        raise InvalidSpectrumError(
            f"frequency {f_hz[dup[0]]:g} Hz appears more than once ({dup.size} duplicates); "
            "average repeated points before the analysis"
        )
    omega_pos = 2.0 * np.pi * f_hz
    mass_pos = spectrum.mass[idx]
    noise_known = spectrum.mass_std is not None
    if noise_known:
        sigma_pos = spectrum.mass_std[idx]
    else:
        # Unit relative weights at the data's scale keep the residual vector well scaled.
        sigma_pos = np.full(f_hz.size, float(np.median(np.abs(mass_pos))) or 1.0)
    sigma_zero = float(np.median(sigma_pos))
    m0 = spectrum.static_mass_kg
    if m0 is None:
        notes.append("no static mass M0 given: M(0) = M0 not imposed")
        middle_w, middle_m, middle_s = [], [], []
    else:
        middle_w, middle_m, middle_s = [0.0], [complex(m0)], [sigma_zero]
    omega = np.concatenate([-omega_pos[::-1], middle_w, omega_pos])
    mass = np.concatenate([np.conj(mass_pos[::-1]), middle_m, mass_pos])
    sigma = np.concatenate([sigma_pos[::-1], middle_s, sigma_pos])
    return Prepared(
        omega=_readonly(omega),
        mass=_readonly(mass),
        sigma=_readonly(sigma),
        omega_pos=_readonly(omega_pos),
        mass_pos=_readonly(mass_pos),
        sigma_pos=_readonly(np.asarray(sigma_pos, dtype=float)),
        f_hz=_readonly(f_hz),
        keep=_readonly(idx),
        static_mass_kg=m0,
        sigma_zero=sigma_zero,
        noise_known=noise_known,
        notes=tuple(notes),
        spectrum=spectrum,
    )


def noise_level(prepared):
    """Complex-noise std per point in kg: the given one, or a robust estimate from the data.

    Without ``mass_std`` the estimate is the median absolute value of the fourth differences
    of ``M`` along the grid, divided by ``sqrt(70) * 0.8326`` (white complex noise: the fourth
    difference has variance ``70 sigma^2``; ``0.8326`` is the median of ``|z|`` for a unit complex
    Gaussian). A resonance is smooth on the grid, so its differences are negligible except for
    very narrow peaks, which the median ignores.
    """
    if prepared.noise_known:
        return float(np.median(prepared.sigma_pos))
    diff = np.diff(prepared.mass_pos, n=4)
    estimate = float(np.median(np.abs(diff)) / (np.sqrt(70.0) * np.sqrt(np.log(2.0))))
    # Noiseless (simulated) data: floor at double precision relative to the signal.
    return max(estimate, 1e-14 * float(np.max(np.abs(prepared.mass_pos))))
