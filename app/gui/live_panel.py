"""The Live sweep panel: the current run over the campaign's earlier runs, its quality, the
raw channels of the latest step and the run's context (file, sample, stress, turns, branch).

A record comes with every step (hundreds a second in fast mode) and replaces the whole scope
trace: the scope shows the latest one at most :data:`SCOPE_HZ` times a second, a pace at
which a waveform can be read, instead of at every redraw of the sweep's curves.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QLabel, QSplitter, QVBoxLayout, QWidget

from effmass.app.events import PointMeasured, RunStart, StepRecord
from effmass.app.gui.live_trace import LiveTrace
from effmass.app.gui.scope_view import ScopeView
from effmass.app.gui.sweep_plots import SweepPlots
from effmass.app.storage import layout

#: Highest rate at which the scope view shows a new record, Hz.
SCOPE_HZ = 4.0

#: Units of what the runner emits (Hz, kg, dB, ratio), as the run file stores them.
EVENT_UNITS = {
    "f": layout.FREQUENCY.units,
    "M1": layout.M1.units,
    "M2": layout.M2.units,
    "snr_db": layout.QUALITY_PER_CHANNEL["snr_db"][1],
    "accel_ratio": layout.QUALITY_SCALARS["accel_ratio"][1],
}


class LivePanel(QWidget):
    """Plots of the running sweep; events only update arrays, :meth:`redraw` draws.

    Attributes
    ----------
    plots : SweepPlots
    scope : ScopeView
    trace : LiveTrace
    context_label : QLabel
    """

    def __init__(self, parent=None):
        super().__init__(parent)
        self.plots = SweepPlots(EVENT_UNITS)
        self.scope = ScopeView()
        self.context_label = QLabel("no sweep yet")
        self.context_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        splitter = QSplitter(Qt.Orientation.Vertical)
        splitter.addWidget(self.plots)
        splitter.addWidget(self.scope)
        splitter.setSizes([700, 220])
        layout_ = QVBoxLayout(self)
        layout_.addWidget(self.context_label)
        layout_.addWidget(splitter, stretch=1)
        self.trace = LiveTrace()
        self._record: StepRecord | None = None
        self._record_shown_s = -np.inf

    def begin(self, event: RunStart, context: str,
              earlier: Sequence[tuple[str, np.ndarray, np.ndarray]] = (), *,
              keep_ranges: bool = False) -> None:
        """A run starts: new arrays, the plan's span, the earlier runs drawn once; with
        ``keep_ranges`` (a run of the same campaign as the previous one) the plots start
        over the previous run's ranges (``SweepPlots.begin_live``)."""
        self.trace.start(event)
        planned = event.plan.frequencies()
        self.plots.set_frequency_span(float(planned.min()), float(planned.max()))
        self.plots.begin_live(earlier, keep_ranges=keep_ranges)
        self.context_label.setText(context)

    def on_point(self, event: PointMeasured) -> None:
        self.trace.add(event)

    def on_record(self, event: StepRecord) -> None:
        self._record = event

    def finish(self) -> None:
        """The run ended: draw everything (the last record too) and range the plots over
        their data."""
        self._record_shown_s = -np.inf
        self.redraw()
        self.plots.end_live()

    def redraw(self) -> None:
        """Draw what arrived since the last redraw (nothing if nothing did)."""
        self.plots.show_trace(self.trace)
        now = time.monotonic()
        if self._record is not None and now - self._record_shown_s >= 1.0 / SCOPE_HZ:
            r, self._record, self._record_shown_s = self._record, None, now
            f = self.trace.f_hz[r.index]
            self.scope.show_record(r.dt, r.volts, f"raw record of point {r.index} ({f:.1f} Hz)")
