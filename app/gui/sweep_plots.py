"""The plots of one sweep over frequency, shared by the live views and the run-file viewer.

M1 and M2 with a filled +-1 std band and the earlier runs of a campaign under them (legend
by stress), marks where a point overloaded, distorted or was re-measured, beside the SNR per
channel, |a2/a1|, the standard error and the drive level. The caller gives the units for the
axis labels (the runner's for the live view, the file's own for the viewer).

Drawing is kept to what the scene needs (figures: docs/bench/gui.md): the curves and bands
are :mod:`app.gui.append_items`, so a live redraw sends only the points measured since the
last one and repaints only the rectangle their segments cover, clipped to the view and
peak-downsampled where a chunk holds more points than pixels; during a live sweep the y
ranges are set by hand, widened only when a new point falls outside them, instead of
pyqtgraph's autorange on every redraw; the earlier runs are drawn once; the axes (whose grid
lines cover the plots) are cached as pixmaps, so a small repaint does not replay them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pyqtgraph as pg
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QGraphicsItem, QSizePolicy

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.gui.append_items import AppendBand, AppendCurve, AppendMarks
from effmass.app.gui.held_range import HeldRange
from effmass.app.gui.log_axis import LogValueAxis

# One colour per meaning, none shared (a legend names each): the current run amber, its
# marks red, orange and cyan, the channels blue, green, white and grey, the earlier runs a
# ramp of their own (stress_colour).
CHANNEL_PENS = {"force": "#4c9be8", "accel1": "#5cc15c", "accel2": "#e8e8e8", "drive": "#8c8c8c"}
_CURRENT = "#f0c040"
_BAND = (240, 192, 64, 90)
#: Marked point kinds: (symbol, colour, legend text).
MARKS = {"overload": ("x", "#ff4040", "overload"),
         "distorted": ("t", "#ff9a30", "THD > 1 %"),
         "retried": ("o", "#40d0ff", "re-measured")}
_AXIS_WIDTH_PX = 72


def plain_axes(plot: pg.PlotItem, left: str, bottom: str) -> None:
    """Label ``plot``'s axes with unit-carrying text and no automatic SI-prefix rescaling
    (which would append "(x0.001)" to a label that already names its unit); a grid, and
    the axes cached as pixmaps: with the grid, an axis covers its whole plot, so every
    repaint of any part of the plot would otherwise replay its ticks, grid and text."""
    for side, text in (("left", left), ("bottom", bottom)):
        axis = plot.getAxis(side)
        axis.enableAutoSIPrefix(False)
        axis.setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)
        plot.setLabel(side, text)
    plot.showGrid(x=True, y=True, alpha=0.3)


def fast_curve(plot: pg.PlotItem, pen, name: str | None = None, **options) -> pg.PlotDataItem:
    """A curve of finite data, replaced whole by each ``setData`` (a scope record), that
    clips to the view and peak-downsamples to the pixels."""
    curve = pg.PlotDataItem(pen=pen, name=name, skipFiniteCheck=True, **options)
    plot.addItem(curve)
    # After addItem: PlotItem.addItem resets both to its context menu's defaults (off).
    curve.setClipToView(True)
    curve.setDownsampling(auto=True, method="peak")
    return curve


def _draws(m1: AppendCurve, m2: AppendCurve, f_hz: np.ndarray, mass: np.ndarray) -> bool:
    """True if ``m1`` and ``m2`` hold exactly these points (real and imaginary parts)."""
    return (np.array_equal(m1.xData, f_hz) and np.array_equal(m1.yData, mass.real)
            and np.array_equal(m2.yData, mass.imag))


def stress_colour(k: int, n: int) -> QColor:
    """The colour of earlier run ``k`` of ``n`` in stress order: from violet (lowest) to a
    pale magenta (highest), hues at least 30 degrees from every other meaning's (the channels'
    blue and green, the current run's amber, the marks' red, orange and cyan)."""
    t = k / max(n - 1, 1)
    return QColor.fromHsvF(0.74 + 0.16 * t, 0.75 - 0.35 * t, 0.8 + 0.2 * t)


class SweepPlots(pg.GraphicsLayoutWidget):
    """M1, M2 (+-1 std band, marks, earlier runs) beside SNR, |a2/a1|, M std and drive level.

    Parameters
    ----------
    units : mapping
        Units for the axis labels, keys "f", "M1", "M2", "snr_db", "accel_ratio".

    Attributes
    ----------
    plots : dict of str -> PlotItem
        "M1", "M2", "snr_db", "accel_ratio", "mass_std", "drive_vpp".
    curves : dict of str -> AppendCurve
        The current run: "M1", "M2", "accel_ratio", "mass_std", "drive_vpp" and
        "snr_db_<channel>" for each of ``app.channels.SIGNAL_ROLES``.
    bands : dict of str -> AppendBand
        "M1", "M2": the +-1 std band (``upper``, ``lower`` edges).
    marks : dict of str -> AppendMarks
        Keys of :data:`MARKS`, on the M1 plot.
    overlays : list of (label, AppendCurve, AppendCurve)
        Earlier runs on the M1 and M2 plots.
    ranges : dict of str -> HeldRange
        The y range of each plot during a live sweep.
    """

    def __init__(self, units: Mapping[str, str], parent=None):
        super().__init__(parent)
        self.setBackground("#101010")
        f_label = f"frequency ({units['f']})"
        titles = {"M1": f"M1 ({units['M1']})", "snr_db": f"SNR ({units['snr_db']})",
                  "M2": f"M2 ({units['M2']})",
                  "accel_ratio": f"|a2/a1| ({units['accel_ratio']})",
                  "mass_std": f"M std ({units['M1']})", "drive_vpp": "drive (Vpp)"}
        cells = ((0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1))
        self.plots: dict[str, pg.PlotItem] = {}
        for (name, title), (row, col) in zip(titles.items(), cells):
            # M std spans decades or a fraction of one: round values, never crowded.
            plot = self.addPlot(row=row, col=col, axisItems={"left": LogValueAxis("left")}
                                if name == "mass_std" else None)
            plain_axes(plot, title, f_label)
            # Equal axis widths: x-linked views of different widths would show different spans.
            plot.getAxis("left").setWidth(_AXIS_WIDTH_PX)
            if self.plots:
                plot.setXLink(self.plots["M1"])
            self.plots[name] = plot
        self.plots["mass_std"].setLogMode(y=True)
        self.ci.layout.setRowStretchFactor(0, 3)
        self.ci.layout.setRowStretchFactor(1, 3)
        self.ci.layout.setRowStretchFactor(2, 2)
        # The legends sit in a row of their own: inside a plot they cover its curves.
        # Sized by the layout: given a size, a legend does not set its own geometry at each
        # change (which put it at the scene's corner until the layout moved it back).
        self.runs_legend = pg.LegendItem(size=(0, 0), colCount=5)
        self.channel_legend = pg.LegendItem(size=(0, 0), colCount=4)
        self.addItem(self.runs_legend, row=3, col=0)
        self.addItem(self.channel_legend, row=3, col=1)
        for legend in (self.runs_legend, self.channel_legend):
            # Their width does not size the columns: a legend that changes (a run added, a
            # longer label) would otherwise resize every plot, a full repaint with new axes.
            # Their height does, once per row of entries added.
            legend.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
            legend.setMinimumWidth(0)
            legend.setPreferredWidth(0)
        self.overlays: list[tuple[str, AppendCurve, AppendCurve]] = []
        self.bands: dict[str, AppendBand] = {}
        for name in ("M1", "M2"):
            self.bands[name] = AppendBand(_BAND)
            self.plots[name].addItem(self.bands[name])
        self.curves: dict[str, AppendCurve] = {}
        for name in ("M1", "M2", "accel_ratio", "mass_std", "drive_vpp"):
            self.curves[name] = AppendCurve(pg.mkPen(_CURRENT, width=1))
            self.plots[name].addItem(self.curves[name])
        self.runs_legend.addItem(self.curves["M1"], "this run")
        for channel in SIGNAL_ROLES:
            curve = AppendCurve(CHANNEL_PENS[channel])
            self.plots["snr_db"].addItem(curve)
            self.curves[f"snr_db_{channel}"] = curve
            self.channel_legend.addItem(curve, channel)
        self.marks: dict[str, AppendMarks] = {}
        for name, (symbol, colour, text) in MARKS.items():
            mark = AppendMarks(symbol, 9, colour)
            mark.setZValue(10)
            self.plots["M1"].addItem(mark)
            self.runs_legend.addItem(mark, text)
            self.marks[name] = mark
        self._fixed_entries = len(self.runs_legend.items)   # the overlays' entries follow
        self._live = False
        self.ranges = {name: HeldRange(plot, log=name == "mass_std")
                       for name, plot in self.plots.items()}
        self._next_index = 0    # of the trace shown by show_trace: first index not drawn yet

    # -- view ranges ---------------------------------------------------------------------------
    def set_frequency_span(self, low_hz: float, high_hz: float) -> None:
        """Fix the shared frequency axis (the plan's span), so it does not jump per point."""
        self.plots["M1"].setXRange(low_hz, high_hz, padding=0.02)

    def begin_live(self, overlays: Sequence[tuple[str, np.ndarray, np.ndarray]] | None = None,
                   *, keep_ranges: bool = False) -> None:
        """A run starts: its points are cleared, and from now on the y ranges are set by
        hand, widened only when a point leaves them; M1 and M2 start over the earlier runs
        (:meth:`set_overlays` first), where the new one most likely lies, and with
        ``keep_ranges`` (the same campaign) every plot over the previous live run's values
        too, so the ranges are set once, at the start, not widened (each a full repaint)
        as the first points arrive. ``overlays``: the earlier runs to draw (see
        :meth:`set_overlays`; None: keep those drawn), set once autorange is off, so that
        changing them does not queue an autorange for the coming paint."""
        for plot in self.plots.values():
            plot.disableAutoRange()
        if overlays is not None:
            self.set_overlays(overlays)
        self.clear_points()
        self._live = True
        for name in self.plots:
            if keep_ranges:
                self.ranges[name].restart()
            else:
                self.ranges[name].reset()
        for _label, m1, m2 in self.overlays:
            for name, curve in (("M1", m1), ("M2", m2)):
                self.ranges[name].include(curve.yData)
        # The current run's items cover their plots' ranges from the start: its first points
        # then repaint only their segments, not each whole item (all plots) once more.
        for plot, item in self._live_items():
            item.reserve(self.plots[plot].viewRect())

    def end_live(self) -> None:
        """The sweep ended: every plot's y range follows all its data (x keeps the plan's span)."""
        self._live = False
        for plot in self.plots.values():
            plot.enableAutoRange(axis="y")
            # Ranged now, not in the coming paint: a range changed during a paint causes a
            # second full paint.
            view = plot.getViewBox()
            view.updateAutoRange()
            view.updateMatrix()

    # -- data ------------------------------------------------------------------------------------
    def set_overlays(self, runs: Sequence[tuple[str, np.ndarray, np.ndarray]]) -> None:
        """Draw earlier runs under the current one: ``(label, f_hz, complex mass kg)`` each,
        in stress order; they are not touched by :meth:`set_data`. A run drawn already (same
        label and points) keeps its curves, recoloured for its rank; only new runs are drawn,
        and the legend's entries are relabelled in place rather than rebuilt."""
        old = list(self.overlays)
        self.overlays = []
        for k, (label, f_hz, mass) in enumerate(runs):
            shown = np.isfinite(f_hz) & np.isfinite(mass)
            f, m = f_hz[shown], mass[shown]
            # One pixel wide: a wider pen is stroked as polygons, several times the cost.
            pen = pg.mkPen(stress_colour(k, len(runs)), width=1)
            same = next((o for o in old if o[0] == label and _draws(o[1], o[2], f, m)), None)
            if same is not None:
                old.remove(same)
                for curve in same[1:]:
                    curve.set_pen(pen)
                self.overlays.append(same)
                continue
            m1, m2 = AppendCurve(pen), AppendCurve(pen)
            for curve, plot, part in ((m1, "M1", m.real), (m2, "M2", m.imag)):
                curve.setZValue(-5)
                self.plots[plot].addItem(curve)
                curve.append(f, part)
            self.overlays.append((label, m1, m2))
        for _label, m1, m2 in old:
            self.plots["M1"].removeItem(m1)
            self.plots["M2"].removeItem(m2)
        self._label_overlays()

    def _label_overlays(self) -> None:
        """The legend's entries after the fixed ones name the overlays, in their order."""
        entries = self.runs_legend.items[self._fixed_entries:]
        # Before any entry is pointed at another curve: removeItem finds an entry by its curve.
        for sample, _text in entries[len(self.overlays):]:
            self.runs_legend.removeItem(sample.item)
        for (label, m1, _m2), (sample, text) in zip(self.overlays, entries):
            sample.item = m1
            sample.update()     # its colour follows the run's rank
            if text.text != label:
                text.setText(label)
        for label, m1, _m2 in self.overlays[len(entries):]:
            self.runs_legend.addItem(m1, label)

    def _live_items(self):
        """(plot name, item) of each item the current run draws into."""
        for name, curve in self.curves.items():
            yield ("snr_db" if name.startswith("snr_db") else name), curve
        yield from self.bands.items()
        for mark in self.marks.values():
            yield "M1", mark

    def clear_points(self) -> None:
        """Remove the current run's points (the earlier runs stay). Not ``clear``: the
        layout widget's own ``clear`` (an instance attribute) removes the plots."""
        for item in (*self.curves.values(), *self.bands.values()):
            item.clear()
        for mark in self.marks.values():
            mark.clear()
        self._next_index = 0

    def set_data(self, f_hz: np.ndarray, mass: np.ndarray, mass_std: np.ndarray,
                 snr_db: Mapping[str, np.ndarray], accel_ratio: np.ndarray,
                 drive_vpp: np.ndarray | None = None,
                 marks: Mapping[str, np.ndarray] | None = None) -> None:
        """Show one value per frequency (replacing what was shown); see :meth:`add_points`."""
        self.clear_points()
        self.add_points(f_hz, mass, mass_std, snr_db, accel_ratio, drive_vpp, marks)

    def add_points(self, f_hz: np.ndarray, mass: np.ndarray, mass_std: np.ndarray,
                   snr_db: Mapping[str, np.ndarray], accel_ratio: np.ndarray,
                   drive_vpp: np.ndarray | None = None,
                   marks: Mapping[str, np.ndarray] | None = None) -> None:
        """Draw points after those shown, in the order given; NaN entries (not measured, or
        bad) are left out, each curve joining its finite points.

        Parameters
        ----------
        f_hz, mass, mass_std, accel_ratio : ndarray
            Frequency in Hz, complex mass in kg, its std in kg, |a2/a1|, one per point.
        snr_db : mapping of channel -> ndarray
            SNR per channel in dB; channels not given get no points.
        drive_vpp : ndarray, optional
            Generator amplitude per point, V peak-to-peak.
        marks : mapping of str -> bool ndarray, optional
            Points to mark, keys of :data:`MARKS`.
        """
        f_hz = np.asarray(f_hz, dtype=float)
        nan = np.full(f_hz.shape, np.nan)
        mass = np.asarray(mass, dtype=complex)
        series = {"M1": mass.real, "M2": mass.imag, "accel_ratio": accel_ratio,
                  "mass_std": mass_std, "drive_vpp": nan if drive_vpp is None else drive_vpp}
        series.update({f"snr_db_{c}": snr_db[c] for c in SIGNAL_ROLES if c in snr_db})
        measured = np.isfinite(f_hz)
        for name, curve in self.curves.items():
            y = np.asarray(series.get(name, nan), dtype=float)
            shown = measured & np.isfinite(y)
            if name == "mass_std":
                shown &= y > 0
            if self._live:
                self.ranges["snr_db" if name.startswith("snr_db") else name].include(y[shown])
            curve.append(f_hz[shown], y[shown])
        std = np.asarray(mass_std, dtype=float)
        for name, band in self.bands.items():
            y = series[name]
            shown = measured & np.isfinite(y) & np.isfinite(std)
            band.append(f_hz[shown], y[shown] - std[shown], y[shown] + std[shown])
        for name, mark in self.marks.items():
            if marks and name in marks:
                chosen = measured & np.asarray(marks[name], bool) & np.isfinite(series["M1"])
                mark.append(f_hz[chosen], series["M1"][chosen])

    def show_trace(self, trace) -> None:
        """Draw the points a :class:`~app.gui.live_trace.LiveTrace` received since the last
        call: only those (in plan order), or everything again if one came out of order."""
        index = trace.take_new()
        if index.size == 0:
            return
        t = trace
        if index[0] < self._next_index or np.any(np.diff(index) <= 0):
            index = np.flatnonzero(np.isfinite(t.f_hz))
            self.clear_points()
        self.add_points(t.f_hz[index], t.mass[index], t.mass_std[index],
                        {c: v[index] for c, v in t.snr_db.items()}, t.accel_ratio[index],
                        t.drive_vpp[index], {"overload": t.overload[index],
                                             "distorted": t.distorted[index],
                                             "retried": t.retried[index]})
        self._next_index = int(index[-1]) + 1
