"""The current run's per-point arrays as the windows draw them, filled from the runner's events.

One array per plotted quantity, in plan order (index), NaN where no point is measured yet;
the time left is extrapolated from the time spent running, pauses not counted.
"""

from __future__ import annotations

import time

import numpy as np

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.events import PointMeasured, RunStart

#: THD (ratio of harmonics 2..5 to the fundamental) above which a point is marked on the plot.
THD_MARK = 0.01


class LiveTrace:
    """Per-point arrays of the current run (see the module docstring).

    Attributes
    ----------
    f_hz, mass, mass_std, accel_ratio, drive_vpp : ndarray
        Hz, complex kg, kg, ratio, V peak-to-peak.
    snr_db : dict of role -> ndarray
        dB per signal role.
    overload, distorted, retried : ndarray of bool
        Any channel overloaded; THD above :data:`THD_MARK` on any channel; re-measured.
    """

    def __init__(self):
        self.start(None)

    def start(self, event: RunStart | None) -> None:
        n = event.plan.n_points if event is not None else 0
        self.n_planned = n
        self.f_hz = np.full(n, np.nan)
        self.mass = np.full(n, complex(np.nan, np.nan))
        self.mass_std = np.full(n, np.nan)
        self.snr_db = {c: np.full(n, np.nan) for c in SIGNAL_ROLES}
        self.accel_ratio = np.full(n, np.nan)
        self.drive_vpp = np.full(n, np.nan)
        self.overload = np.zeros(n, bool)
        self.distorted = np.zeros(n, bool)
        self.retried = np.zeros(n, bool)
        self.to_measure = n - (event.resume_index if event is not None else 0)
        self.measured = 0
        self.last: PointMeasured | None = None
        self._new: list[int] = []
        self._active_s = 0.0
        self._since: float | None = time.monotonic() if event is not None else None

    def add(self, p: PointMeasured) -> None:
        i, q = p.index, p.quality
        self.f_hz[i] = p.frequency_hz
        self.mass[i] = p.mass
        self.mass_std[i] = p.mass_std
        for channel, snr in q.snr_db.items():
            self.snr_db[channel][i] = snr
        self.accel_ratio[i] = q.accel_ratio
        self.drive_vpp[i] = q.drive_vpp
        self.overload[i] = any(q.overload.values())
        self.distorted[i] = any(t > THD_MARK for t in q.thd.values())
        self.retried[i] = q.retries > 0
        self.measured += 1
        self.last = p
        self._new.append(i)

    def take_new(self) -> np.ndarray:
        """Indices of the points added since the last call, in the order they came."""
        new, self._new = np.array(self._new, dtype=int), []
        return new

    def pause(self) -> None:
        """The run paused: the clock of the time-left estimate stops."""
        if self._since is not None:
            self._active_s += time.monotonic() - self._since
            self._since = None

    def resume(self) -> None:
        if self._since is None:
            self._since = time.monotonic()

    def running_s(self) -> float:
        """Wall time spent running (pauses excluded), s."""
        extra = time.monotonic() - self._since if self._since is not None else 0.0
        return self._active_s + extra

    def seconds_left(self) -> float | None:
        """Running time left at the rate measured so far (None before the first point)."""
        if not self.measured:
            return None
        return self.running_s() / self.measured * max(self.to_measure - self.measured, 0)
