"""The analysis of stored runs drawn like the paper's figures, for the window and for files.

Each ``*_figure`` function takes an :class:`analysis.command.CampaignAnalysis` (made by the
same :func:`analysis.command.analyze` as ``effmass analyze``) and returns a
``pg.GraphicsLayoutWidget``; :data:`FIGURES` lists them by name. Frequencies are shown in Hz
(poles ``f_n = omega_n / 2 pi``), stresses in Pa, masses in kg.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg

from effmass.app.gui.sweep_plots import plain_axes, stress_colour
from effmass.common.stress_path import LoadBranch

_TWO_PI = 2 * np.pi
_BACKGROUND = "#101010"
_MODEL = pg.mkPen("#ffffff", width=1.5, style=pg.QtCore.Qt.PenStyle.DashLine)


def _layout() -> pg.GraphicsLayoutWidget:
    widget = pg.GraphicsLayoutWidget()
    widget.setBackground(_BACKGROUND)
    widget.resize(1200, 800)
    return widget


def by_stress(analysis):
    return sorted(analysis.runs, key=lambda r: r.spectrum.stress_pa or 0.0)


def run_label(run) -> str:
    branch = "" if run.spectrum.branch in (None, LoadBranch.LOAD) else " unload"
    return f"{run.spectrum.stress_pa / 1e3:.0f} kPa{branch}"


def _legend(widget, row: int, col: int = 0, colspan: int = 1) -> pg.LegendItem:
    legend = pg.LegendItem(colCount=7)
    widget.addItem(legend, row=row, col=col, colspan=colspan)
    return legend


def spectra_figure(analysis, selected=None) -> pg.GraphicsLayoutWidget:
    """M1 and M2 against f for every run, coloured by stress (paper Fig. experiment a-b)."""
    widget = _layout()
    _real_over_imaginary(widget, 0, analysis, ("M1 (kg)", "M2 (kg)"), "frequency (Hz)",
                         lambda run: (run.spectrum.f_hz, run.spectrum.mass))
    return widget


def _real_over_imaginary(widget, row, analysis, y_labels, x_label, curve) -> None:
    """Two x-linked plots from ``row``, real part over imaginary, one pen per run by stress.

    ``curve(run)`` gives the run's x values and complex y values.
    """
    top = widget.addPlot(row=row, col=0)
    bottom = widget.addPlot(row=row + 1, col=0)
    plain_axes(top, y_labels[0], x_label)
    plain_axes(bottom, y_labels[1], x_label)
    bottom.setXLink(top)
    legend = _legend(widget, row + 2)
    runs = by_stress(analysis)
    for k, run in enumerate(runs):
        x, y = curve(run)
        pen = pg.mkPen(stress_colour(k, len(runs)), width=1.5)
        legend.addItem(top.plot(x, y.real, pen=pen), run_label(run))
        bottom.plot(x, y.imag, pen=pen)


def fit_figure(analysis, selected=None) -> pg.GraphicsLayoutWidget:
    """One run's data with the fitted pole model over it, and the remainder (data - model)."""
    widget = _layout()
    runs = by_stress(analysis)
    run = selected if selected is not None else runs[0]
    fit, s = run.fit, run.spectrum
    title = (f"{run_label(run)}: f* = {fit.omega_star.real / _TWO_PI:.1f} "
             f"+- {fit.omega_star_std.real / _TWO_PI:.1f} Hz, Im f* = "
             f"{fit.omega_star.imag / _TWO_PI:.1f} +- {fit.omega_star_std.imag / _TWO_PI:.1f} Hz, "
             f"{fit.poles.size} poles, rms residual {fit.rms_residual:.2e} kg")
    widget.addLabel(title, row=0, col=0)
    m = widget.addPlot(row=1, col=0)
    rest = widget.addPlot(row=2, col=0)
    plain_axes(m, "M (kg)", "frequency (Hz)")
    plain_axes(rest, "data - model (kg)", "frequency (Hz)")
    rest.setXLink(m)
    legend = _legend(widget, 3)
    for part, colour, name in ((np.real, "#f0c040", "M1"), (np.imag, "#4cc0e8", "M2")):
        for curve in (m.plot(s.f_hz, part(s.mass), pen=pg.mkPen(colour, width=2), name=f"{name} data"),
                      m.plot(fit.f_hz, part(fit.reconstructed), pen=_MODEL, name=f"{name} model")):
            legend.addItem(curve, curve.name())
        rest.plot(fit.f_hz, part(fit.remainder), pen=pg.mkPen(colour))
    widget.ci.layout.setRowStretchFactor(1, 3)
    widget.ci.layout.setRowStretchFactor(2, 2)
    return widget


def poles_figure(analysis, selected=None) -> pg.GraphicsLayoutWidget:
    """Poles in the complex plane (Hz), symbol size proportional to |A_n|, every run coloured
    by stress, with the selected run's parabola (paper Eq. quadratic) and circle fits."""
    widget = _layout()
    plot = widget.addPlot(row=0, col=0)
    plain_axes(plot, "Im f_n (Hz)", "Re f_n (Hz)")
    legend = _legend(widget, 1)
    runs = by_stress(analysis)
    run = selected if selected is not None else runs[0]
    largest = max(float(np.max(np.abs(r.fit.residues))) for r in runs)
    for k, r in enumerate(runs):
        f = r.fit.poles / _TWO_PI
        size = 4 + 22 * np.abs(r.fit.residues) / largest
        colour = stress_colour(k, len(runs))
        item = pg.ScatterPlotItem(f.real, f.imag, size=size, pen=pg.mkPen(colour),
                                  brush=pg.mkBrush(colour.red(), colour.green(), colour.blue(), 90))
        plot.addItem(item)
        legend.addItem(item, run_label(r))
    top = float(max(np.max(r.fit.poles.real) for r in runs)) / _TWO_PI * 1.1
    re = np.linspace(0.0, top, 300)
    if run.parabola is not None:
        xi = run.parabola.xi_s
        legend.addItem(plot.plot(re, -(xi / 2) * re**2, pen=_MODEL),
                       f"parabola {run_label(run)}: xi = {xi:.2e} +- {run.parabola.xi_std_s:.1e} s")
    if run.circle is not None:
        radius = run.circle.radius_hz
        angle = np.linspace(-np.pi / 2, np.pi / 2, 300)
        circle = plot.plot(radius * np.cos(angle), -radius + radius * np.sin(angle),
                           pen=pg.mkPen("#c0ff80", width=1.5))
        legend.addItem(circle, f"circle {run_label(run)}: R = {radius:.3g} Hz")
    # The view frames the poles; the fitted curves run on beyond it.
    deepest = float(min(np.min(r.fit.poles.imag) for r in runs)) / _TWO_PI
    plot.setRange(xRange=(0.0, top), yRange=(1.15 * deepest, -0.05 * deepest))
    return widget


def _series(runs, pick):
    stress = np.array([r.spectrum.stress_pa for r in runs])
    values = [pick(r) for r in runs]
    keep = np.array([v is not None for v in values])
    f = np.array([abs(v[0]) / _TWO_PI if v is not None else np.nan for v in values])
    std = np.array([abs(v[1]) / _TWO_PI if v is not None else np.nan for v in values])
    return stress[keep], f[keep], std[keep]


def _star(run):
    return run.fit.omega_star, abs(run.fit.omega_star_std)


def _second(run):
    k = run.second_mode_index
    if k is None:
        return None
    return run.fit.poles[k], abs(complex(run.fit.pole_std[k]))


def _log_points(plot, stress, f, std, colour, name, legend):
    """|f| against stress on log-log axes with one-sigma error bars (drawn in log space)."""
    x, y = np.log10(stress), np.log10(f)
    err = np.log10(f + std) - y
    plot.addItem(pg.ErrorBarItem(x=x, y=y, top=err, bottom=np.log10(f) - np.log10(
        np.maximum(f - std, f * 1e-3)), pen=pg.mkPen(colour)))
    legend.addItem(plot.plot(x, y, pen=None, symbol="o", symbolBrush=colour, symbolSize=8), name)


def _log_fit(plot, law, stress, colour, name, legend):
    s = np.geomspace(stress.min(), stress.max(), 50)
    legend.addItem(plot.plot(np.log10(s), np.log10(law.predict_hz(s)),
                             pen=pg.mkPen(colour, width=1.5, style=pg.QtCore.Qt.PenStyle.DashLine)),
                   f"{name}: Omega' = {law.omega_prime:.4f} +- {law.omega_prime_std:.4f}")


def _log_axes(plot, left: str) -> None:
    plain_axes(plot, f"log10 {left}", "log10 stress (Pa)")


def exponents_text(analysis) -> str:
    """The paper's Table row of this campaign: Omega', alpha, Omega, delta with errors."""
    sc = analysis.scaling
    if sc is None:
        return "no stress scaling (fewer than two stresses)"
    ch = sc.characteristic
    rows = [f"Omega' = {ch.omega_prime:.4f} +- {ch.omega_prime_std:.4f}  (r2 {ch.r2:.4f}, "
            f"{ch.n_points} runs)"]
    ex = sc.exponents
    if ex is not None:
        rows.append(f"alpha = {ex.alpha:.4f} +- {ex.alpha_std:.4f}   Omega = {ex.omega:.4f} +- "
                    f"{ex.omega_std:.4f}   delta = {ex.delta:.4f} +- {ex.delta_std:.4f}")
    else:
        rows.append("alpha, Omega, delta: no press calibration given")
    if sc.second_mode is not None:
        rows.append(f"second mode Omega' = {sc.second_mode.omega_prime:.4f} +- "
                    f"{sc.second_mode.omega_prime_std:.4f}")
    return "   |   ".join(rows)


def scaling_figure(analysis, selected=None) -> pg.GraphicsLayoutWidget:
    """|f*| (and the second mode) against stress, log-log, with the power-law fits and the
    exponents table (paper Fig. scaling and the Table)."""
    widget = _layout()
    widget.addLabel(exponents_text(analysis), row=0, col=0)
    plot = widget.addPlot(row=1, col=0)
    _log_axes(plot, "|f| (Hz)")
    legend = _legend(widget, 2)
    runs = list(by_stress(analysis))
    stress, f, std = _series(runs, _star)
    _log_points(plot, stress, f, std, "#f0c040", "|f*|", legend)
    sc = analysis.scaling
    if sc is not None:
        _log_fit(plot, sc.characteristic, stress, "#f0c040", "|f*| fit", legend)
    stress2, f2, std2 = _series(runs, _second)
    if stress2.size:
        _log_points(plot, stress2, f2, std2, "#4cc0e8", "|f2| (second mode)", legend)
        if sc is not None and sc.second_mode is not None:
            _log_fit(plot, sc.second_mode, stress2, "#4cc0e8", "|f2| fit", legend)
    return widget


def collapse_figure(analysis, selected=None) -> pg.GraphicsLayoutWidget:
    """M/M0 against omega/|omega*| for every run (paper Fig. experiment c-d)."""
    widget = _layout()
    sc = analysis.scaling
    note = (f"spread scaled / raw = {sc.collapse.ratio:.3f}" if sc is not None and
            sc.collapse is not None else "no collapse metric (fewer than two stresses)")
    widget.addLabel(note, row=0, col=0)
    _real_over_imaginary(widget, 1, analysis, ("M1/M0 (1)", "M2/M0 (1)"), "omega/|omega*| (1)",
                         lambda run: (_TWO_PI * run.spectrum.f_hz / abs(run.fit.omega_star),
                                      run.spectrum.mass / run.spectrum.static_mass_kg))
    return widget


def paths_figure(analysis, selected=None) -> pg.GraphicsLayoutWidget:
    """|f*| against stress on the load and the unload branch with each branch's power law
    (paper Fig. up-down)."""
    widget = _layout()
    rev = analysis.scaling.reversibility if analysis.scaling is not None else None
    note = (f"Omega' unload - load = {rev.difference:.4f} +- {rev.difference_std:.4f} "
            f"({rev.difference_sigmas:.1f} sigma)" if rev is not None
            else "one branch only: no load/unload comparison")
    widget.addLabel(note, row=0, col=0)
    plot = widget.addPlot(row=1, col=0)
    _log_axes(plot, "|f*| (Hz)")
    legend = _legend(widget, 2)
    for branch, colour in ((LoadBranch.LOAD, "#f0c040"), (LoadBranch.UNLOAD, "#e8574c")):
        runs = [r for r in by_stress(analysis)
                if (r.spectrum.branch or LoadBranch.LOAD) is branch]
        if not runs:
            continue
        stress, f, std = _series(runs, _star)
        _log_points(plot, stress, f, std, colour, branch.value, legend)
        if rev is not None:
            _log_fit(plot, getattr(rev, branch.value), stress, colour, f"{branch.value} fit", legend)
    return widget


#: The analysis views by name (file names of ``effmass figures``), in the window's order.
FIGURES = {
    "spectra": spectra_figure,
    "fit": fit_figure,
    "poles": poles_figure,
    "scaling": scaling_figure,
    "collapse": collapse_figure,
    "paths": paths_figure,
}
