"""Stress-displacement calibration of the sample in its cup on a press (paper Sec. and Fig. Fvd).

A load/unload cycle (travel ``x`` down positive, force ``F`` compressive positive) becomes
stress ``sigma = F / (pi d^2 / 4)`` on the cup's inner area (d = 2.54 cm). Each branch is
fitted with the power law of paper Eq. (hertzNL),

    sigma = c (x - x0)^alpha,

with its own origin ``x0`` (first contact on load, loss of contact on unload, where the
residual set of the sample shows). The exponent does not depend on whether strain
``eps = (x - x0) / h`` or displacement is used, only the prefactor does; both are stored.
``alpha`` is the mean of the two branches (as the paper averages load and unload).

Displacements of the maps are counted from the load branch's first contact, the origin of
the cap turns (:mod:`app.calibration.cap`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import least_squares

from effmass.app.errors import CalibrationError
from effmass.app.records import CalibrationRecord
from effmass.common.checks import positive
from effmass.common.stress_path import LoadBranch

CUP_INNER_DIAMETER_M = 0.0254
MIN_BRANCH_POINTS = 8
MAP_NODES = 40


@dataclass(frozen=True)
class PressCycle:
    """One press cycle: travel ``displacement_m`` (down positive) and ``force_n`` (compression).

    Parameters
    ----------
    displacement_m, force_n : array_like, shape (n,)
        Samples in time order; the cycle's turning point is its largest displacement.
    source : str
        Where the cycle was recorded (press identity, CSV path).
    """

    displacement_m: np.ndarray
    force_n: np.ndarray
    source: str = ""

    def __post_init__(self):
        x = np.array(self.displacement_m, dtype=float)
        force = np.array(self.force_n, dtype=float)
        if x.ndim != 1 or x.shape != force.shape:
            raise CalibrationError(f"press curve: displacement ({x.shape}) and force "
                                   f"({force.shape}) must be 1-D of equal length")
        bad = ~(np.isfinite(x) & np.isfinite(force))
        if bad.any():
            raise CalibrationError(f"press curve {self.source!r} has {int(bad.sum())} non-finite "
                                   "samples; remove them or repeat the press run")
        if x.size < 2 * MIN_BRANCH_POINTS:
            raise CalibrationError(f"press curve {self.source!r} has {x.size} samples; record at "
                                   f"least {2 * MIN_BRANCH_POINTS} over a load and unload cycle")
        for arr in (x, force):
            arr.setflags(write=False)
        object.__setattr__(self, "displacement_m", x)
        object.__setattr__(self, "force_n", force)

    @classmethod
    def oriented(cls, displacement_m, force_n, source: str = "") -> PressCycle:
        """A curve in this module's convention from readings of any sign convention.

        The sample of largest ``|force|`` is the turning point: force is made positive
        there, and travel positive from the first sample towards it.
        """
        x = np.asarray(displacement_m, dtype=float)
        force = np.asarray(force_n, dtype=float)
        if x.ndim != 1 or x.shape != force.shape or x.size == 0:
            raise CalibrationError(f"press readings {source!r}: displacement and force must "
                                   "be 1-D of equal, non-zero length")
        turn = int(np.argmax(np.abs(np.nan_to_num(force))))
        force_sign = -1.0 if force[turn] < 0 else 1.0
        travel_sign = -1.0 if x[turn] < x[0] else 1.0
        return cls(travel_sign * (x - x[0]), force_sign * force, source)


@dataclass(frozen=True)
class PowerLawFit:
    """``sigma = prefactor (x - origin_m)^alpha`` on one branch, displacement in m, sigma in Pa."""

    alpha: float
    alpha_std: float
    prefactor: float
    origin_m: float
    n_points: int
    rms_log_residual: float


def _fit_branch(x: np.ndarray, stress: np.ndarray, floor_fraction: float, name: str) -> PowerLawFit:
    peak = stress.max()
    # Cut by displacement, not sample by sample: dropping only the samples whose noise
    # pushed them below the floor would bias the low end of the fit upwards.
    x_cut = x[stress >= floor_fraction * peak].min()
    use = x >= x_cut
    xs, ss = x[use], stress[use]
    if xs.size < MIN_BRANCH_POINTS:
        raise CalibrationError(f"the {name} branch has {xs.size} samples above "
                               f"{floor_fraction:.0%} of its peak stress; record more samples "
                               "(slower press speed or a higher force limit)")
    x_first = xs.min()
    span = xs.max() - x_first
    if span <= 0:
        raise CalibrationError(f"the {name} branch does not move (displacement span 0); "
                               "check the press travel reading")

    # Parametrise the origin by its gap below the first fitted sample, so it stays below.
    # Residuals in stress (not log stress): the gauge's noise is additive, so the samples
    # near contact must not weigh as much as those at the peak.
    def residual(p):
        log_c, alpha, log_gap = p
        model = np.exp(log_c + alpha * np.log(xs - x_first + np.exp(log_gap)))
        return (model - ss) / peak

    guess_gap = 0.05 * span
    slope = np.polyfit(np.log(xs - x_first + guess_gap), np.log(ss), 1)
    start = np.array([slope[1], slope[0], math.log(guess_gap)])
    fit = least_squares(residual, start, method="lm")
    dof = xs.size - 3
    r = fit.fun
    s2 = float(r @ r) / max(dof, 1)
    log_residual = np.log(ss + r * peak) - np.log(ss)
    try:
        cov = np.linalg.inv(fit.jac.T @ fit.jac) * s2
    except np.linalg.LinAlgError:
        raise CalibrationError(f"the {name} branch does not determine a power law (singular "
                               "fit); record a wider stress range") from None
    log_c, alpha, log_gap = fit.x
    if not (np.isfinite(alpha) and alpha > 0):
        raise CalibrationError(f"the {name} branch gives exponent {alpha!r}; the curve is not a "
                               "compression power law, check force and travel signs")
    return PowerLawFit(alpha=float(alpha), alpha_std=float(math.sqrt(cov[1, 1])),
                       prefactor=float(math.exp(log_c)), origin_m=float(x_first - math.exp(log_gap)),
                       n_points=int(xs.size),
                       rms_log_residual=float(np.sqrt(np.mean(log_residual**2))))


def _monotone_map(x: np.ndarray, stress: np.ndarray, origin: float) -> tuple[np.ndarray, np.ndarray]:
    """Bin-averaged, non-decreasing (x, sigma) nodes from ``origin`` (sigma = 0) upwards.

    The bins widen geometrically from the origin: the lowest stresses of a campaign sit a few
    tens of um past first contact (0.5 % of the travel), where a power law bends most.
    """
    keep = x > origin
    x, stress = x[keep], stress[keep]
    span = x.max() - origin
    edges = origin + np.concatenate([[0.0], np.geomspace(span * 1e-4, span, MAP_NODES)])
    which = np.clip(np.digitize(x, edges) - 1, 0, MAP_NODES - 1)
    counts = np.bincount(which, minlength=MAP_NODES)
    filled = counts > 0
    xm = np.bincount(which, x, MAP_NODES)[filled] / counts[filled]
    sm = np.bincount(which, stress, MAP_NODES)[filled] / counts[filled]
    # Noise can make neighbouring bins step down; the physical branch does not.
    sm = np.maximum.accumulate(np.maximum(sm, 0.0))
    # Extend the last bin's mean to the largest displacement reached (under half a bin away).
    top = x.max()
    slope = (sm[-1] - sm[-2]) / (xm[-1] - xm[-2])
    s_top = sm[-1] + max(slope, 0.0) * (top - xm[-1])
    return np.concatenate([[origin], xm[:-1], [top]]), np.concatenate([[0.0], sm[:-1], [s_top]])


@dataclass(frozen=True)
class PressCalibration:
    """Stress of the sample as a function of displacement from first contact, per branch.

    Build it with :func:`calibrate_press` or :meth:`from_record`; ``record`` is what run
    files and campaigns store.
    """

    record: CalibrationRecord

    @property
    def alpha(self) -> float:
        """Exponent of paper Eq. (hertzNL), mean of load and unload."""
        return self.record.number("alpha")

    @property
    def alpha_std(self) -> float:
        return self.record.number("alpha_std")

    def branch_range_m(self, branch: LoadBranch) -> tuple[float, float]:
        """Displacements from first contact (m) the ``branch`` map covers."""
        x = self.record.array(f"{_branch(branch)}_displacement_m")
        return float(x[0]), float(x[-1])

    def stress_at(self, displacement_m, branch: LoadBranch = LoadBranch.LOAD) -> np.ndarray:
        """Stress in Pa at displacements (m) from first contact on the ``branch`` map.

        On the unload branch, displacements below the loss of contact give 0 Pa. Anything
        outside ``[0, largest calibrated displacement]`` raises CalibrationError.
        """
        name = _branch(branch)
        x = np.asarray(displacement_m, dtype=float)
        nodes_x = self.record.array(f"{name}_displacement_m")
        nodes_s = self.record.array(f"{name}_stress_pa")
        top = float(self.record.array("load_displacement_m")[-1])
        if not np.all(np.isfinite(x)) or np.any(x < 0) or np.any(x > top * (1 + 1e-9)):
            raise CalibrationError(
                f"displacement {np.atleast_1d(x).tolist()} m is outside the press calibration "
                f"(0 to {top * 1e3:.3f} mm from first contact); stay within it or recalibrate "
                "the press to a larger travel")
        stress = PchipInterpolator(nodes_x, nodes_s, extrapolate=False)(np.clip(x, nodes_x[0], None))
        return np.where(x < nodes_x[0], 0.0, stress)

    @classmethod
    def from_record(cls, record: CalibrationRecord) -> PressCalibration:
        if record.kind != "press":
            raise CalibrationError(f"calibration {record.id} is a {record.kind} record, "
                                   "not a press calibration")
        for name in (branch.value for branch in LoadBranch):
            x = record.array(f"{name}_displacement_m")
            if x.size < 2 or np.any(np.diff(x) <= 0):
                raise CalibrationError(f"press calibration {record.id}: the {name} map is not "
                                       "increasing in displacement; redo the calibration")
        record.number("alpha")
        return cls(record)


def _branch(branch: LoadBranch) -> str:
    """The record's name of ``branch``'s map (``load_...``, ``unload_...``)."""
    if not isinstance(branch, LoadBranch):
        raise CalibrationError(f"stress branch {branch!r}; use LoadBranch.LOAD or LoadBranch.UNLOAD")
    return branch.value


def calibrate_press(curve: PressCycle, cup_inner_diameter_m: float = CUP_INNER_DIAMETER_M,
                    sample_height_m: float | None = None,
                    fit_floor_fraction: float = 0.05) -> PressCalibration:
    """Fit the stress-displacement power law and build the load and unload maps.

    Parameters
    ----------
    curve : PressCycle
        One load/unload cycle of the sample in its cup.
    cup_inner_diameter_m : float
        Diameter of the area the force acts on, m (paper: 2.54 cm).
    sample_height_m : float, optional
        Height of the sample at first contact, m; if given, the strain prefactor
        ``sigma = c_eps eps^alpha`` is stored too.
    fit_floor_fraction : float
        Samples below this fraction of a branch's peak stress are left out of its fit
        (contact noise); the maps use every sample.

    Returns
    -------
    PressCalibration
        With ``alpha`` (mean of branches) and its standard error
        ``sqrt(s_load^2 + s_unload^2) / 2``.
    """
    positive(cup_inner_diameter_m, "cup_inner_diameter_m", CalibrationError, unit="m")
    if sample_height_m is not None:
        positive(sample_height_m, "sample_height_m", CalibrationError, unit="m", hint="or None if unknown")
    if not 0 < fit_floor_fraction < 1:
        raise CalibrationError(f"fit_floor_fraction = {fit_floor_fraction!r} must be in (0, 1)")
    area = math.pi * cup_inner_diameter_m**2 / 4.0
    x, stress = curve.displacement_m, curve.force_n / area
    turn = int(np.argmax(x))
    if turn < MIN_BRANCH_POINTS or x.size - turn <= MIN_BRANCH_POINTS:
        raise CalibrationError(f"press curve {curve.source!r} turns at sample {turn} of {x.size}; "
                               "record both a load and an unload branch")
    load = _fit_branch(x[: turn + 1], stress[: turn + 1], fit_floor_fraction, "load")
    unload = _fit_branch(x[turn:], stress[turn:], fit_floor_fraction, "unload")
    contact = load.origin_m
    load_x, load_s = _monotone_map(x[: turn + 1] - contact, stress[: turn + 1], 0.0)
    unload_x, unload_s = _monotone_map(x[turn:] - contact, stress[turn:],
                                       max(unload.origin_m - contact, 0.0))
    alpha = 0.5 * (load.alpha + unload.alpha)
    alpha_std = 0.5 * math.hypot(load.alpha_std, unload.alpha_std)
    height = math.nan if sample_height_m is None else sample_height_m
    values = {
        "alpha": alpha, "alpha_std": alpha_std,
        "alpha_load": load.alpha, "alpha_load_std": load.alpha_std,
        "alpha_unload": unload.alpha, "alpha_unload_std": unload.alpha_std,
        "prefactor_load": load.prefactor, "prefactor_unload": unload.prefactor,
        "prefactor_strain_load": load.prefactor * height**load.alpha,
        "contact_m": contact, "unload_origin_m": unload.origin_m,
        "cup_inner_diameter_m": cup_inner_diameter_m, "sample_height_m": height,
        "rms_log_residual_load": load.rms_log_residual,
        "rms_log_residual_unload": unload.rms_log_residual,
        "load_displacement_m": load_x, "load_stress_pa": load_s,
        "unload_displacement_m": unload_x, "unload_stress_pa": unload_s,
        "raw_displacement_m": x, "raw_force_n": curve.force_n,
    }
    units = {k: "1" for k in values}
    units.update({k: "m" for k in values if k.endswith("_m")})
    units.update({"load_stress_pa": "Pa", "unload_stress_pa": "Pa", "raw_force_n": "N",
                  "prefactor_load": "Pa m^-alpha_load", "prefactor_unload": "Pa m^-alpha_unload",
                  "prefactor_strain_load": "Pa"})
    return PressCalibration(CalibrationRecord(kind="press", values=values, units=units,
                                              source=curve.source))
