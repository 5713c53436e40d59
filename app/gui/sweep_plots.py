"""The plots of one sweep over frequency, shared by the live view and the run-file viewer.

M1 and M2 with a +-1 std band, the SNR per channel and the accelerometer ratio; the caller
gives the units for the axis labels (the runner's for the live view, the file's own for the
viewer) and the arrays to show.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pyqtgraph as pg

from effmass.app.channels import SIGNAL_ROLES

_CHANNEL_PENS = {"force": "#4c9be8", "accel1": "#e8574c", "accel2": "#5cc15c", "drive": "#b0b0b0"}


class SweepPlots(pg.GraphicsLayoutWidget):
    """M1 and M2 (with a +-1 std band) beside the SNR per channel and |a2/a1|, over frequency.

    Parameters
    ----------
    units : mapping
        Units for the axis labels, keys "f", "M1", "M2", "snr_db", "accel_ratio".

    Attributes
    ----------
    plots : dict of str -> PlotItem
        "M1", "M2", "snr_db", "accel_ratio".
    curves : dict of str -> PlotDataItem
        "M1", "M2", "accel_ratio" and "snr_db_<channel>" for each of ``app.channels.SIGNAL_ROLES``.
    """

    def __init__(self, units: Mapping[str, str], parent=None):
        super().__init__(parent)
        f_label = f"frequency ({units['f']})"
        titles = {"M1": f"M1 ({units['M1']})", "M2": f"M2 ({units['M2']})",
                  "snr_db": f"SNR ({units['snr_db']})",
                  "accel_ratio": f"accelerometer ratio |a2/a1| ({units['accel_ratio']})"}
        self.plots: dict[str, pg.PlotItem] = {}
        for (name, title), (row, col) in zip(titles.items(), ((0, 0), (1, 0), (0, 1), (1, 1))):
            plot = self.addPlot(row=row, col=col)
            plot.setLabel("left", title)
            plot.setLabel("bottom", f_label)
            plot.showGrid(x=True, y=True, alpha=0.3)
            if self.plots:
                plot.setXLink(self.plots["M1"])
            self.plots[name] = plot
        self.bands: dict[str, pg.ErrorBarItem] = {}
        self.curves: dict[str, pg.PlotDataItem] = {}
        for name in ("M1", "M2"):
            self.bands[name] = pg.ErrorBarItem(x=np.empty(0), y=np.empty(0), pen="#808080")
            self.plots[name].addItem(self.bands[name])
            self.curves[name] = self.plots[name].plot(pen="#f0c040")
        self.plots["snr_db"].addLegend(offset=(-10, 10))
        for channel in SIGNAL_ROLES:
            self.curves[f"snr_db_{channel}"] = self.plots["snr_db"].plot(
                pen=_CHANNEL_PENS[channel], name=channel)
        self.curves["accel_ratio"] = self.plots["accel_ratio"].plot(pen="#f0c040")

    def set_frequency_span(self, low_hz: float, high_hz: float) -> None:
        """Fix the shared frequency axis (the plan's span), so it does not jump per point."""
        self.plots["M1"].setXRange(low_hz, high_hz, padding=0.02)

    def set_data(self, f_hz: np.ndarray, mass: np.ndarray, mass_std: np.ndarray,
                 snr_db: Mapping[str, np.ndarray], accel_ratio: np.ndarray) -> None:
        """Show one value per frequency; NaN entries (not measured, or bad) are left out.

        Parameters
        ----------
        f_hz, mass, mass_std, accel_ratio : ndarray
            Frequency in Hz, complex mass in kg, its std in kg, |a2/a1|, one per point.
        snr_db : mapping of channel -> ndarray
            SNR per channel in dB; channels not given show no curve.
        """
        f_hz = np.asarray(f_hz, dtype=float)
        series = {"M1": np.real(mass), "M2": np.imag(mass), "accel_ratio": accel_ratio}
        series.update({f"snr_db_{c}": snr_db[c] for c in SIGNAL_ROLES if c in snr_db})
        for name, curve in self.curves.items():
            y = np.asarray(series.get(name, np.full(f_hz.shape, np.nan)), dtype=float)
            shown = np.isfinite(f_hz) & np.isfinite(y)
            curve.setData(f_hz[shown], y[shown])
        std = np.asarray(mass_std, dtype=float)
        for name, band in self.bands.items():
            y = series[name]
            shown = np.isfinite(f_hz) & np.isfinite(y) & np.isfinite(std)
            band.setData(x=f_hz[shown], y=y[shown], height=2 * std[shown])
