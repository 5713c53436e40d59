"""A plot's range on one axis set by hand while data arrives, changed only when it must.

pyqtgraph's autorange moves the range, and so redraws the axes' ticks, grid and text (the
costliest part of a frame) and repaints the whole plot, whenever the data's extent
changes. A held range widens only when values leave it, by half their span on each side
(so they must double their span to leave it again: a few widenings per sweep, however the
data grows), and, if asked, narrows only when they fill less than a given share of it.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg

#: Fraction of the values' span added on each side when the range is set.
MARGIN = 0.5
#: Smallest span a range is given, relative to the values' magnitude (a nearly constant
#: quantity, such as the drive level, then does not widen at each small change).
MIN_RELATIVE_SPAN = 0.05


class HeldRange:
    """The range of ``plot`` on ``axis`` ("x" or "y"), set from the values it must show.

    Parameters
    ----------
    plot : PlotItem
    axis : {"x", "y"}
    log : bool
        The axis is logarithmic: values are given as they are, the range is in decades.
    shrink_below : float
        Narrow the range when the values held span less than this share of it (0: never).
    floor : float, optional
        Lowest value the range starts at when the values do not go below it (a record's
        time: its margin would otherwise show negative times nothing is at).
    """

    def __init__(self, plot: pg.PlotItem, axis: str = "y", *, log: bool = False,
                 shrink_below: float = 0.0, floor: float | None = None):
        self.plot, self.axis, self.log, self.shrink_below = plot, axis, log, shrink_below
        self.floor = floor
        self._held: tuple[float, float] | None = None

    def reset(self) -> None:
        """Forget the values held: the next :meth:`include` sets the range afresh."""
        self._held = None

    def restart(self) -> None:
        """Start over from the values held so far (the previous run's, on the same scene):
        the range is set once now, with its margins, instead of widening as points arrive."""
        held, self._held = self._held, None
        if held is not None:
            self.include(np.power(10.0, held) if self.log else np.asarray(held))

    def include(self, values: np.ndarray, *, alone: bool = False) -> bool:
        """Make the range show ``values`` (finite; positive on a log axis) as well as those
        held before, or ``alone`` (only these, e.g. a new record); True if it moved."""
        if values.size == 0:
            return False
        low, high = float(values.min()), float(values.max())
        if self.log:
            low, high = np.log10(low), np.log10(high)
        first = self._held is None
        if not first and not alone:
            low, high = min(low, self._held[0]), max(high, self._held[1])
        self._held = (low, high)
        if not first:
            view_low, view_high = self.plot.viewRange()[0 if self.axis == "x" else 1]
            inside = view_low <= low and high <= view_high
            if inside and high - low >= self.shrink_below * (view_high - view_low):
                return False
        magnitude = max(abs(low), abs(high))
        margin = MARGIN * max(high - low, MIN_RELATIVE_SPAN * magnitude, 1e-12)
        setter = self.plot.setXRange if self.axis == "x" else self.plot.setYRange
        start = low - margin
        if self.floor is not None and low >= self.floor:
            start = max(start, self.floor)
        setter(start, high + margin, padding=0)
        # The new transform now, not in the coming paint: items changed during a paint are
        # painted again, in a second paint.
        self.plot.getViewBox().updateMatrix()
        return True
