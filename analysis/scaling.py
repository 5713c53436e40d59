"""Stress scaling of the characteristic frequency (paper Sec. "Stress-dependence", the Table).

``|omega*(sigma)| = C sigma^Omega'`` is fitted by ordinary least squares in log-log, as in the
paper (Eq. tungsten: ``C = 3.27 +- 0.03`` with ``sigma`` in kPa and the frequency in kHz,
``Omega' = 0.15 +- 0.02``).  A press calibration ``sigma ~ (phi - phi_c)^alpha`` turns it into
``Omega = alpha Omega'`` and the structural exponent ``delta = Omega + (1 - alpha)/2``
(paper Introduction), compared with the mean-field ``delta_th = 1/2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.analysis.errors import FitError
from effmass.common.checks import positive

KPA = 1.0e3
TWO_PI = 2.0 * np.pi
DELTA_MEAN_FIELD = 0.5
"""Mean-field prediction ``delta_th = 1/2`` (paper Eq. the)."""

THEORY_ROWS = (
    ("Theory linear spring", 0.5, 1.0, 0.5, 0.5),
    ("Theory Hertz", 0.5, 1.5, 0.75, 0.5),
)
"""Paper Table rows ``(name, Omega', alpha, Omega, delta)`` predicted by theory."""


@dataclass(frozen=True)
class PowerLawFit:
    """OLS fit of ``log10 |f*| = log10 C + Omega' log10(sigma / sigma_ref)``.

    Attributes
    ----------
    omega_prime, omega_prime_std : float
        Exponent ``Omega'`` and its standard error (dimensionless).
    prefactor_khz, prefactor_std_khz : float
        ``C``: ``|f*|`` in kHz at ``sigma = sigma_ref``, and its standard error.
    r2 : float
        Coefficient of determination of the log-log fit.
    n_points : int
        Number of runs fitted.
    stress_reference_pa : float
        ``sigma_ref`` in Pa: 1 kPa (the paper's unit) or the shear modulus ``G_g``.
    normalised_by_shear_modulus : bool
        Whether ``sigma_ref`` is ``G_g`` (paper Fig. scaling plots ``sigma / G_g``).
    error_source : str
        ``"scatter"`` (OLS residuals) or ``"propagated"`` (per-run uncertainties), whichever
        gave the larger exponent error.
    """

    omega_prime: float
    omega_prime_std: float
    prefactor_khz: float
    prefactor_std_khz: float
    r2: float
    n_points: int
    stress_reference_pa: float
    normalised_by_shear_modulus: bool
    error_source: str

    def predict_hz(self, stress_pa):
        """``|f*|`` in Hz predicted at ``stress_pa`` (Pa)."""
        x = np.asarray(stress_pa, dtype=float) / self.stress_reference_pa
        return 1e3 * self.prefactor_khz * x**self.omega_prime


def _checked_series(stress_pa, values, name):
    s = np.asarray(stress_pa, dtype=float).ravel()
    v = np.asarray(values, dtype=float).ravel()
    if s.shape != v.shape:
        raise FitError(f"{name}: {s.size} stresses but {v.size} frequencies; pass one per run")
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(v))) or np.any(s <= 0) or np.any(v <= 0):
        raise FitError(f"{name}: stresses and frequencies must be finite and > 0 (runs without a stress?)")
    if np.unique(s).size < 2:
        raise FitError(f"{name}: a power law needs at least two distinct stresses, got {np.unique(s).size}")
    return s, v


def power_law_fit(stress_pa, omega_abs_rad_s, omega_std_rad_s=None, *, shear_modulus_pa=None):
    """Fit ``|omega*(sigma)| = C sigma^Omega'`` by OLS in log-log (paper Eq. tungsten).

    Standard errors: from the OLS residuals with ``n - 2`` degrees of freedom (three runs or
    more), and propagated from the per-run uncertainties of ``|omega*|`` through the OLS
    estimator (when given); the larger is reported.  Two runs without uncertainties have no
    error and are refused.

    Parameters
    ----------
    stress_pa : array_like of float
        Stress of each run in Pa, > 0.
    omega_abs_rad_s : array_like of float
        ``|omega*|`` of each run in rad/s.
    omega_std_rad_s : array_like of float, optional
        Standard deviations of ``|omega*|`` in rad/s.
    shear_modulus_pa : float, optional
        ``G_g`` of the grain material in Pa: fit against ``sigma / G_g`` (the exponent is
        unchanged, the prefactor refers to ``sigma = G_g``).

    Returns
    -------
    PowerLawFit

    Raises
    ------
    FitError
        Fewer than two distinct stresses, non-positive values, or no way to give an error.
    """
    s, w = _checked_series(stress_pa, omega_abs_rad_s, "power-law fit")
    ref = KPA if shear_modulus_pa is None else positive(shear_modulus_pa, "shear modulus", FitError, unit="Pa")
    x = np.log10(s / ref)
    y = np.log10(w / TWO_PI / 1e3)
    n = x.size
    xm = x.mean()
    sxx = np.sum((x - xm) ** 2)
    slope = float(np.sum((x - xm) * (y - y.mean())) / sxx)
    intercept = float(y.mean() - slope * xm)
    resid = y - intercept - slope * x
    sst = np.sum((y - y.mean()) ** 2)
    r2 = float(1.0 - np.sum(resid**2) / sst) if sst > 0 else 1.0
    # Rows of the OLS estimator: (intercept, slope) = L @ y.
    lever_slope = (x - xm) / sxx
    lever_icpt = 1.0 / n - xm * lever_slope
    errors = {}
    if n > 2:
        s2 = np.sum(resid**2) / (n - 2)
        errors["scatter"] = (np.sqrt(s2 / sxx), np.sqrt(s2 * np.sum(lever_icpt**2)))
    if omega_std_rad_s is not None:
        sd = np.asarray(omega_std_rad_s, dtype=float).ravel()
        if sd.shape != w.shape or not np.all(np.isfinite(sd)) or np.any(sd < 0):
            raise FitError("omega_std_rad_s must be finite, >= 0, one per run")
        sd_log = sd / (w * np.log(10.0))
        errors["propagated"] = (
            np.sqrt(np.sum((lever_slope * sd_log) ** 2)),
            np.sqrt(np.sum((lever_icpt * sd_log) ** 2)),
        )
    if not errors:
        raise FitError(
            "two runs without frequency uncertainties leave no error on the exponent; "
            "measure a third stress or pass omega_std_rad_s"
        )
    source = max(errors, key=lambda k: errors[k][0])
    slope_std, icpt_std = errors[source]
    prefactor = 10.0**intercept
    return PowerLawFit(
        omega_prime=slope,
        omega_prime_std=float(slope_std),
        prefactor_khz=float(prefactor),
        prefactor_std_khz=float(prefactor * np.log(10.0) * icpt_std),
        r2=r2,
        n_points=int(n),
        stress_reference_pa=ref,
        normalised_by_shear_modulus=shear_modulus_pa is not None,
        error_source=source,
    )


@dataclass(frozen=True)
class Exponents:
    """``Omega' -> Omega = alpha Omega' -> delta = Omega + (1 - alpha)/2`` with errors.

    Attributes
    ----------
    omega_prime, omega_prime_std, alpha, alpha_std : float
        Inputs (dimensionless).
    omega, omega_std : float
        ``Omega = alpha Omega'`` and its propagated error.
    delta, delta_std : float
        ``delta`` and its error, propagated from the independent ``Omega'`` and ``alpha``
        (``d delta/d alpha = Omega' - 1/2``, ``d delta/d Omega' = alpha``): not from
        ``Omega`` and ``alpha`` separately, which are correlated.
    delta_deviation_sigmas : float
        ``(delta - 1/2) / delta_std``: distance from mean field in standard errors.
    """

    omega_prime: float
    omega_prime_std: float
    alpha: float
    alpha_std: float
    omega: float
    omega_std: float
    delta: float
    delta_std: float
    delta_deviation_sigmas: float


def exponents(omega_prime, omega_prime_std, alpha, alpha_std):
    """Propagate ``Omega'`` and the press exponent ``alpha`` to ``Omega`` and ``delta``.

    Paper Introduction: ``Omega = alpha Omega'`` and ``delta = Omega + (1 - alpha)/2``; first
    order propagation with ``Omega'`` and ``alpha`` independent.

    Parameters
    ----------
    omega_prime, omega_prime_std : float
        Stress exponent and its standard error.
    alpha, alpha_std : float
        Constitutive exponent of ``sigma ~ (phi - phi_c)^alpha`` from a press calibration.

    Returns
    -------
    Exponents

    Raises
    ------
    FitError
        Non-finite values, negative errors or ``alpha <= 0``.
    """
    vals = np.array([omega_prime, omega_prime_std, alpha, alpha_std], dtype=float)
    if not np.all(np.isfinite(vals)) or omega_prime_std < 0 or alpha_std < 0 or alpha <= 0:
        raise FitError(
            f"exponents need finite Omega'={omega_prime}, alpha={alpha} > 0 and errors >= 0; "
            "check the press calibration (alpha, alpha_std)"
        )
    om = alpha * omega_prime
    om_std = np.hypot(alpha * omega_prime_std, omega_prime * alpha_std)
    delta = om + (1.0 - alpha) / 2.0
    delta_std = np.hypot(alpha * omega_prime_std, (omega_prime - 0.5) * alpha_std)
    dev = (delta - DELTA_MEAN_FIELD) / delta_std if delta_std > 0 else np.copysign(np.inf, delta - 0.5)
    return Exponents(
        omega_prime=float(omega_prime),
        omega_prime_std=float(omega_prime_std),
        alpha=float(alpha),
        alpha_std=float(alpha_std),
        omega=float(om),
        omega_std=float(om_std),
        delta=float(delta),
        delta_std=float(delta_std),
        delta_deviation_sigmas=float(dev),
    )


@dataclass(frozen=True)
class Collapse:
    """How well ``M/M0`` curves collapse against ``omega / |omega*(sigma)|`` (paper Fig. experiment c-d).

    Metric: on a common grid of the overlap of all curves, the spread is the RMS over the
    grid of the RMS deviation of the curves from their mean (complex ``M/M0``), divided by the
    RMS of the mean curve.  ``spread_scaled`` uses ``x = omega/|omega*|``, ``spread_raw``
    the raw frequency; a collapse shows as ``ratio = spread_scaled / spread_raw`` well below 1.

    Attributes
    ----------
    spread_scaled, spread_raw, ratio : float
        Dimensionless.
    n_curves : int
    x_range : tuple of float
        Overlap ``(x_min, x_max)`` of ``omega/|omega*|`` used.
    """

    spread_scaled: float
    spread_raw: float
    ratio: float
    n_curves: int
    x_range: tuple


def _spread(axes, curves, n_grid):
    lo = max(float(a.min()) for a in axes)
    hi = min(float(a.max()) for a in axes)
    if not hi > lo:
        raise FitError("the curves share no common range; a collapse needs overlapping spectra")
    grid = np.linspace(lo, hi, n_grid)
    stack = np.array([np.interp(grid, a, c.real) + 1j * np.interp(grid, a, c.imag) for a, c in zip(axes, curves)])
    mean = stack.mean(axis=0)
    dev = np.sqrt(np.mean(np.abs(stack - mean) ** 2, axis=0))
    return float(np.sqrt(np.mean(dev**2)) / np.sqrt(np.mean(np.abs(mean) ** 2))), (lo, hi)


def collapse_quality(f_hz_list, mass_list, static_mass_kg_list, omega_star_abs_rad_s, *, n_grid=400):
    """Quantify the data collapse of ``M1, M2`` vs ``omega/|omega*(sigma)|``.

    Parameters
    ----------
    f_hz_list : sequence of ndarray
        Ascending frequencies of each run, Hz.
    mass_list : sequence of ndarray of complex
        ``M`` of each run, kg.
    static_mass_kg_list : sequence of float
        ``M0`` of each run (kg), the normalisation; ``None`` uses the run's ``|M|`` at its
        lowest frequency.
    omega_star_abs_rad_s : sequence of float
        ``|omega*|`` of each run, rad/s.
    n_grid : int
        Points of the common grid.

    Returns
    -------
    Collapse

    Raises
    ------
    FitError
        Fewer than two curves, mismatched lengths or no overlap.
    """
    n = len(f_hz_list)
    if n < 2 or not (len(mass_list) == len(static_mass_kg_list) == len(omega_star_abs_rad_s) == n):
        raise FitError("a collapse needs two or more runs with one M, M0 and |omega*| each")
    raw_axes, scaled_axes, curves = [], [], []
    for f, m, m0, ws in zip(f_hz_list, mass_list, static_mass_kg_list, omega_star_abs_rad_s):
        f = np.asarray(f, dtype=float)
        m = np.asarray(m, dtype=complex)
        good = np.isfinite(m)
        f, m = f[good], m[good]
        order = np.argsort(f)
        f, m = f[order], m[order]
        scale = abs(m[0]) if m0 is None else float(m0)
        raw_axes.append(TWO_PI * f)
        scaled_axes.append(TWO_PI * f / float(ws))
        curves.append(m / scale)
    scaled, x_range = _spread(scaled_axes, curves, n_grid)
    raw, _ = _spread(raw_axes, curves, n_grid)
    return Collapse(
        spread_scaled=scaled,
        spread_raw=raw,
        ratio=scaled / raw if raw > 0 else float("nan"),
        n_curves=n,
        x_range=x_range,
    )


@dataclass(frozen=True)
class Reversibility:
    """Load vs unload branch of the stress path (paper Fig. up-down): ``Omega'`` per branch.

    Attributes
    ----------
    load, unload : PowerLawFit
    difference : float
        ``Omega'_unload - Omega'_load``.
    difference_std : float
        ``sqrt(std_load^2 + std_unload^2)`` (independent runs).
    difference_sigmas : float
        ``|difference| / difference_std``; below 2 the branches agree (reversible scaling).
    """

    load: PowerLawFit
    unload: PowerLawFit
    difference: float
    difference_std: float
    difference_sigmas: float


def reversibility(load, unload):
    """Compare the exponents of the load and unload branches of the stress path.

    Parameters
    ----------
    load, unload : tuple
        ``(stress_pa, omega_abs_rad_s, omega_std_rad_s or None)`` of each branch, as for
        :func:`power_law_fit`.

    Returns
    -------
    Reversibility
    """
    fit_load = power_law_fit(*load)
    fit_unload = power_law_fit(*unload)
    diff = fit_unload.omega_prime - fit_load.omega_prime
    std = float(np.hypot(fit_load.omega_prime_std, fit_unload.omega_prime_std))
    return Reversibility(
        load=fit_load,
        unload=fit_unload,
        difference=float(diff),
        difference_std=std,
        difference_sigmas=float(abs(diff) / std) if std > 0 else float("inf"),
    )
