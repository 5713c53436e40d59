"""What makes the sweep plots readable: round, uncrowded ticks on the log M std axis,
earlier runs in colours no other meaning in the plots uses, and a scope time axis that
starts at the record's start."""

import numpy as np
import pytest
from PySide6.QtGui import QColor, QFontMetrics
from PySide6.QtWidgets import QApplication

from effmass.app.gui.live_panel import EVENT_UNITS
from effmass.app.gui.log_axis import log_ticks, value_text
from effmass.app.gui.scope_view import ScopeView
from effmass.app.gui.sweep_plots import _CURRENT, CHANNEL_PENS, MARKS, SweepPlots, stress_colour


@pytest.mark.parametrize("low, high, most, expected", [
    # Under a decade on a short axis: 1-2-5 values, not the seven digits 4e-5 ... 1e-4.
    (4e-5, 1e-4, 3, [5e-5, 1e-4]),
    # Every digit where there is room for it.
    (4e-5, 1e-4, 8, [4e-5, 5e-5, 6e-5, 7e-5, 8e-5, 9e-5, 1e-4]),
    # A fraction of a decade (|f*| from 10 to 11 kHz): evenly spaced round values.
    (1e4, 1.1e4, 5, [1e4, 1.05e4, 1.1e4]),
    # Sixty decades in five labels: every 13th decade.
    (1e-30, 1e30, 5, [1e-26, 1e-13, 1.0, 1e13, 1e26]),
])
def test_log_ticks_are_round_values_and_no_more_than_fit(low, high, most, expected):
    ticks = log_ticks(np.log10(low), np.log10(high), most)
    np.testing.assert_allclose(10.0 ** ticks, expected, rtol=1e-9)


@pytest.mark.parametrize("value, text", [
    (1e4, "10000"), (10500.0, "10500"), (0.002, "0.002"), (5e-5, "5·10⁻⁵"), (1e-4, "10⁻⁴"),
    (2.5e7, "2.5·10⁷"), (0.0, "0"),
])
def test_tick_labels_are_plain_digits_or_powers_of_ten(value, text):
    assert value_text(value) == text


def test_the_m_std_axis_labels_do_not_overlap(qtbot):
    plots = SweepPlots(EVENT_UNITS)
    qtbot.addWidget(plots)
    plots.resize(1000, 600)
    plots.show()
    qtbot.waitExposed(plots)
    n = 300
    f = np.linspace(2000.0, 14000.0, n)
    # A typical sweep's std: 4e-5 to 1e-4 kg, under one decade.
    std = np.geomspace(4e-5, 1e-4, n)
    plots.add_points(f, np.full(n, 0.1 + 0.01j), std, {}, np.ones(n))
    plots.end_live()
    for _ in range(5):
        QApplication.processEvents()
    axis = plots.plots["mass_std"].getAxis("left")
    low, high = plots.plots["mass_std"].getViewBox().viewRange()[1]
    height = axis.geometry().height()
    [(_, ticks)] = axis.tickValues(low, high, height)
    assert len(ticks) >= 2
    pixels = np.diff(np.sort(ticks)) / (high - low) * height
    line = QFontMetrics(axis.style["tickFont"] or axis.font()).height()
    assert pixels.min() >= line, f"tick labels {pixels.min():.0f} px apart, a line is {line} px"
    labels = axis.tickStrings(ticks, 1.0, 1.0)
    assert all("e" not in label for label in labels)


def _hue_degrees(colour: QColor) -> float:
    return colour.hsvHueF() * 360.0


def test_earlier_runs_have_hues_no_other_meaning_uses():
    others = [QColor(c) for c in (*CHANNEL_PENS.values(), _CURRENT,
                                  *(colour for _, colour, _ in MARKS.values()))]
    coloured = [c for c in others if c.hsvSaturationF() > 0.2]   # white and grey have no hue
    for n in (1, 2, 13):
        for k in range(n):
            run = stress_colour(k, n)
            for other in coloured:
                apart = abs(_hue_degrees(run) - _hue_degrees(other))
                assert min(apart, 360 - apart) >= 30, (k, n, other.name())


def test_the_scope_time_axis_starts_at_the_records_start(qtbot):
    """Not half a record before it (negative times where no sample is), with the margin
    kept after its end; the voltage axis keeps its margin on both sides."""
    scope = ScopeView()
    qtbot.addWidget(scope)
    for points in (1000, 3000, 500):      # wider, then narrower records
        scope.show_record(1e-4, {"force": np.sin(np.arange(points) / 50.0)}, "record")
        (x0, x1), (y0, y1) = scope.plot.viewRange()
        duration = 1e-4 * (points - 1)
        assert x0 == 0.0 and duration < x1 <= 4 * duration
        assert y0 < -0.99 and y1 > 0.99
