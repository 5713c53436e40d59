"""The analysis of stored runs drawn like the paper's figures, for the window and for files.

Each ``*_figure`` function takes an :class:`analysis.command.CampaignAnalysis` (made by the
same :func:`analysis.command.analyze` as ``effmass analyze``) and returns a
``pg.GraphicsLayoutWidget``; :data:`FIGURES` lists them by name. Frequencies are shown in Hz
(poles ``f_n = omega_n / 2 pi``), stresses in Pa, masses in kg.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtGui import QColor

from effmass.analysis.scaling import THEORY_ROWS
from effmass.app.gui.log_axis import LogValueAxis
from effmass.app.gui.sweep_plots import plain_axes
from effmass.common.stress_path import LoadBranch

_TWO_PI = 2 * np.pi
_BACKGROUND = "#101010"
_MODEL = pg.mkPen("#ffffff", width=1.5, style=pg.QtCore.Qt.PenStyle.DashLine)
_CIRCLE = pg.mkPen("#ffffff", width=1.5, style=pg.QtCore.Qt.PenStyle.DotLine)
#: Width of every left axis, px: stacked x-linked plots line up, and the widest ticks
#: ("-0.0005") keep clear of the axis label.
_LEFT_AXIS_PX = 86
#: Text size of the legends and notes (the figures are also written as 1600 px files).
_TEXT = "11pt"


def _layout() -> pg.GraphicsLayoutWidget:
    widget = pg.GraphicsLayoutWidget()
    widget.setBackground(_BACKGROUND)
    widget.resize(1200, 800)
    return widget


def _plot(widget, row: int, left: str, bottom: str, **options) -> pg.PlotItem:
    """A plot at ``row`` with unit-carrying labels and the common left-axis width."""
    plot = widget.addPlot(row=row, col=0, **options)
    plain_axes(plot, left, bottom)
    plot.getAxis("left").setWidth(_LEFT_AXIS_PX)
    return plot


def _note(widget, text: str, row: int = 0):
    return widget.addLabel(text, row=row, col=0, size=_TEXT, color="#d0d0d0")


def run_colour(k: int, n: int) -> QColor:
    """The colour of run ``k`` of ``n`` in stress order: bright hues from blue (lowest) to
    red (highest), readable on the dark background (the fits over them are white)."""
    return QColor.fromHsvF(0.62 * (1 - k / max(n - 1, 1)), 0.75, 1.0)


def by_stress(analysis):
    return sorted(analysis.runs, key=lambda r: r.spectrum.stress_pa or 0.0)


def run_label(run) -> str:
    branch = "" if run.spectrum.branch in (None, LoadBranch.LOAD) else " unload"
    return f"{run.spectrum.stress_pa / 1e3:.0f} kPa{branch}"


def _legend(widget, row: int, col: int = 0, colspan: int = 1) -> pg.LegendItem:
    legend = pg.LegendItem(colCount=7, labelTextSize=_TEXT)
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
    top = _plot(widget, row, y_labels[0], x_label)
    bottom = _plot(widget, row + 1, y_labels[1], x_label)
    bottom.setXLink(top)
    legend = _legend(widget, row + 2)
    runs = by_stress(analysis)
    for k, run in enumerate(runs):
        x, y = curve(run)
        pen = pg.mkPen(run_colour(k, len(runs)), width=1.5)
        legend.addItem(top.plot(x, y.real, pen=pen), run_label(run))
        bottom.plot(x, y.imag, pen=pen)


def fit_figure(analysis, selected=None) -> pg.GraphicsLayoutWidget:
    """One run's data with the fitted pole model over it, and the remainder (data - model)."""
    widget = _layout()
    runs = by_stress(analysis)
    run = selected if selected is not None else runs[0]
    fit, s = run.fit, run.spectrum
    star, star_std = fit.omega_star / _TWO_PI, fit.omega_star_std / _TWO_PI
    _note(widget, f"{run_label(run)}: Re f* = {plus_minus(star.real, star_std.real)} Hz, "
                  f"Im f* = {plus_minus(star.imag, star_std.imag)} Hz, {fit.poles.size} poles, "
                  f"rms residual {fit.rms_residual:.2e} kg (damping: {analysis.damping_model}"
                  f"{', hidden modes' if analysis.hidden_modes else ''})")
    m = _plot(widget, 1, "M (kg)", "frequency (Hz)")
    rest = _plot(widget, 2, "data - model (kg)", "frequency (Hz)")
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
    plot = _plot(widget, 0, "Im f_n (Hz)", "Re f_n (Hz)")
    legend = _legend(widget, 1)
    runs = by_stress(analysis)
    run = selected if selected is not None else runs[0]
    largest = max(float(np.max(np.abs(r.fit.residues))) for r in runs)
    for k, r in enumerate(runs):
        f = r.fit.poles / _TWO_PI
        size = 4 + 22 * np.abs(r.fit.residues) / largest
        colour = run_colour(k, len(runs))
        item = pg.ScatterPlotItem(f.real, f.imag, size=size, pen=pg.mkPen(colour),
                                  brush=pg.mkBrush(colour.red(), colour.green(), colour.blue(), 90))
        plot.addItem(item)
        legend.addItem(item, run_label(r))
    top = float(max(np.max(r.fit.poles.real) for r in runs)) / _TWO_PI * 1.1
    re = np.linspace(0.0, top, 300)
    if run.parabola is not None:
        xi = run.parabola.xi_s
        legend.addItem(plot.plot(re, -(xi / 2) * re**2, pen=_MODEL),
                       f"parabola {run_label(run)}: xi = {xi:.3g} ± {run.parabola.xi_std_s:.2g} s")
    if run.circle is not None:
        radius = run.circle.radius_hz
        angle = np.linspace(-np.pi / 2, np.pi / 2, 300)
        circle = plot.plot(radius * np.cos(angle), -radius + radius * np.sin(angle),
                           pen=_CIRCLE)
        legend.addItem(circle, f"circle {run_label(run)}: R = {radius / 1e3:.3g} kHz")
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


def _log_plot(widget, row: int, left: str) -> pg.PlotItem:
    """Log-log axes of ``left`` (kHz) against stress (kPa), the paper's units: values are
    drawn as their log10, the axes labelled with the values."""
    return _plot(widget, row, left, "stress σ (kPa)",
                 axisItems={side: LogValueAxis(side) for side in ("left", "bottom")})


def _log_points(plot, stress, f, std, colour, name, legend):
    """|f| against stress on log-log axes with one-sigma error bars (drawn in log space)."""
    x, y = np.log10(stress / 1e3), np.log10(f / 1e3)
    plot.addItem(pg.ErrorBarItem(x=x, y=y, top=np.log10(f + std) - np.log10(f),
                                 bottom=np.log10(f) - np.log10(np.maximum(f - std, f * 1e-3)),
                                 pen=pg.mkPen(colour)))
    legend.addItem(plot.plot(x, y, pen=None, symbol="o", symbolBrush=colour, symbolSize=8), name)


def _log_fit(plot, law, stress, colour, name, legend):
    s = np.geomspace(stress.min(), stress.max(), 50)
    legend.addItem(plot.plot(np.log10(s / 1e3), np.log10(law.predict_hz(s) / 1e3),
                             pen=pg.mkPen(colour, width=1.5, style=pg.QtCore.Qt.PenStyle.DashLine)),
                   f"{name}: Ω′ = {plus_minus(law.omega_prime, law.omega_prime_std)}")


def plus_minus(value: float, std: float) -> str:
    """``value ± std`` with the std to two significant digits and the value to the same
    decimals (a std of 2e-5 is not printed as 0.0000)."""
    if not (np.isfinite(std) and std > 0):
        return f"{value:.4g} ± {std:.2g}"
    decimals = int(max(0, 1 - np.floor(np.log10(std))))
    return f"{value:.{decimals}f} ± {std:.{decimals}f}"


def exponents_text(analysis) -> str:
    """The paper's Table with this campaign's row: Ω′, α, Ω, δ with their errors, under the
    theory's rows (rich text: an HTML table)."""
    sc = analysis.scaling
    if sc is None:
        return "no stress scaling (fewer than two stresses)"
    ch = sc.characteristic
    head = ["", "Ω′", "α", "Ω", "δ"]
    ex = sc.exponents
    measured = [f"this campaign ({ch.n_points} runs, r² {ch.r2:.4f})",
                plus_minus(ch.omega_prime, ch.omega_prime_std)]
    if ex is not None:
        measured += [plus_minus(ex.alpha, ex.alpha_std), plus_minus(ex.omega, ex.omega_std),
                     plus_minus(ex.delta, ex.delta_std)]
    else:
        measured += ["no press calibration"] + [""] * 2
    rows = [head, measured]
    if sc.second_mode is not None:
        rows.append(["second mode", plus_minus(sc.second_mode.omega_prime,
                                               sc.second_mode.omega_prime_std), "", "", ""])
    rows += [[name, *(f"{v:g}" for v in values)] for name, *values in THEORY_ROWS]
    html = "".join("<tr>" + "".join(f"<td style='padding: 0 12px'>{c}</td>" for c in row)
                   + "</tr>" for row in rows)
    return f"<table>{html}</table>"


def scaling_figure(analysis, selected=None) -> pg.GraphicsLayoutWidget:
    """|f*| (and the second mode) against stress, log-log, with the power-law fits and the
    exponents table (paper Fig. scaling and the Table)."""
    widget = _layout()
    _note(widget, exponents_text(analysis))
    plot = _log_plot(widget, 1, "|f| (kHz)")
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
    _note(widget, note)
    _real_over_imaginary(widget, 1, analysis, ("M1/M0 (1)", "M2/M0 (1)"), "ω/|ω*| (1)",
                         lambda run: (_TWO_PI * run.spectrum.f_hz / abs(run.fit.omega_star),
                                      run.spectrum.mass / run.spectrum.static_mass_kg))
    return widget


def paths_figure(analysis, selected=None) -> pg.GraphicsLayoutWidget:
    """|f*| against stress on the load and the unload branch with each branch's power law
    (paper Fig. up-down)."""
    widget = _layout()
    rev = analysis.scaling.reversibility if analysis.scaling is not None else None
    note = (f"Ω′ unload - load = {plus_minus(rev.difference, rev.difference_std)} "
            f"({rev.difference_sigmas:.1f} σ)" if rev is not None
            else "one branch only: no load/unload comparison")
    _note(widget, note)
    plot = _log_plot(widget, 1, "|f*| (kHz)")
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
