"""Phasors from sampled records: the IEEE 1057 sine fit at the known frequency (pure numpy).

This is the one place that turns samples into phasors. Convention (docs/ARCHITECTURE.md):
a phasor ``X`` stands for ``x(t) = Re(X) cos(wt) + Im(X) sin(wt)``.

The fit is linear least squares on the columns ``1, cos(k w t), sin(k w t)`` for
``k = 1..K``; with ``K = 1`` it is the IEEE 1057 three-parameter fit, unbiased for records
that are not a whole number of cycles and for DC offsets. Fitting harmonics 2..5 as well
keeps the fundamental unbiased under distortion and yields THD. All channels of a capture
share one design matrix and are solved together in one least-squares solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.app.errors import MeasurementError
from effmass.common.checks import positive


@dataclass(frozen=True)
class SineFit:
    """Result of :func:`fit_sines` for ``c`` channels and ``K`` harmonics.

    Attributes
    ----------
    harmonics : ndarray of complex, shape (c, K)
        Phasors of harmonics 1..K in the input's units (column 0 is the fundamental).
    amplitude_std : ndarray, shape (c,)
        Standard error of the fundamental, ``sqrt(var Re X + var Im X)``.
    dc : ndarray, shape (c,)
        Offset.
    residual_rms : ndarray, shape (c,)
        RMS of the samples minus the fitted model.
    """

    harmonics: np.ndarray
    amplitude_std: np.ndarray
    dc: np.ndarray
    residual_rms: np.ndarray

    @property
    def amplitude(self) -> np.ndarray:
        """Fundamental phasor per channel."""
        return self.harmonics[:, 0]

    @property
    def snr_db(self) -> np.ndarray:
        """Fundamental RMS over residual RMS, dB (inf for a noiseless record)."""
        with np.errstate(divide="ignore"):
            return 20 * np.log10(np.abs(self.amplitude) / np.sqrt(2) / self.residual_rms)

    @property
    def thd(self) -> np.ndarray:
        """Total harmonic distortion ``sqrt(sum_{k>=2} |X_k|^2) / |X_1|`` (ratio)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.sqrt(np.sum(np.abs(self.harmonics[:, 1:]) ** 2, axis=1)) / np.abs(self.amplitude)


def _design(n: int, dt: float, frequency_hz: float, t0: float, harmonics: int) -> np.ndarray:
    # Powers of exp(i w t) give every harmonic's cos and sin from one complex exponential.
    t = t0 + dt * np.arange(n)
    z = np.exp(1j * (2 * np.pi * frequency_hz) * t)
    columns = [np.ones(n)]
    zk = z
    for _ in range(harmonics):
        columns += [zk.real, zk.imag]
        zk = zk * z
    return np.stack(columns, axis=1)


def fit_sines(samples, dt: float, frequency_hz: float, t0: float = 0.0,
              harmonics: int = 5) -> SineFit:
    """Least-squares fit of DC plus harmonics 1..K of a known frequency, all channels at once.

    Parameters
    ----------
    samples : array_like, shape (n,) or (c, n)
        Equally spaced samples of one or ``c`` channels.
    dt : float
        Sample interval in s.
    frequency_hz : float
        The known fundamental frequency in Hz.
    t0 : float
        Time of the first sample in s (phase reference ``t = 0``).
    harmonics : int
        Highest harmonic K fitted (1 = IEEE 1057 three-parameter fit); harmonics at or
        above the Nyquist frequency are dropped.

    Returns
    -------
    SineFit
        Phasors ``x(t) = dc + sum_k Re(X_k) cos(k w t) + Im(X_k) sin(k w t)``.

    Raises
    ------
    MeasurementError
        For non-finite samples, a non-positive ``dt`` or frequency, a frequency at or above
        Nyquist, or fewer samples than fitted parameters plus one.
    """
    y, k_max = _checked(samples, dt, frequency_hz, harmonics)
    return _solve(_design(y.shape[1], dt, frequency_hz, t0, k_max), y)


def fit_halves(samples, dt: float, frequency_hz: float, t0: float = 0.0) -> tuple[SineFit, SineFit]:
    """Three-parameter fits of the first and the second half of a record, separately.

    Successive estimates for an adaptive settle: a decaying transient makes the halves
    disagree beyond their standard errors. One design matrix serves both halves, and the
    phase reference stays the record's ``t0``, so settled halves give the same phasor.

    Parameters and errors as :func:`fit_sines` (each half must hold more than 3 samples).

    Returns
    -------
    (SineFit, SineFit)
        First half, second half.
    """
    y, _ = _checked(samples, dt, frequency_hz, 1)
    half = y.shape[1] // 2
    if half <= 3:
        raise MeasurementError(f"a record of {y.shape[1]} samples is too short to split "
                               "into two fits; record more samples")
    a = _design(y.shape[1], dt, frequency_hz, t0, 1)
    return _solve(a[:half], y[:, :half]), _solve(a[half:], y[:, half:])


def _checked(samples, dt, frequency_hz, harmonics):
    """Validated samples as (channels, n) and the highest harmonic below Nyquist."""
    y = np.asarray(samples, dtype=float)
    y = y[None, :] if y.ndim == 1 else y
    if y.ndim != 2:
        raise MeasurementError(f"samples have shape {y.shape}; pass (n,) or (channels, n)")
    hint = "check the digitizer preamble and the plan"
    dt = positive(dt, "dt", MeasurementError, unit="s", hint=hint)
    frequency_hz = positive(frequency_hz, "frequency", MeasurementError, unit="Hz", hint=hint)
    if not np.all(np.isfinite(y)):
        bad = np.flatnonzero(~np.all(np.isfinite(y), axis=1)).tolist()
        raise MeasurementError(f"record channels {bad} contain NaN or inf samples; "
                               "check the digitizer transfer and re-measure")
    k_max = min(int(harmonics), int(np.ceil(0.5 / (dt * frequency_hz)) - 1))
    if k_max < 1:
        raise MeasurementError(f"{frequency_hz} Hz is at or above the Nyquist frequency "
                               f"{0.5 / dt:g} Hz of the record; raise the sample rate")
    n, p = y.shape[1], 1 + 2 * k_max
    if n <= p:
        raise MeasurementError(f"a record of {n} samples cannot fit {p} parameters; "
                               "record more samples")
    return y, k_max


def _solve(a: np.ndarray, y: np.ndarray) -> SineFit:
    # Normal equations: the columns are near-orthogonal over a cycle or more, so the Gram
    # matrix is well conditioned, and its inverse is needed anyway for the standard errors.
    n, p = a.shape
    gram_inv = np.linalg.inv(a.T @ a)
    coef = gram_inv @ (a.T @ y.T)
    resid = y.T - a @ coef
    rss = np.sum(resid**2, axis=0)
    sigma2 = rss / (n - p)
    x_std = np.sqrt(sigma2 * (gram_inv[1, 1] + gram_inv[2, 2]))
    phasors = (coef[1::2] + 1j * coef[2::2]).T
    return SineFit(phasors, x_std, coef[0].copy(), np.sqrt(rss / n))


def complex_amplitude(samples, dt: float, frequency_hz: float, t0: float = 0.0):
    """IEEE 1057 three-parameter sine fit at a known frequency.

    Parameters
    ----------
    samples : array_like, shape (n,) or (c, n)
        Equally spaced samples.
    dt : float
        Sample interval in s.
    frequency_hz : float
        Known frequency in Hz.
    t0 : float
        Time of the first sample in s.

    Returns
    -------
    (X, dc, residual_rms)
        Phasor(s) with ``x(t) = dc + Re(X) cos(wt) + Im(X) sin(wt)``, offset(s) and the RMS
        of the fit residual; scalars for a 1-D input, arrays of shape (c,) otherwise.
    """
    fit = fit_sines(samples, dt, frequency_hz, t0, harmonics=1)
    if np.ndim(samples) == 1:
        return complex(fit.amplitude[0]), float(fit.dc[0]), float(fit.residual_rms[0])
    return fit.amplitude, fit.dc, fit.residual_rms


@dataclass(frozen=True)
class MassEstimate:
    """Effective mass at one frequency and its standard error, kg."""

    mass: complex
    mass_std: float
    acceleration: complex


def effective_mass(force: complex, accel1: complex, accel2: complex, cup_mass_kg: float,
                   force_std: float = 0.0, accel1_std: float = 0.0,
                   accel2_std: float = 0.0) -> MassEstimate:
    """Effective mass ``M = F/a - M_c`` with ``a = (a1 + a2)/2`` (paper Eq. meff).

    Parameters
    ----------
    force : complex
        Force phasor, N.
    accel1, accel2 : complex
        Accelerometer phasors, m/s^2.
    cup_mass_kg : float
        Mass of the empty cup ``M_c`` at this frequency, kg.
    force_std, accel1_std, accel2_std : float
        Standard errors ``sqrt(E|dX|^2)`` of the phasors (independent noise).

    Returns
    -------
    MassEstimate
        ``mass`` in kg and ``mass_std = sqrt(E|dM|^2)`` from first-order propagation,
        ``|dM|^2 = |dF|^2/|a|^2 + |F|^2 |da|^2/|a|^4``, ``|da|^2 = (|da1|^2 + |da2|^2)/4``.
    """
    a = 0.5 * (accel1 + accel2)
    if not np.isfinite(a) or abs(a) == 0:
        raise MeasurementError(f"cup acceleration {a} m/s^2 is zero or not finite; "
                               "check the accelerometers and that the shaker is driving")
    var_a = 0.25 * (accel1_std**2 + accel2_std**2)
    var = force_std**2 / abs(a) ** 2 + abs(force) ** 2 * var_a / abs(a) ** 4
    return MassEstimate(complex(force / a - cup_mass_kg), float(np.sqrt(var)), complex(a))
