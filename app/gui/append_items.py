"""Plot items for data that only grows at its end, drawing only what the scene needs.

A live sweep adds points in plan order, so its curves only ever grow at their end. These
items keep their points in chunks of :data:`CHUNK` (each chunk starts at the last point of
the one before, so the line stays connected). Appending rebuilds only the last chunk and
asks the view to repaint only the rectangle the new segments cover (pyqtgraph's views
repaint the smallest dirty region). A paint draws only the chunks that meet the exposed
rectangle and the visible range (clip to view), each peak-downsampled to its width in
pixels when it holds more points than pixels; the points given must be finite (no check).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QRectF, Qt
from PySide6.QtGui import QPainter, QPixmap, QTransform

#: Points per chunk: the work an append repeats; a paint loops over chunks in view.
CHUNK = 256
#: Fraction of the data span reserved around the bounding rectangle when it must grow, so it
#: grows rarely (growing repaints the whole item once).
_RESERVE = 0.5


def peak_groups(x: np.ndarray, ys: tuple[np.ndarray, ...], per_group: int):
    """Cut points into groups of ``per_group`` consecutive points and keep each group's ends
    and extremes (pyqtgraph's "peak" downsampling, by point count).

    Parameters
    ----------
    x : ndarray, shape (n,)
    ys : tuple of ndarray, each shape (n,)
    per_group : int
        Points per group, at least 1 (the last group may be shorter).

    Returns
    -------
    x_first, x_last : ndarray, shape (m,)
        x of each group's first and last point, m = ceil(n / per_group).
    lows, highs : list of ndarray, shape (m,)
        Minimum and maximum of each of ``ys`` over each group.
    """
    starts = np.arange(0, x.size, per_group)
    ends = np.minimum(starts + per_group, x.size) - 1
    lows = [np.minimum.reduceat(y, starts) for y in ys]
    highs = [np.maximum.reduceat(y, starts) for y in ys]
    return x[starts], x[ends], lows, highs


def peak_line(x: np.ndarray, y: np.ndarray, per_group: int) -> tuple[np.ndarray, np.ndarray]:
    """A polyline through each group's minimum and maximum (see :func:`peak_groups`), from
    the first point to the last exactly, so that every peak of ``y`` is drawn.

    Returns
    -------
    x, y : ndarray, shape (2 * m + 2,)
    """
    if per_group <= 1:
        return x, y
    x_first, _, (low,), (high,) = peak_groups(x, (y,), per_group)
    xs = np.concatenate(([x[0]], np.repeat(x_first, 2), [x[-1]]))
    ys = np.concatenate(([y[0]], np.column_stack((low, high)).ravel(), [y[-1]]))
    return xs, ys


def peak_band(x: np.ndarray, low: np.ndarray, high: np.ndarray, per_group: int):
    """The outline of the band between ``low`` and ``high``: upper edge forwards, lower edge
    backwards; with ``per_group`` > 1 the envelope of each group (its lowest low and highest
    high over the group's whole x extent), so the band covers every point's interval.

    Returns
    -------
    x, y : ndarray
        A closed polygon's vertices.
    """
    if per_group <= 1:
        return np.concatenate((x, x[::-1])), np.concatenate((high, low[::-1]))
    x_first, x_last, (lows, _), (_, highs) = peak_groups(x, (low, high), per_group)
    xs = np.column_stack((x_first, x_last)).ravel()
    top = np.repeat(highs, 2)
    bottom = np.repeat(lows, 2)
    return np.concatenate((xs, xs[::-1])), np.concatenate((top, bottom[::-1]))


class _AppendItem(pg.GraphicsObject):
    """Append-only points (x and ``COLUMNS`` values each) drawn chunk by chunk.

    ``_raw`` holds the values given; ``_shown`` the same in the plot's coordinates (log10
    on a log axis, see :meth:`setLogMode`).
    """

    COLUMNS = 1
    #: Device pixels drawn beyond a point (pen width and rounding; a symbol's half size).
    PAD_PX = 3.0

    def __init__(self):
        super().__init__()
        # Qt then tells paint() the exposed rectangle, so a paint can skip chunks outside it.
        self.setFlag(self.GraphicsItemFlag.ItemUsesExtendedStyleOption)
        self._log = (False, False)
        self._reset()

    def _reset(self) -> None:
        self._n = 0
        self._raw = np.empty((1 + self.COLUMNS, 64))
        self._shown = np.empty_like(self._raw)
        self._chunk_bounds = np.empty((0, 4))     # x min, x max, y min, y max of each chunk
        self._drawn: dict[int, tuple[int, object]] = {}   # chunk -> (per_group, polygon)
        self._rect = QRectF()

    # -- data --------------------------------------------------------------------------------
    def clear(self) -> None:
        """Forget every point."""
        if self._n:
            self.prepareGeometryChange()
            self._reset()
            self.informViewBoundsChanged()
            self.update()

    def append(self, x: np.ndarray, *columns: np.ndarray) -> None:
        """Add points at the end and repaint only what they add.

        Parameters
        ----------
        x : ndarray
        *columns : ndarray
            ``COLUMNS`` arrays of values, same length as ``x``; all finite.
        """
        x = np.asarray(x, dtype=float)
        k = x.size
        if k == 0:
            return
        old = self._n
        if old + k > self._raw.shape[1]:
            size = max(2 * self._raw.shape[1], old + k)
            for name in ("_raw", "_shown"):
                grown = np.empty((1 + self.COLUMNS, size))
                grown[:, :old] = getattr(self, name)[:, :old]
                setattr(self, name, grown)
        new = slice(old, old + k)
        self._raw[0, new] = x
        for row, values in enumerate(columns, start=1):
            self._raw[row, new] = values
        self._shown[:, new] = self._to_plot(self._raw[:, new])
        self._n = old + k
        first = max(old - 1, 0)
        chunk = first // CHUNK
        self._update_chunks(chunk)
        if self._n - 1 >= (chunk + 1) * CHUNK:
            # The open chunk closed: from now on it may be drawn downsampled, so all of it
            # is repainted once (the screen shows what a full repaint would).
            first = chunk * CHUNK
        self._repaint(first)

    def _to_plot(self, raw: np.ndarray) -> np.ndarray:
        shown = raw.copy()
        if self._log[0]:
            shown[0] = np.log10(shown[0])
        if self._log[1]:
            shown[1:] = np.log10(shown[1:])
        return shown

    def _chunk_slice(self, c: int) -> slice:
        return slice(c * CHUNK, min((c + 1) * CHUNK, self._n - 1) + 1)

    def _update_chunks(self, first: int) -> None:
        count = max(-(-(self._n - 1) // CHUNK), 1)
        bounds = np.empty((count, 4))
        bounds[:first] = self._chunk_bounds[:first]
        for c in range(first, count):
            part = self._shown[:, self._chunk_slice(c)]
            bounds[c] = part[0].min(), part[0].max(), part[1:].min(), part[1:].max()
            self._drawn.pop(c, None)
        self._chunk_bounds = bounds

    def _repaint(self, first: int) -> None:
        """Ask for a repaint of the segments from point ``first`` on (all of them if the
        bounding rectangle had to grow)."""
        part = self._shown[:, first:self._n]
        x0, x1, y0, y1 = part[0].min(), part[0].max(), part[1:].min(), part[1:].max()
        self.informViewBoundsChanged()
        r = self._rect
        # By coordinates: QRectF.contains is False for a rectangle of zero height (a flat run).
        if r.isValid() and r.left() <= x0 and x1 <= r.right() and r.top() <= y0 \
                and y1 <= r.bottom():
            pad_x, pad_y = self.PAD_PX * self.pixelWidth(), self.PAD_PX * self.pixelHeight()
            self.update(QRectF(x0 - pad_x, y0 - pad_y, x1 - x0 + 2 * pad_x, y1 - y0 + 2 * pad_y))
            return
        b = self._chunk_bounds
        low, high = b.min(axis=0), b.max(axis=0)
        span_x = max(high[1] - low[0], abs(high[1]) * 1e-3, 1e-12)
        span_y = max(high[3] - low[2], abs(high[3]) * 1e-3, 1e-12)
        self.prepareGeometryChange()
        self._rect = QRectF(low[0] - _RESERVE * span_x, low[2] - _RESERVE * span_y,
                            (1 + 2 * _RESERVE) * span_x, (1 + 2 * _RESERVE) * span_y)
        self.update()

    def reserve(self, rect: QRectF) -> None:
        """Take ``rect`` (plot coordinates) into the bounding rectangle, so that points
        appended inside it repaint only their segments (a run whose range is known)."""
        grown = self._rect.united(rect) if self._rect.isValid() else QRectF(rect)
        if grown != self._rect:
            self.prepareGeometryChange()
            self._rect = grown

    def setLogMode(self, x: bool, y: bool) -> None:
        """Show x and/or the values as log10 (called by the PlotItem on a log axis)."""
        if (x, y) == self._log:
            return
        self._log = (x, y)
        raw = self._raw[:, :self._n].copy()
        self.prepareGeometryChange()
        self._reset()
        self.append(raw[0], *raw[1:])
        self.update()

    # -- what the view asks --------------------------------------------------------------------
    def boundingRect(self) -> QRectF:
        return self._rect

    def dataBounds(self, ax: int, frac: float = 1.0, orthoRange=None):
        """The range of the shown x (``ax`` 0) or values (1), for the view's autorange."""
        if self._n == 0:
            return [None, None]
        shown = self._shown[:, :self._n]
        values = shown[0] if ax == 0 else shown[1:]
        if orthoRange is not None:
            other = shown[1:].min(axis=0) if ax == 0 else shown[0]
            inside = (other >= orthoRange[0]) & (other <= orthoRange[1])
            values = values[..., inside]
            if values.size == 0:
                return [None, None]
        return [float(values.min()), float(values.max())]

    def _chunks_to_paint(self, p, option) -> tuple[np.ndarray, float]:
        """The chunks meeting the region being repainted, and the x scale in pixels."""
        device = p.deviceTransform()
        scale_x, scale_y = abs(device.m11()), abs(device.m22())
        if self._n == 0 or scale_x == 0 or scale_y == 0:
            return np.empty(0, int), scale_x
        hit = self._chunks_in(self._exposed(p, option, device), self.PAD_PX / scale_x,
                              self.PAD_PX / scale_y)
        return hit, scale_x

    def paint(self, p, option, widget=None) -> None:
        hit, scale_x = self._chunks_to_paint(p, option)
        if hit.size == 0 or self._n < 2:
            return
        self._prepare(p)
        b = self._chunk_bounds
        for c in hit.tolist():
            part = self._chunk_slice(c)
            points = part.stop - part.start
            pixels = max((b[c, 1] - b[c, 0]) * scale_x, 1.0)
            # The open (last, growing) chunk is drawn whole: its grouping would change with
            # every point, and only its new part is repainted.
            closed = part.stop - part.start == CHUNK + 1
            per_group = 1 if points <= pixels or not closed else int(np.ceil(points / pixels))
            drawn = self._drawn.get(c)
            if drawn is None or drawn[0] != per_group:
                drawn = (per_group, self._polygon(self._shown[:, part], per_group))
                self._drawn[c] = drawn
            self._draw(p, drawn[1])

    def _exposed(self, p, option, device) -> np.ndarray:
        """The rectangles to paint, in item coordinates, shape (k, 4): x0, x1, y0, y1.

        Each rectangle of the region the view repaints (the paint engine's system clip), not
        only ``option.exposedRect``: that is their bounding rectangle, which for small
        updates in plots side by side spans most of every plot; all within the visible range.
        """
        area = option.exposedRect.normalized()
        view = self.viewRect()
        if view is not None:
            area = area.intersected(view)
        region = p.paintEngine().systemClip()
        rects = [area]
        inverse, invertible = device.inverted()
        if invertible and region.rectCount() > 1:
            rects = [inverse.mapRect(QRectF(r)).intersected(area) for r in region]
        return np.array([(r.left(), r.right(), r.top(), r.bottom()) for r in rects
                         if not r.isEmpty()]).reshape(-1, 4)

    def _chunks_in(self, areas: np.ndarray, pad_x: float, pad_y: float) -> np.ndarray:
        """Indices of the chunks meeting any of ``areas`` (widened by the pads)."""
        b = self._chunk_bounds[:, :, None]
        a = areas.T[None, :, :]
        meets = ((b[:, 1] >= a[:, 0] - pad_x) & (b[:, 0] <= a[:, 1] + pad_x)
                 & (b[:, 3] >= a[:, 2] - pad_y) & (b[:, 2] <= a[:, 3] + pad_y))
        return np.flatnonzero(meets.any(axis=1))

    def drawn_points(self, chunk: int) -> np.ndarray | None:
        """The vertices (shape (n, 2), plot coordinates) the last paint drew for ``chunk``;
        None if it was not drawn since it last changed."""
        drawn = self._drawn.get(chunk)
        return None if drawn is None else pg.functions.ndarray_from_qpolygonf(drawn[1]).copy()

    def _polygon(self, shown: np.ndarray, per_group: int):
        raise NotImplementedError

    def _prepare(self, p) -> None:
        raise NotImplementedError

    def _draw(self, p, polygon) -> None:
        raise NotImplementedError


class AppendCurve(_AppendItem):
    """A line through finite points given in drawing order, appended with :meth:`append`.

    Attributes
    ----------
    opts : dict
        ``pen``, what a legend's sample draws.
    """

    COLUMNS = 1

    def __init__(self, pen):
        super().__init__()
        self.opts = {"pen": pg.mkPen(pen)}

    @property
    def xData(self) -> np.ndarray:
        """x of every point given (not log-transformed)."""
        return self._raw[0, :self._n].copy()

    @property
    def yData(self) -> np.ndarray:
        return self._raw[1, :self._n].copy()

    def getData(self) -> tuple[np.ndarray, np.ndarray]:
        return self.xData, self.yData

    def set_pen(self, pen) -> None:
        """Draw the line (and its legend sample) with ``pen``."""
        self.opts["pen"] = pg.mkPen(pen)
        self.update()

    def set_data(self, x: np.ndarray, y: np.ndarray) -> None:
        """Replace every point (a curve drawn once, such as an earlier run)."""
        self.clear()
        self.append(x, y)

    def _polygon(self, shown, per_group):
        return pg.functions.arrayToQPolygonF(*peak_line(shown[0], shown[1], per_group))

    def _prepare(self, p) -> None:
        p.setPen(self.opts["pen"])

    def _draw(self, p, polygon) -> None:
        p.drawPolyline(polygon)


class Edge(NamedTuple):
    """One edge of a band: x and its values, as given."""

    x: np.ndarray
    y: np.ndarray

    def getData(self) -> tuple[np.ndarray, np.ndarray]:
        return self.x, self.y


class AppendBand(_AppendItem):
    """A filled band between a lower and an upper value per x, appended with :meth:`append`
    (``x, lower, upper``)."""

    COLUMNS = 2

    def __init__(self, brush):
        super().__init__()
        self._brush = pg.mkBrush(brush)

    @property
    def lower(self) -> Edge:
        return Edge(self._raw[0, :self._n].copy(), self._raw[1, :self._n].copy())

    @property
    def upper(self) -> Edge:
        return Edge(self._raw[0, :self._n].copy(), self._raw[2, :self._n].copy())

    def _polygon(self, shown, per_group):
        return pg.functions.arrayToQPolygonF(*peak_band(shown[0], shown[1], shown[2], per_group))

    def _prepare(self, p) -> None:
        p.setPen(Qt.PenStyle.NoPen)
        p.setBrush(self._brush)

    def _draw(self, p, polygon) -> None:
        p.drawPolygon(polygon)


class AppendMarks(_AppendItem):
    """A symbol at each point (never downsampled: each mark is a point to look at).

    Attributes
    ----------
    opts : dict
        ``symbol``, ``size`` (px), ``pen``, ``brush``: what a legend's sample draws.
    """

    COLUMNS = 1

    def __init__(self, symbol: str, size: int, pen):
        super().__init__()
        self.opts = {"symbol": symbol, "size": size, "pen": pg.mkPen(pen), "brush": None}
        self.PAD_PX = size / 2 + 2
        # The symbol drawn once; a paint copies it to each mark's pixel.
        side = size + 4
        self._sprite = QPixmap(side, side)
        self._sprite.fill(Qt.GlobalColor.transparent)
        painter = QPainter(self._sprite)
        painter.translate(side / 2, side / 2)
        pg.graphicsItems.ScatterPlotItem.drawSymbol(painter, symbol, size, self.opts["pen"],
                                                     pg.mkBrush(None))
        painter.end()

    def getData(self) -> tuple[np.ndarray, np.ndarray]:
        return self._raw[0, :self._n].copy(), self._raw[1, :self._n].copy()

    def paint(self, p, option, widget=None) -> None:
        hit, _ = self._chunks_to_paint(p, option)
        if hit.size == 0:
            return
        shown = np.concatenate([self._shown[:, self._chunk_slice(c)] for c in hit], axis=1)
        world = p.transform()
        px = world.m11() * shown[0] + world.m21() * shown[1] + world.dx()
        py = world.m12() * shown[0] + world.m22() * shown[1] + world.dy()
        half = self._sprite.width() / 2
        p.save()
        p.setTransform(QTransform())          # pixels: the sprite is not scaled
        for x, y in zip(px.tolist(), py.tolist()):
            p.drawPixmap(round(x - half), round(y - half), self._sprite)
        p.restore()
