"""Damping parameter ``xi`` from the pole locations: the parabola and the circle (paper Secs.
"Interpretation" and "Location of the missing modes").

Units, read once here for the whole project: the paper's ``xi = 2.2e-5 s`` holds with the
frequencies in **Hz**, ``Im f_n = -(xi/2) (Re f_n)^2`` and ``Q_n = 1/(xi |f_n|)``.  Written
in rad/s the same law reads ``Im omega_n = -(xi_rad/2) (Re omega_n)^2`` with
``xi_rad = xi / (2 pi)``.  Both fits take poles in rad/s (as every
:class:`~analysis.result.PoleFit` holds them), work in Hz, and report both readings.
The weak-damping check ``xi << xi_c = 2/omega_n0`` is the same ratio in both readings:
``xi/xi_c = xi |f_n| / 2 = 1/(2 Q_n)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from effmass.analysis.errors import FitError

TWO_PI = 2.0 * np.pi

WEAK_DAMPING_RATIO = 0.2
"""``xi/xi_c = 1/(2 Q)`` below which a mode counts as weakly damped (``xi << xi_c``, Q > 2.5).

The paper calls its tungsten poles weakly damped with ratios 0.06 (Q 7.8 at 5.8 kHz) to
0.13 (Q 3.7 at 12.2 kHz); the threshold keeps those inside and flags Q near critical."""


@dataclass(frozen=True)
class ParabolaFit:
    """Fit of paper Eq. (quadratic), ``Im f_n = -(xi/2) (Re f_n)^2`` (frequencies in Hz).

    Attributes
    ----------
    xi_s, xi_std_s : float
        ``xi`` and its standard error in s, Hz reading (the paper's ``2.2e-5 s``).
    xi_rad_s, xi_rad_std_s : float
        The same in the rad/s reading, ``xi / (2 pi)``, in s.
    weighting : str
        ``"uncertainty"`` (inverse variance from the pole uncertainties) or ``"residue"``
        (weights ``|A_n|``, the paper's emphasis on the dominant modes).
    n_poles : int
        Number of poles fitted.
    residual_rms_hz : float
        RMS of ``Im f_n + (xi/2)(Re f_n)^2`` over the poles, Hz.
    xi_over_xi_c : tuple of float
        ``xi / xi_c = xi |f_n| / 2`` for each pole, in input order.
    quality_factors : tuple of float
        ``Q_n = |Re f_n| / (2 |Im f_n|)`` of each pole from its own location.
    weakly_damped : bool
        All ratios below :data:`WEAK_DAMPING_RATIO`.
    """

    xi_s: float
    xi_std_s: float
    xi_rad_s: float
    xi_rad_std_s: float
    weighting: str
    n_poles: int
    residual_rms_hz: float
    xi_over_xi_c: tuple
    quality_factors: tuple
    weakly_damped: bool


@dataclass(frozen=True)
class CircleFit:
    """Fit of paper Eq. (circle_plot), ``Re(f)^2 + (Im f + R)^2 = R^2``, ``R = 1/xi``, in Hz.

    Attributes
    ----------
    radius_hz : float
        Best radius ``R`` in Hz (minimum of the cost ``chi(R)``, Eq. cost_function).
    radius_band_hz : tuple of float
        ``(R_low, R_high)`` in Hz where ``chi(R) <= 2 chi_min`` (the paper's dashed curves);
        ``R_high`` is ``inf`` when the cost never doubles towards large radii.
    xi_s : float
        ``1 / R`` in s (Hz reading).
    xi_band_s : tuple of float
        ``(1/R_high, 1/R_low)`` in s.
    chi_min : float
        ``chi`` at the best radius, in kg rad/s Hz^2 (``|A_n| r_n^2``, angles in rad).
    frequency_unit : str
        ``"Hz"``: the unit of ``R`` and of the pole coordinates in the cost.
    n_poles : int
    """

    radius_hz: float
    radius_band_hz: tuple
    xi_s: float
    xi_band_s: tuple
    chi_min: float
    frequency_unit: str
    n_poles: int


def _poles_in_hz(poles_rad_s, name="poles"):
    p = np.asarray(poles_rad_s, dtype=complex).ravel()
    if p.size == 0:
        raise FitError(f"the damping fit needs at least one pole; {name} is empty")
    if not np.all(np.isfinite(p)):
        raise FitError(f"{name} holds NaN or infinite values; drop failed poles before the damping fit")
    if np.any(p.imag >= 0) or np.any(p.real <= 0):
        raise FitError(
            f"{name} must have Re > 0 and Im < 0 (damped modes, positive-frequency member of "
            "each mirrored pair); pass PoleFit.poles"
        )
    return p / TWO_PI


def parabola_fit(poles_rad_s, *, residues=None, pole_std_rad_s=None, weighting="uncertainty"):
    """Weighted least squares of paper Eq. (quadratic) through the origin, Hz reading.

    The model ``y_n = xi x_n`` with ``y_n = -Im f_n`` and ``x_n = (Re f_n)^2 / 2``.  With
    ``weighting="uncertainty"`` the weight of pole n is ``1/s_n^2``, ``s_n^2`` the variance of
    ``y_n - xi x_n`` propagated from the pole's ``(Re, Im)`` standard deviations (one
    re-weighting pass with the first ``xi``).  With ``weighting="residue"`` it is ``|A_n|``.
    ``xi_std_s`` is the larger of the propagated error (when pole uncertainties are given) and
    the scatter-based standard error (two poles or more): the paper's poles scatter about the
    parabola more than their own errors, and the error must cover that scatter.

    Parameters
    ----------
    poles_rad_s : array_like of complex
        Poles ``omega_n`` in rad/s, ``Re > 0``, ``Im < 0``.
    residues : array_like of complex, optional
        Residues ``A_n`` (kg rad/s); required for ``weighting="residue"``.
    pole_std_rad_s : array_like of complex, optional
        Standard deviations encoded as ``std(Re) + 1j std(Im)`` in rad/s (``PoleFit.pole_std``);
        required for ``weighting="uncertainty"``.
    weighting : {"uncertainty", "residue"}

    Returns
    -------
    ParabolaFit

    Raises
    ------
    FitError
        Empty or invalid poles, missing weights, or no way to estimate an uncertainty.
    """
    f = _poles_in_hz(poles_rad_s)
    x = f.real**2 / 2.0
    y = -f.imag
    sd = _pole_std_hz(pole_std_rad_s, f.size)
    if weighting == "uncertainty":
        if sd is None:
            raise FitError("weighting='uncertainty' needs pole_std_rad_s; pass PoleFit.pole_std or use 'residue'")
        w = 1.0 / _effective_variance(sd, f, np.sum(x * y / sd.imag**2) / np.sum(x**2 / sd.imag**2))
    elif weighting == "residue":
        if residues is None:
            raise FitError("weighting='residue' needs the residues; pass PoleFit.residues")
        w = np.abs(np.asarray(residues, dtype=complex).ravel())
        if w.shape != f.shape or not np.all(np.isfinite(w)) or np.all(w == 0):
            raise FitError("residues must be finite, one per pole, not all zero, for weighting='residue'")
    else:
        raise FitError(f"weighting must be 'uncertainty' or 'residue', got {weighting!r}")
    sxx = np.sum(w * x**2)
    xi = float(np.sum(w * x * y) / sxx)
    resid = y - xi * x
    candidates = []
    if f.size >= 2:
        s2 = np.sum(w * resid**2) / (f.size - 1)
        candidates.append(np.sqrt(s2 / sxx))
    if sd is not None:
        var_n = _effective_variance(sd, f, xi)
        candidates.append(np.sqrt(np.sum(w**2 * x**2 * var_n)) / sxx)
    if not candidates or not np.all(np.isfinite(candidates)):
        raise FitError(
            "one pole without an uncertainty gives no error on xi; pass pole_std_rad_s or more poles"
        )
    xi_std = float(max(candidates))
    ratio = xi * np.abs(f) / 2.0
    return ParabolaFit(
        xi_s=xi,
        xi_std_s=xi_std,
        xi_rad_s=xi / TWO_PI,
        xi_rad_std_s=xi_std / TWO_PI,
        weighting=weighting,
        n_poles=int(f.size),
        residual_rms_hz=float(np.sqrt(np.mean(resid**2))),
        xi_over_xi_c=tuple(float(r) for r in ratio),
        quality_factors=tuple(float(q) for q in f.real / (2.0 * np.abs(f.imag))),
        weakly_damped=bool(np.all(ratio < WEAK_DAMPING_RATIO)),
    )


def _pole_std_hz(pole_std_rad_s, n):
    if pole_std_rad_s is None:
        return None
    sd = np.asarray(pole_std_rad_s, dtype=complex).ravel() / TWO_PI
    if sd.size != n or not np.all(np.isfinite(sd)) or np.any(sd.imag <= 0):
        raise FitError(
            "pole_std_rad_s must give a finite, positive std(Im) for every pole; "
            "use weighting='residue' for poles without an uncertainty"
        )
    return sd


def _effective_variance(sd_hz, f_hz, xi):
    # Var(y - xi x) with y = -Im f, x = (Re f)^2/2, first order in the pole errors.
    return sd_hz.imag**2 + (xi * f_hz.real * sd_hz.real) ** 2


def circle_cost(radius_hz, poles_hz, weights):
    """Paper Eq. (cost_function), ``chi(R) = sum_n |A_n| r_n^2 [theta_n - theta(r_n; R)]^2``.

    Parameters
    ----------
    radius_hz : float
        Circle radius ``R = 1/xi`` in Hz, at least ``max(r_n)/2``.
    poles_hz : ndarray of complex
        Poles ``f_n = r_n exp(i theta_n)`` in Hz.
    weights : ndarray of float
        ``|A_n|`` (kg rad/s).

    Returns
    -------
    float
        ``chi(R)`` with ``theta(r; R) = -arcsin(r / 2R)``.
    """
    r = np.abs(poles_hz)
    theta = np.angle(poles_hz)
    model = -np.arcsin(np.clip(r / (2.0 * radius_hz), 0.0, 1.0))
    return float(np.sum(weights * r**2 * (theta - model) ** 2))


def circle_fit(poles_rad_s, residues):
    """Fit the circle of paper Eq. (circle_plot) by minimising Eq. (cost_function), in Hz.

    The cost is minimised over ``log R`` on ``R >= max(r_n)/2`` (the circle must reach the
    farthest pole); the band is where ``chi(R) <= 2 chi_min``, as the paper's dashed curves.

    Parameters
    ----------
    poles_rad_s : array_like of complex
        Poles in rad/s (``Re > 0``, ``Im < 0``); converted to Hz.
    residues : array_like of complex
        Residues ``A_n`` in kg rad/s; ``|A_n|`` weight the cost.

    Returns
    -------
    CircleFit

    Raises
    ------
    FitError
        Invalid poles or residues, or a cost with no interior minimum.
    """
    f = _poles_in_hz(poles_rad_s)
    w = np.abs(np.asarray(residues, dtype=complex).ravel())
    if w.shape != f.shape or not np.all(np.isfinite(w)) or np.all(w == 0):
        raise FitError("circle_fit needs one finite residue per pole, not all zero")
    r = np.abs(f)
    r_min = float(r.max()) / 2.0
    # theta ~ -r/(2R) for weak damping: the per-pole estimates bracket the optimum.
    guesses = r / (2.0 * np.sin(np.clip(-np.angle(f), 1e-12, np.pi / 2)))
    lo = np.log(r_min)
    hi = np.log(max(float(guesses.max()), r_min) * 1e3)
    grid = np.linspace(lo, hi, 400)
    costs = np.array([circle_cost(np.exp(g), f, w) for g in grid])
    k = int(np.argmin(costs))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    best = minimize_scalar(lambda g: circle_cost(np.exp(g), f, w), bounds=(a, b), method="bounded",
                           options={"xatol": 1e-10})
    g_best = float(best.x) if best.fun <= costs[k] else float(grid[k])
    chi_min = circle_cost(np.exp(g_best), f, w)
    if k == grid.size - 1:
        raise FitError("the circle cost keeps falling towards infinite radius: the poles show no damping trend")

    def excess(g):
        return circle_cost(np.exp(g), f, w) - 2.0 * chi_min

    if chi_min == 0.0:
        band = (np.exp(g_best), np.exp(g_best))
    else:
        r_low = np.exp(brentq(excess, lo, g_best)) if excess(lo) > 0 else r_min
        top = g_best
        while excess(top) <= 0 and top < g_best + 60.0:
            top += 1.0
        r_high = np.exp(brentq(excess, g_best, top)) if excess(top) > 0 else np.inf
        band = (float(r_low), float(r_high))
    radius = float(np.exp(g_best))
    return CircleFit(
        radius_hz=radius,
        radius_band_hz=band,
        xi_s=1.0 / radius,
        xi_band_s=(1.0 / band[1], 1.0 / band[0]),
        chi_min=float(chi_min),
        frequency_unit="Hz",
        n_poles=int(f.size),
    )
