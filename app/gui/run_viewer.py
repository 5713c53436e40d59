"""Viewer of one run file: M1, M2 and quality against frequency, with the file's own units.

A finished file is read once (:func:`app.storage.reader.read_run`); with ``follow=True``
the file is watched through the SWMR reader (:class:`app.storage.reader.LiveRun`) while
another process writes it, refreshed on a timer until its status is final.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from PySide6.QtCore import Qt, QTimer
from PySide6.QtWidgets import QLabel, QMainWindow, QMessageBox, QSpinBox, QSplitter, QVBoxLayout, QWidget

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.errors import StorageError
from effmass.app.gui.app import qt_application
from effmass.app.gui.options import checked_positive
from effmass.app.gui.scope_view import ScopeView
from effmass.app.gui.sweep_plots import SweepPlots
from effmass.app.storage import layout
from effmass.app.storage.reader import LiveRun, RunData, dataset_units, read_raw_record, read_run

# Axis key of SweepPlots -> the dataset whose "units" attribute labels that axis.
_UNIT_SOURCES = {
    "f": layout.FREQUENCY.path,
    "M1": layout.M1.path,
    "M2": layout.M2.path,
    "snr_db": f"{layout.QUALITY}/snr_db_{SIGNAL_ROLES[0]}",
    "accel_ratio": f"{layout.QUALITY}/accel_ratio",
}


@contextlib.contextmanager
def _damage_is_storage_error(path: Path):
    """Damaged metadata can make h5py raise OSError or RuntimeError past the reader."""
    try:
        yield
    except (OSError, RuntimeError) as exc:
        raise StorageError(f"{path} is damaged ({exc}); restore it from a copy or "
                           "re-import its data") from None


def _describe(data: RunData) -> str:
    sample = data.sample
    parts = [Path(data.path).name, f"status {data.status}",
             f"{data.completed_points} of {data.run['planned_points']} points"]
    if "material" in sample:
        parts.append(str(sample["material"]))
    if "stress_pa" in sample:
        parts.append(f"stress {float(sample['stress_pa']):.4g} Pa")
    return "  |  ".join(parts)


class RunViewerWindow(QMainWindow):
    """Plots of one run file.

    Parameters
    ----------
    path : path-like
        The run file.
    follow : bool
        Watch the file while it is written (SWMR), refreshing every ``refresh_s``, until
        its status is no longer "running".
    refresh_s : float
        Refresh period when following, s.

    Raises
    ------
    StorageError
        The file is missing, not a run file, or damaged (the message says which and what
        to do); :func:`show_run_file` shows it in a message box.
    ConfigError
        ``refresh_s`` is not a positive number.
    """

    def __init__(self, path, *, follow: bool = False, refresh_s: float = 0.5, parent=None):
        super().__init__(parent)
        self.path = Path(path)
        self.error: StorageError | None = None
        self.error_box: QMessageBox | None = None
        self._timer = QTimer(self)
        refresh_ms = int(1000 * checked_positive("refresh_s", refresh_s, "s"))
        self._timer.setInterval(max(refresh_ms, 1))
        self._timer.timeout.connect(self.refresh)
        self._live: LiveRun | None = None
        try:
            with _damage_is_storage_error(self.path):
                # read_run first also when following: it refuses a truncated file, on which
                # an SWMR open (LiveRun) hangs in HDF5's metadata read retries.
                data = read_run(self.path)
                if follow:
                    self._live = LiveRun(self.path)
                units = dataset_units(self.path, _UNIT_SOURCES)
        except StorageError:
            self._stop_following()
            raise
        self.setWindowTitle(f"effmass: {self.path.name}")
        self.plots = SweepPlots(units)
        # The scope view of a stored point, when the run kept its raw records.
        self.scope = ScopeView()
        self.point_box = QSpinBox()
        self.point_box.setPrefix("raw record of point ")
        self.point_box.valueChanged.connect(self.show_raw_record)
        scope_pane = QWidget()
        pane = QVBoxLayout(scope_pane)
        pane.addWidget(self.point_box)
        pane.addWidget(self.scope, stretch=1)
        splitter = QSplitter(Qt.Orientation.Vertical)
        splitter.addWidget(self.plots)
        splitter.addWidget(scope_pane)
        scope_pane.setVisible(bool(data.run.get("raw_records")))
        self.setCentralWidget(splitter)
        self.info_label = QLabel()
        self.statusBar().addWidget(self.info_label, 1)
        self.resize(1100, 650)
        if follow:
            self._timer.start()
        self._show(data)

    @property
    def following(self) -> bool:
        """True while the viewer refreshes from a file being written."""
        return self._timer.isActive()

    def refresh(self) -> None:
        """Pick up the points written since the last refresh (follow mode)."""
        try:
            with _damage_is_storage_error(self.path):
                self._live.refresh()
                data = self._live.read()
        except StorageError as exc:
            self._fail(exc)
            return
        self._show(data)

    def _show(self, data: RunData) -> None:
        self.data = data
        snr = {c: data.quality[f"snr_db_{c}"] for c in SIGNAL_ROLES if f"snr_db_{c}" in data.quality}
        self.plots.set_data(data.f_hz, data.mass, data.mass_std, snr,
                            data.quality["accel_ratio"])
        self.info_label.setText(_describe(data))
        if data.run.get("raw_records") and data.completed_points:
            last = data.completed_points - 1
            self.point_box.setRange(0, last)
            if self.point_box.value() == last:
                self.show_raw_record(last)
            else:
                self.point_box.setValue(last)   # shows it
        if data.status != "running":
            self._stop_following()

    def show_raw_record(self, index: int) -> None:
        """Draw the stored raw record of point ``index`` in the scope view."""
        try:
            with _damage_is_storage_error(self.path):
                record = read_raw_record(self.path, index)
        except StorageError as exc:
            self._fail(exc)
            return
        if record is None:
            self.scope.show_record(1.0, {}, f"point {index}: no raw record stored")
        else:
            f = self.data.f_hz[index]
            self.scope.show_record(record.dt, record.volts,
                                   f"raw record of point {index} ({f:.1f} Hz), from the file")

    def _fail(self, exc: StorageError) -> None:
        """Keep what is shown, stop following and tell the operator why (non-modal)."""
        self._stop_following()
        self.error = exc
        self.info_label.setText(f"stopped following: {exc}")
        self.error_box = QMessageBox(QMessageBox.Icon.Critical, "effmass: run file", str(exc),
                                     parent=self)
        self.error_box.open()

    def _stop_following(self) -> None:
        self._timer.stop()
        if self._live is not None:
            self._live.close()
            self._live = None

    def closeEvent(self, event) -> None:
        self._stop_following()
        super().closeEvent(event)


def show_run_file(path, *, follow: bool = False) -> None:
    """Open a viewer of run file ``path`` and run the Qt event loop until it is closed.

    Raises
    ------
    StorageError
        After showing its message in a message box: the file cannot be shown.
    ConfigError
        There is no display to show the window on.
    """
    app = qt_application()
    try:
        window = RunViewerWindow(path, follow=follow)
    except StorageError as exc:
        QMessageBox.critical(None, "effmass: cannot open the run file", str(exc))
        raise
    window.show()
    app.exec()
