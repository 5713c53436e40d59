"""Printed summary and JSON report of a :class:`~analysis.command.CampaignAnalysis`.

The JSON object (``to_json``) is a public contract::

    {"format": "effmass-analysis", "version": 2, "method": ...,
     "damping_model": "free" | "proportional", "hidden_modes": bool, "units": {...},
     "runs": [{"source", "stress_pa", "static_mass_kg", "branch",      # "load" | "unload" | null
               "omega_star": {"re", "im", "re_std", "im_std"},           # rad/s
               "poles": [{"re", "im", "re_std", "im_std",                # rad/s
                          "residue_re", "residue_im", "residue_re_std", "residue_im_std"}],  # kg rad/s
               "f_star_hz", "abs_omega_star_rad_s", "abs_omega_star_std_rad_s", "quality_factor",
               "damping": {...} | null, "circle": {...} | null,
               "incomplete": {"completed_points", "planned_points", "status"} | null,
               "residual_over_scatter", "unexplained": bool, ...}],
     "failed": [{"source", "error"}],
     "scaling": {"omega_prime", "omega_prime_std", "r2", ...,
                 "reversibility": {"load", "unload", "difference", ...} | null} | null,
     "notes": [...]}

Poles follow the convention ``M = sum_n A_n/(omega - omega_n) - conj(A_n)/(omega + conj(omega_n))``
with ``Im omega_n < 0``; only the positive-frequency member of each mirrored pair is listed.
Non-finite numbers are written as ``null``; the result always passes ``json.dumps(...,
allow_nan=False)``.
"""

from __future__ import annotations

import json
import math

import numpy as np

from effmass.analysis.scaling import DELTA_MEAN_FIELD, THEORY_ROWS

FORMAT = "effmass-analysis"
VERSION = 2
TWO_PI = 2.0 * np.pi
TABLE_KEYS = ("material", "size", "shape", "damping")

UNITS = {
    "stress_pa": "Pa",
    "static_mass_kg": "kg",
    "omega": "rad/s (exp(-i omega t) convention, Im < 0 for damped modes)",
    "residue": "kg rad/s",
    "f_star_hz": "Hz",
    "xi_s": "s, frequencies in Hz: Im f = -(xi/2) (Re f)^2",
    "xi_rad_s": "s, frequencies in rad/s: Im omega = -(xi_rad/2) (Re omega)^2",
    "radius_hz": "Hz",
    "prefactor_khz": "kHz at sigma = stress_reference_pa",
}


def _number(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _clean(value):
    """JSON-safe copy: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _number(value)
    if isinstance(value, (complex, np.complexfloating)):
        return {"re": _number(value.real), "im": _number(value.imag)}
    if value is None or isinstance(value, str):
        return value
    return str(value)


def _pole(p, sd):
    return {"re": p.real, "im": p.imag, "re_std": sd.real, "im_std": sd.imag}


def _fields(obj, names):
    return None if obj is None else {name: getattr(obj, name) for name in names}


_PARABOLA = ("xi_s", "xi_std_s", "xi_rad_s", "xi_rad_std_s", "weighting", "n_poles", "residual_rms_hz",
             "xi_over_xi_c", "quality_factors", "weakly_damped")
_CIRCLE = ("radius_hz", "radius_band_hz", "xi_s", "xi_band_s", "chi_min", "frequency_unit", "n_poles")
_POWER = ("omega_prime", "omega_prime_std", "prefactor_khz", "prefactor_std_khz", "r2", "n_points",
          "stress_reference_pa", "normalised_by_shear_modulus", "error_source")
_EXPONENTS = ("alpha", "alpha_std", "omega", "omega_std", "delta", "delta_std", "delta_deviation_sigmas")
_COLLAPSE = ("spread_scaled", "spread_raw", "ratio", "n_curves", "x_range")


def incompleteness(spectrum):
    """``{"completed_points", "planned_points", "status"}`` of a spectrum read from a run
    file that did not measure its whole plan (its metadata say so), else None."""
    meta = spectrum.metadata
    if "planned_points" not in meta:
        return None  # a text spectrum: NaN rows mark its missing points
    done, planned = int(meta.get("completed_points", 0)), int(meta["planned_points"])
    status = str(meta.get("status", ""))
    if done >= planned and status in ("completed", ""):
        return None
    return {"completed_points": done, "planned_points": planned, "status": status}


def _run_json(run):
    fit = run.fit
    poles = [
        {**_pole(p, sd), "residue_re": a.real, "residue_im": a.imag, "residue_re_std": asd.real,
         "residue_im_std": asd.imag}
        for p, sd, a, asd in zip(fit.poles, fit.pole_std, fit.residues, fit.residue_std)
    ]
    second = None
    if run.second_mode_index is not None:
        k = run.second_mode_index
        second = _pole(fit.poles[k], fit.pole_std[k])
    return {
        "source": run.spectrum.source,
        "stress_pa": run.spectrum.stress_pa,
        "static_mass_kg": run.spectrum.static_mass_kg,
        "branch": None if run.spectrum.branch is None else run.spectrum.branch.value,
        "metadata": run.spectrum.metadata,
        "omega_star": _pole(fit.omega_star, fit.omega_star_std),
        "abs_omega_star_rad_s": fit.abs_omega_star,
        "abs_omega_star_std_rad_s": fit.abs_omega_star_std,
        "f_star_hz": fit.f_star_hz,
        "f_star_std_hz": fit.abs_omega_star_std / TWO_PI,
        "quality_factor": run.quality_factor,
        "n_poles": int(fit.poles.size),
        "poles": poles,
        "second_mode": second,
        "rms_residual_kg": fit.rms_residual,
        "chi2_reduced": fit.chi2_reduced,
        "noise_sigma_kg": fit.noise_sigma,
        "method": fit.method,
        "damping": _fields(run.parabola, _PARABOLA),
        "circle": _fields(run.circle, _CIRCLE),
        "incomplete": incompleteness(run.spectrum),
        "residual_over_scatter": run.residual_ratio,
        "unexplained": run.unexplained,
        "notes": list(fit.notes) + list(run.notes),
    }


def _scaling_json(scaling):
    if scaling is None:
        return None
    out = dict(_fields(scaling.characteristic, _POWER))
    out["delta_mean_field"] = DELTA_MEAN_FIELD
    if scaling.exponents is not None:
        out.update(_fields(scaling.exponents, _EXPONENTS))
    second = _fields(scaling.second_mode, _POWER)
    if second is not None and scaling.second_mode_exponents is not None:
        second.update(_fields(scaling.second_mode_exponents, _EXPONENTS))
    out["second_mode"] = second
    out["collapse"] = _fields(scaling.collapse, _COLLAPSE)
    rev = scaling.reversibility
    out["reversibility"] = None if rev is None else {
        "load": _fields(rev.load, _POWER),
        "unload": _fields(rev.unload, _POWER),
        "difference": rev.difference,
        "difference_std": rev.difference_std,
        "difference_sigmas": rev.difference_sigmas,
    }
    out["runs_used"] = list(scaling.runs_used)
    out["notes"] = list(scaling.notes)
    return out


def to_json(analysis):
    """The JSON report of a campaign analysis (contract in the module docstring).

    Parameters
    ----------
    analysis : analysis.command.CampaignAnalysis

    Returns
    -------
    dict
        JSON-serialisable (checked with ``allow_nan=False``); NaN and infinities are ``None``.
    """
    report = _clean({
        "format": FORMAT,
        "version": VERSION,
        "method": analysis.method,
        "damping_model": analysis.damping_model,
        "hidden_modes": analysis.hidden_modes,
        "press_alpha": analysis.press_alpha,
        "press_alpha_std": analysis.press_alpha_std,
        "units": UNITS,
        "runs": [_run_json(run) for run in analysis.runs],
        "failed": [{"source": src, "error": why} for src, why in analysis.failed],
        "scaling": _scaling_json(analysis.scaling),
        "notes": list(analysis.notes),
    })
    json.dumps(report, allow_nan=False)
    return report


def _pm(value, std, fmt):
    if value is None or not math.isfinite(value):
        return "-"
    if std is None or not math.isfinite(std):
        return format(value, fmt)
    if fmt.endswith("f") and 0 < std < 10.0 ** -int(fmt[1:-1]):
        # Keep two significant digits of a small error instead of printing "+- 0.000".
        digits = min(12, 1 - math.floor(math.log10(std)))
        fmt = f".{digits}f"
    return f"{format(value, fmt)} +- {format(std, fmt)}"


def _meta(analysis, key):
    values = {str(r.spectrum.metadata.get(key, "")).strip() for r in analysis.runs} - {""}
    return "/".join(sorted(values)) or "-"


def summary_table(analysis):
    """A text summary shaped like the paper's Table, then one line per run.

    Parameters
    ----------
    analysis : analysis.command.CampaignAnalysis

    Returns
    -------
    str
        Table rows (material, size, shape, damping, Omega', alpha, Omega, delta) for the
        campaign and the theory rows, the load/unload comparison when there is one, then per
        run: source, stress in kPa, branch of the stress path, ``|f*|`` in Hz
        with its error, ``Q`` of ``omega*``, number of poles and ``xi`` (Hz reading).
    """
    head = ("Material", "Size", "Shape", "Damping", "Omega'", "alpha", "Omega = alpha Omega'", "delta")
    sc = analysis.scaling
    ex = sc.exponents if sc is not None else None
    if sc is None:
        measured = ["-"] * 4
    else:
        measured = [
            _pm(sc.characteristic.omega_prime, sc.characteristic.omega_prime_std, ".3f"),
            _pm(analysis.press_alpha, analysis.press_alpha_std, ".3f"),
            _pm(ex.omega, ex.omega_std, ".3f") if ex else "-",
            _pm(ex.delta, ex.delta_std, ".3f") if ex else "-",
        ]
    rows = [head, tuple(_meta(analysis, k) for k in TABLE_KEYS) + tuple(measured)]
    for name, op, alpha, om, delta in THEORY_ROWS:
        rows.append((name, "--", "sphere", "--", f"{op:g}", f"{alpha:g}", f"{om:g}", f"{delta:g}"))
    lines = _columns(rows)
    if sc is not None:
        ch = sc.characteristic
        unit = "sigma/G_g" if ch.normalised_by_shear_modulus else "sigma in kPa"
        lines.append(
            f"|f*| = ({_pm(ch.prefactor_khz, ch.prefactor_std_khz, '.3f')}) kHz * ({unit})^Omega', "
            f"R^2 = {ch.r2:.4f}, {ch.n_points} runs"
        )
        if ex is not None:
            lines.append(f"delta - delta_th(1/2) = {ex.delta - DELTA_MEAN_FIELD:+.3f} "
                         f"({ex.delta_deviation_sigmas:+.1f} sigma)")
        if sc.second_mode is not None:
            sm = sc.second_mode
            lines.append(f"second mode: Omega' = {_pm(sm.omega_prime, sm.omega_prime_std, '.3f')} ({sm.n_points} runs)")
        if sc.collapse is not None:
            lines.append(
                f"collapse spread vs omega/|omega*|: {sc.collapse.spread_scaled:.3g} "
                f"(raw frequency axis {sc.collapse.spread_raw:.3g})"
            )
        if sc.reversibility is not None:
            rv = sc.reversibility
            lines.append(
                f"load/unload: Omega' {_pm(rv.load.omega_prime, rv.load.omega_prime_std, '.3f')} / "
                f"{_pm(rv.unload.omega_prime, rv.unload.omega_prime_std, '.3f')}, "
                f"difference {_pm(rv.difference, rv.difference_std, '.3f')} ({rv.difference_sigmas:.1f} sigma)"
            )
    lines.append("")
    per_run = [("run", "stress [kPa]", "branch", "|f*| [Hz]", "Q", "poles", "xi [s] (Hz reading)")]
    for run in analysis.runs:
        fit = run.fit
        stress = run.spectrum.stress_pa
        pb = run.parabola
        per_run.append((
            run.spectrum.source or "-",
            "-" if stress is None else f"{stress / 1e3:.4g}",
            "-" if run.spectrum.branch is None else run.spectrum.branch.value,
            _pm(fit.f_star_hz, fit.abs_omega_star_std / TWO_PI, ".1f"),
            f"{run.quality_factor:.2f}",
            str(fit.poles.size),
            _pm(pb.xi_s, pb.xi_std_s, ".3g") if pb else "-",
        ))
    for src, why in analysis.failed:
        per_run.append((src or "-", "failed", "", why, "", "", ""))
    lines.extend(_columns(per_run))
    for run in analysis.runs:
        if run.unexplained:
            lines.append(f"WARNING: {run.spectrum.source}: the fit leaves a residual "
                         f"{run.residual_ratio:.3g} times the data's scatter; structure the model "
                         "does not explain: do not use these poles as they stand")
        gap = incompleteness(run.spectrum)
        if gap is not None:
            lines.append(f"WARNING: {run.spectrum.source} is incomplete ({gap['completed_points']} of "
                         f"{gap['planned_points']} points, {gap['status'] or 'no status'}): its poles "
                         "come from part of the band only")
    return "\n".join(lines) + "\n"


def _columns(rows):
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    out = []
    for k, row in enumerate(rows):
        out.append(" | ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip())
        if k == 0:
            out.append("-+-".join("-" * w for w in widths))
    return out
