"""The raw channels of one step's record, as the scope took them (volts against time)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pyqtgraph as pg

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.gui.sweep_plots import CHANNEL_PENS, fast_curve, plain_axes


class ScopeView(pg.GraphicsLayoutWidget):
    """Volts at the scope per signal role against time in the record.

    Attributes
    ----------
    plot : PlotItem
    curves : dict of role -> PlotDataItem
    """

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setBackground("#101010")
        self.plot = self.addPlot(row=0, col=0)
        plain_axes(self.plot, "scope input (V)", "time in the record (s)")
        self.plot.setTitle("no record yet")
        legend = pg.LegendItem(colCount=4)
        self.addItem(legend, row=1, col=0)
        self.curves = {}
        for role in SIGNAL_ROLES:
            self.curves[role] = fast_curve(self.plot, CHANNEL_PENS[role])
            legend.addItem(self.curves[role], role)

    def show_record(self, dt_s: float, volts: Mapping[str, np.ndarray], caption: str) -> None:
        """Draw one record: ``volts`` per role (V), sample interval ``dt_s`` (s)."""
        for role, curve in self.curves.items():
            if role in volts:
                y = np.asarray(volts[role], dtype=float)
                curve.setData(dt_s * np.arange(y.size), y)
            else:
                curve.setData([], [])
        self.plot.setTitle(caption)
