"""An axis of log10 coordinates labelled with the values, at round values, never crowded.

pyqtgraph's log axes label decades and, inside a decade, every digit: on a short axis over
less than a decade (the M std plot, 80 px over 4e-5 to 1e-4 kg) the seven labels overlap,
and over a fraction of a decade (|f*| from 10 to 11 kHz) there is one label or none.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg

#: Room one tick label needs along a vertical / horizontal axis, px.
_LABEL_PX = {"vertical": 24, "horizontal": 80}
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def round_step(rough: float) -> float:
    """The 1, 2 or 5 times a power of ten at or just above ``rough`` (> 0)."""
    power = 10.0 ** np.floor(np.log10(rough))
    return next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= rough * (1 - 1e-9))


def log_ticks(low: float, high: float, most: int) -> np.ndarray:
    """At most ``most`` (>= 2) tick positions in log10 coordinates between ``low`` and
    ``high``, at round values: whole decades, 1-2-5 or every digit per decade, the densest
    of these that fits; evenly spaced round values where fewer than two of them fall inside."""
    decades = np.arange(np.floor(low), np.ceil(high) + 1)
    chosen = None
    for mantissas in ((1.0,), (1.0, 2.0, 5.0), tuple(range(1, 10))):
        ticks = np.log10(np.outer(10.0 ** decades, mantissas).ravel())
        ticks = ticks[(ticks >= low) & (ticks <= high)]
        if ticks.size > most:
            break
        chosen = ticks
    if chosen is None:          # even the decades are too many: every n-th one
        inside = decades[(decades >= low) & (decades <= high)]
        every = int(np.ceil(inside.size / most))
        return inside[np.mod(inside, every) == 0]
    if chosen.size >= 2:
        return chosen
    lo, hi = 10.0 ** low, 10.0 ** high
    step = round_step((hi - lo) / (2.5 * most))    # too dense: coarsen until it fits
    while True:
        values = np.arange(np.ceil(lo / step - 1e-9) * step, hi + step * 1e-9, step)
        if values.size <= most:
            return np.log10(values[values > 0])
        step = round_step(step * 1.01)


def value_text(x: float) -> str:
    """``x`` as a tick label: plain digits from 0.001 to 99999, else ``m·10ⁿ``."""
    if x == 0 or 1e-3 <= abs(x) < 1e5:
        text = f"{x:.4g}"
        return f"{x:.0f}" if "e" in text else text      # 1e+04 -> 10000
    mantissa, exponent = f"{x:.3e}".split("e")
    mantissa = mantissa.rstrip("0").rstrip(".")
    power = "10" + str(int(exponent)).translate(_SUPERSCRIPT)
    return power if mantissa == "1" else f"{mantissa}·{power}"


class LogValueAxis(pg.AxisItem):
    """An axis whose coordinates are log10 of the values it labels (see the module
    docstring); one level of ticks (the grid follows them)."""

    def tickValues(self, minVal, maxVal, size):
        low, high = sorted((float(minVal), float(maxVal)))
        if not (np.isfinite(low) and np.isfinite(high)) or high - low > 300 or high == low:
            return []
        kind = "vertical" if self.orientation in ("left", "right") else "horizontal"
        most = max(2, int(size // _LABEL_PX[kind]))
        return [(1.0, log_ticks(low, high, most).tolist())]

    def tickStrings(self, values, scale, spacing):
        return [value_text(10.0 ** v) for v in values]
