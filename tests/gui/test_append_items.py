"""The live plots' drawing: append-only curves and bands, peak downsampling, what a redraw
sends and repaints, and the screen after many small repaints against a full one."""

import dataclasses

import numpy as np
import pyqtgraph as pg
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from PySide6.QtCore import QEvent, QObject
from PySide6.QtWidgets import QApplication

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.gui.append_items import CHUNK, AppendBand, AppendCurve, peak_band, peak_line
from effmass.app.gui.live_panel import EVENT_UNITS
from effmass.app.gui.live_trace import LiveTrace
from effmass.app.gui.sweep_plots import SweepPlots
from tests.storage.synthetic_run import point, run_start

FINITE = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(y=arrays(float, st.integers(2, 400), elements=FINITE), per_group=st.integers(1, 40))
def test_a_peak_line_keeps_every_groups_extremes_and_both_ends(y, per_group):
    x = np.arange(y.size, dtype=float)
    xs, ys = peak_line(x, y, per_group)
    assert (xs[0], ys[0], xs[-1], ys[-1]) == (x[0], y[0], x[-1], y[-1])
    assert ys.max() == y.max() and ys.min() == y.min()
    for start in range(0, y.size, per_group):      # each group's extremes, at its x
        group = y[start:start + per_group]
        at = ys[xs == x[start]]
        assert group.max() in at and group.min() in at
    groups = -(-y.size // per_group)
    assert xs.size == (y.size if per_group == 1 else 2 * groups + 2)


@settings(max_examples=200, deadline=None)
@given(y=arrays(float, st.integers(2, 400), elements=FINITE),
       width=arrays(float, 1, elements=st.floats(0, 1e3)), per_group=st.integers(1, 40))
def test_a_peak_band_covers_every_points_interval(y, width, per_group):
    x = np.cumsum(np.ones(y.size))
    low, high = y - width, y + width
    xs, ys = peak_band(x, low, high, per_group)
    m = xs.size // 2                                 # upper edge forwards, lower backwards
    upper_x, upper, lower_x, lower = xs[:m], ys[:m], xs[m:][::-1], ys[m:][::-1]
    assert np.all(np.diff(upper_x) >= 0) and np.array_equal(upper_x, lower_x)
    # Every point lies inside the band drawn over its x.
    for xi, lo, hi in zip(x, low, high):
        over = upper_x == xi
        if over.any():
            assert upper[over].max() >= hi and lower[over].min() <= lo
        else:
            left = np.searchsorted(upper_x, xi) - 1
            assert upper[left] >= hi and lower[left] <= lo
    assert upper.max() == high.max() and lower.min() == low.min()


def _points(n, seed=0):
    rng = np.random.default_rng(seed)
    return np.linspace(100.0, 15000.0, n), np.sin(np.arange(n) / 40) + rng.normal(0, 0.1, n)


def test_a_curve_appended_in_pieces_holds_what_was_given(qtbot):
    widget = pg.PlotWidget()
    qtbot.addWidget(widget)
    curve = AppendCurve("w")
    widget.addItem(curve)
    x, y = _points(3 * CHUNK + 17)
    cuts = [0, 1, 2, 50, CHUNK, CHUNK + 1, 2 * CHUNK + 5, x.size]
    for a, b in zip(cuts, cuts[1:]):
        curve.append(x[a:b], y[a:b])
        np.testing.assert_array_equal(curve.xData, x[:b])
        np.testing.assert_array_equal(curve.yData, y[:b])
    assert curve.dataBounds(0) == [x.min(), x.max()]
    assert curve.dataBounds(1) == [y.min(), y.max()]
    assert curve.boundingRect().contains(x.min(), y.min())
    curve.clear()
    assert curve.xData.size == 0 and curve.dataBounds(1) == [None, None]


def test_a_log_axis_shows_log10_and_keeps_the_values_given(qtbot):
    widget = pg.PlotWidget()
    qtbot.addWidget(widget)
    widget.setLogMode(y=True)
    curve = AppendCurve("w")
    widget.addItem(curve)
    x, y = _points(300)
    curve.append(x, 10 ** y)
    np.testing.assert_allclose(curve.yData, 10 ** y)
    assert curve.dataBounds(1) == pytest.approx([y.min(), y.max()])


def test_a_band_holds_its_edges(qtbot):
    widget = pg.PlotWidget()
    qtbot.addWidget(widget)
    band = AppendBand((255, 0, 0, 90))
    widget.addItem(band)
    x, y = _points(2 * CHUNK)
    band.append(x[:10], y[:10] - 1, y[:10] + 1)
    band.append(x[10:], y[10:] - 1, y[10:] + 1)
    np.testing.assert_array_equal(band.upper.getData()[1], y + 1)
    np.testing.assert_array_equal(band.lower.getData()[0], x)
    assert band.dataBounds(1) == [y.min() - 1, y.max() + 1]


def test_chunks_with_more_points_than_pixels_are_drawn_peak_downsampled(qtbot):
    widget = pg.PlotWidget()
    qtbot.addWidget(widget)
    widget.resize(200, 150)                  # far fewer pixels than points
    curve = AppendCurve("w")
    widget.addItem(curve)
    x, y = _points(4 * CHUNK + 1)
    y[CHUNK + 7] = 50.0                      # a one-point spike
    curve.append(x, y)
    widget.setRange(xRange=(x.min(), x.max()), yRange=(y.min(), y.max()))
    widget.show()
    qtbot.waitExposed(widget)
    QApplication.processEvents()
    widget.viewport().repaint()
    for c in range(4):
        drawn = curve.drawn_points(c)
        part = slice(c * CHUNK, (c + 1) * CHUNK + 1)
        assert drawn is not None and drawn.shape[0] < CHUNK + 1
        assert drawn[:, 1].max() == y[part].max() and drawn[:, 1].min() == y[part].min()
    assert curve.drawn_points(1)[:, 1].max() == 50.0
    widget.resize(1600, 300)                 # more pixels than points: every point drawn
    QApplication.processEvents()
    widget.viewport().repaint()
    np.testing.assert_array_equal(curve.drawn_points(2), np.column_stack((x, y))[2 * CHUNK:3 * CHUNK + 1])


def _event(i, mass=None):
    """Synthetic point ``i`` (100 + 10 i Hz) with values periodic in i (so the held ranges
    settle within 100 points), every 50th re-measured."""
    p = point(i)
    quality = dataclasses.replace(p.quality, retries=int(i % 50 == 3),
                                  accel_ratio=1.0 + 0.01 * np.sin(i / 9),
                                  snr_db={c: 40.0 + (i * (k + 1)) % 7
                                          for k, c in enumerate(SIGNAL_ROLES)})
    if mass is None:
        mass = complex(0.1 * np.sin(i / 13), 0.05 * np.cos(i / 7))
    return dataclasses.replace(p, quality=quality, mass_std=1e-4 * (1 + i % 3), mass=mass)


class _Paints(QObject):
    def __init__(self):
        super().__init__()
        self.regions = []

    def eventFilter(self, watched, event):
        if event.type() == QEvent.Type.Paint:
            self.regions.append(event.region())
        return False


def _live_plots(qtbot, n):
    plots = SweepPlots(EVENT_UNITS)
    qtbot.addWidget(plots)
    plots.resize(1000, 700)
    plots.set_frequency_span(100.0, 100.0 + 10 * (n - 1))
    plots.begin_live()
    plots.show()
    qtbot.waitExposed(plots)
    trace = LiveTrace()
    trace.start(run_start(n))
    return plots, trace


def _frame(plots):
    for _ in range(5):
        QApplication.processEvents()


def test_each_redraw_sends_only_new_points_and_the_curves_hold_what_was_emitted(qtbot):
    n = 700
    plots, trace = _live_plots(qtbot, n)
    events = [_event(i) for i in range(n)]
    paints = _Paints()
    plots.viewport().installEventFilter(paints)
    _frame(plots)
    sizes, areas = [], []
    for start in range(0, n, 23):
        for e in events[start:start + 23]:
            trace.add(e)
        before = plots.curves["M1"].xData.size
        plots.show_trace(trace)
        sizes.append(plots.curves["M1"].xData.size - before)
        paints.regions.clear()
        _frame(plots)
        assert len(paints.regions) == 1, "one paint per update"
        if start > 300:      # the y ranges have settled
            areas.append(sum(r.width() * r.height() for r in paints.regions[0]))
    assert sizes[:-1] == [23] * (len(sizes) - 1)
    # Only the new segments are repainted (and a chunk once as it closes, every CHUNK points).
    assert np.median(areas) < 0.03 * plots.viewport().width() * plots.viewport().height()
    f = np.array([e.frequency_hz for e in events])
    mass = np.array([e.mass for e in events])
    std = np.array([e.mass_std for e in events])
    np.testing.assert_array_equal(plots.curves["M1"].xData, f)
    np.testing.assert_array_equal(plots.curves["M1"].yData, mass.real)
    np.testing.assert_array_equal(plots.curves["M2"].yData, mass.imag)
    np.testing.assert_array_equal(plots.bands["M2"].upper.getData()[1], mass.imag + std)
    np.testing.assert_array_equal(plots.curves["snr_db_force"].yData,
                                  [e.quality.snr_db["force"] for e in events])
    np.testing.assert_array_equal(plots.curves["mass_std"].yData, std)
    retried = plots.marks["retried"].getData()[0]
    np.testing.assert_array_equal(retried, [e.frequency_hz for e in events
                                            if e.quality.retries])


def test_a_point_out_of_order_redraws_everything_and_the_data_stays_right(qtbot):
    n = 60
    plots, trace = _live_plots(qtbot, n)
    for i in range(40):
        trace.add(_event(i))
    plots.show_trace(trace)
    trace.add(_event(12, mass=0.5 + 0.5j))
    plots.show_trace(trace)
    y = plots.curves["M1"].yData
    assert y.size == 40 and y[12] == 0.5


def test_the_screen_after_many_small_repaints_equals_a_full_repaint(qtbot):
    n = 3 * CHUNK + 40
    plots, trace = _live_plots(qtbot, n)
    for start in range(0, n, 9):
        for i in range(start, min(start + 9, n)):
            trace.add(_event(i))
        plots.show_trace(trace)
        _frame(plots)
    screen = QApplication.primaryScreen()
    incremental = screen.grabWindow(plots.winId()).toImage()
    plots.viewport().repaint()
    _frame(plots)
    full = screen.grabWindow(plots.winId()).toImage()
    assert not incremental.isNull() and incremental == full


def test_a_run_of_the_same_campaign_starts_over_the_previous_runs_ranges(qtbot):
    n = 60
    plots, trace = _live_plots(qtbot, n)
    for i in range(n):
        trace.add(_event(i))
    plots.show_trace(trace)
    plots.end_live()
    # Ranged at once (not in the coming paint) over all the data.
    ratio = plots.curves["accel_ratio"].yData
    low, high = plots.plots["accel_ratio"].viewRange()[1]
    assert low <= ratio.min() and ratio.max() <= high
    plots.begin_live(keep_ranges=True)
    assert plots.curves["accel_ratio"].xData.size == 0
    for name in ("accel_ratio", "drive_vpp", "snr_db"):
        low, high = plots.plots[name].viewRange()[1]
        assert low < plots.ranges[name]._held[0] <= plots.ranges[name]._held[1] < high, name
    # The first points of the new run lie inside: no range moves as they arrive.
    before = {name: plot.viewRange()[1] for name, plot in plots.plots.items()}
    trace.start(run_start(n))
    for i in range(5):
        trace.add(_event(i))
    plots.show_trace(trace)
    assert {name: plot.viewRange()[1] for name, plot in plots.plots.items()} == before
