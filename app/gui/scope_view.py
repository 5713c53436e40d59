"""The raw channels of one step's record, as the scope took them (volts against time).

A new record comes with nearly every redraw of a sweep: its ranges are held (widened when a
record leaves them, narrowed when it fills less than a quarter), not autoranged, so the axes are
not redrawn for every record; the caption is text over the plot, not its title (a new title
lays the plot out again and repaints all of it).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pyqtgraph as pg

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.gui.held_range import HeldRange
from effmass.app.gui.sweep_plots import CHANNEL_PENS, fast_curve, plain_axes


class ScopeView(pg.GraphicsLayoutWidget):
    """Volts at the scope per signal role against time in the record.

    Attributes
    ----------
    plot : PlotItem
    curves : dict of role -> PlotDataItem
    caption : TextItem
        Which record is shown, at the plot's top left.
    """

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setBackground("#101010")
        self.plot = self.addPlot(row=0, col=0)
        plain_axes(self.plot, "scope input (V)", "time in the record (s)")
        self.plot.disableAutoRange()
        # The time axis starts at the record's start (0 s), not half a record before it.
        self._ranges = [HeldRange(self.plot, "x", shrink_below=0.25, floor=0.0),
                        HeldRange(self.plot, "y", shrink_below=0.25)]
        self.caption = pg.TextItem("no record yet", color="#d0d0d0", anchor=(0, 0))
        self.caption.setParentItem(self.plot.getViewBox())
        legend = pg.LegendItem(colCount=4)
        self.addItem(legend, row=1, col=0)
        self.curves = {}
        for role in SIGNAL_ROLES:
            self.curves[role] = fast_curve(self.plot, CHANNEL_PENS[role])
            legend.addItem(self.curves[role], role)

    def show_record(self, dt_s: float, volts: Mapping[str, np.ndarray], caption: str) -> None:
        """Draw one record: ``volts`` per role (V), sample interval ``dt_s`` (s)."""
        shown = {role: np.asarray(v, dtype=float) for role, v in volts.items()
                 if role in self.curves}
        if shown:
            longest = max(y.size for y in shown.values())
            self._ranges[0].include(np.array([0.0, dt_s * max(longest - 1, 1)]), alone=True)
            self._ranges[1].include(np.concatenate(list(shown.values())), alone=True)
        for role, curve in self.curves.items():
            if role in shown:
                curve.setData(dt_s * np.arange(shown[role].size), shown[role])
            else:
                curve.setData([], [])
        self.caption.setText(caption)
