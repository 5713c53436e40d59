"""A weak amplitude dependence of the sample: its characteristic mode softens with the drive.

Granular packings soften with the drive level. The plant models it as a weak cubic softening
of the characteristic mode ``(p, A)`` in first-order (Volterra) perturbation, in steady
state. The mode's share of the force, ``F_n(omega) = r(omega) a(omega)`` with
``r(omega) = A/(omega - p) - conj(A)/(omega + conj(p))`` (paper Eq. pd, one pair), gains

    dF(omega) = kappa r(omega) (4/3) FT[F_n(t)^3](omega),
    kappa = -beta |p| / (A F_ref^2),   F_ref = |r(|p|)| a_ref.

For a sine of acceleration amplitude ``a`` this is the pole moved to
``p - beta |p| |F_n / F_ref|^2`` (``A/(w - p - d) = A/(w - p) + (d/A) r^2`` to first order),
i.e. a relative drop ``beta`` of the resonance at ``a_ref`` on resonance, growing with the
square of the level; for a multisine it is the same shift at the excited lines (what its
best linear approximation sees) plus the odd intermodulation products that fall on the
detection lines (the distortion a multisine measures). The distortion terms carry no
transient of their own (they follow the steady state at once). ``beta = 0`` switches it off.
"""

from __future__ import annotations

import numpy as np

A_REF_MS2 = 10.0
"""Acceleration amplitude (m/s^2, the default level target) at which ``beta`` is the drop."""


def mode_share(omega, pole: complex, residue: complex):
    """``r(omega)``: one mirrored pole pair's contribution to ``M`` (kg) at ``omega`` (rad/s)."""
    w = np.asarray(omega, float)
    return residue / (w - pole) - np.conj(residue) / (w + np.conj(pole))


def softening_terms(rates, accel, fundamental: float, pole: complex, residue: complex,
                    beta: float, a_ref: float = A_REF_MS2):
    """Extra steady force lines of the softening (module docstring).

    Parameters
    ----------
    rates : ndarray of float
        Angular frequencies of the acceleration lines, rad/s: integer multiples of
        ``fundamental`` (a sine and its harmonics, or the lines of a periodic waveform).
    accel : ndarray of complex
        Acceleration phasors at ``rates`` (m/s^2, ``exp(-i omega t)`` convention).
    fundamental : float
        The common fundamental, rad/s (the sine's frequency, or 2 pi / period).
    pole, residue : complex
        The softening mode (rad/s, kg rad/s).
    beta : float
        Relative drop of the resonance at ``a_ref`` (>= 0; 0: no terms).

    Returns
    -------
    (ndarray of complex, ndarray of float)
        Force phasors (N) and their angular frequencies (rad/s).
    """
    rates = np.asarray(rates, float)
    accel = np.asarray(accel, complex)
    if beta == 0 or rates.size == 0:
        return np.zeros(0, complex), np.zeros(0)
    w0 = float(fundamental)
    k = np.round(rates / w0).astype(int)
    if np.any(np.abs(rates / w0 - k) > 1e-6) or np.any(k < 1):
        raise ValueError("softening_terms: the lines must be positive multiples of the "
                         "fundamental")
    force = mode_share(rates, pole, residue) * accel
    n = int(2 ** np.ceil(np.log2(6 * k.max() + 2)))
    spectrum = np.zeros(n // 2 + 1, complex)
    np.add.at(spectrum, k, 0.5 * n * np.conj(force))
    cube = np.fft.irfft(spectrum, n) ** 3
    lines = np.arange(1, n // 2)
    g = np.conj(2.0 * np.fft.rfft(cube)[1:n // 2] / n)
    f_ref = abs(mode_share(abs(pole), pole, residue)) * a_ref
    kappa = -beta * abs(pole) / (residue * f_ref**2)
    out_rates = lines * w0
    extra = kappa * mode_share(out_rates, pole, residue) * (4.0 / 3.0) * g
    keep = np.abs(extra) > 1e-12 * np.max(np.abs(extra), initial=0.0)
    return extra[keep], out_rates[keep]
