"""The run-file viewer: files from the storage writer, followed live, and damaged files."""

import h5py
import numpy as np
import pytest
from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QApplication

from effmass.app.errors import StorageError
from effmass.app.events import RunStop
from effmass.app.gui.run_viewer import RunViewerWindow, show_run_file
from effmass.app.recording import RunRecorder
from effmass.app.runner import SweepRunner
from effmass.app.storage.runfile import RunFileWriter
from tests.gui.test_live_view import SAMPLE, SETTINGS, SHORT, Recorder
from tests.storage.synthetic_run import LOAD, mass_at, point, run_start
from tests.storage.synthetic_run import SAMPLE as SYNTHETIC_SAMPLE


def _viewer(qtbot, path, **options):
    window = RunViewerWindow(path, **options)
    qtbot.addWidget(window)
    return window


def _store(writer, indices):
    """Points as the event bus hands them over at a sweep's pace: each then flushed."""
    record = RunRecorder(writer)
    for i in indices:
        record(point(i))
        writer.flush()


def _xy(window, name):
    curve = window.plots.curves[name]    # the data given, before clipping and downsampling
    return curve.xData, curve.yData


def test_viewer_shows_a_run_measured_on_the_simulated_rig(qtbot, sim, tmp_path):
    simulated, rig = sim
    path = tmp_path / "run.h5"
    rec = Recorder()
    SweepRunner(rig, SHORT, SETTINGS, cup_mass=simulated.plant.cup_mass_kg, clock=rig.clock,
                subscribers=[rec, RunRecorder(RunFileWriter(path, SAMPLE))]).run()
    window = _viewer(qtbot, path)
    f = np.array([p.frequency_hz for p in rec.points])
    mass = np.array([p.mass for p in rec.points])
    for name, expected in (("M1", mass.real), ("M2", mass.imag),
                           ("snr_db_accel1", [p.quality.snr_db["accel1"] for p in rec.points])):
        x, y = _xy(window, name)
        np.testing.assert_array_equal(x, f)
        np.testing.assert_array_equal(y, expected)
    with h5py.File(path, "r") as stored:
        m2_units = stored["entry/mass/M2"].attrs["units"]
        f_units = stored["entry/mass/f"].attrs["units"]
    plots = window.plots.plots
    assert plots["M2"].getAxis("left").labelText == f"M2 ({m2_units})" == "M2 (kg)"
    assert plots["M2"].getAxis("bottom").labelText == f"frequency ({f_units})"
    assert f"status completed  |  {SHORT.n_points} of {SHORT.n_points} points" in \
        window.info_label.text()
    assert window.scope.parentWidget().isHidden()       # no raw records kept: no scope view
    assert not window.following


def test_viewer_follows_a_run_while_it_is_written(qtbot, tmp_path):
    path = tmp_path / "live.h5"
    writer = RunFileWriter(path, SYNTHETIC_SAMPLE, LOAD)
    record = RunRecorder(writer)
    record(run_start(10))
    _store(writer, range(3))
    window = _viewer(qtbot, path, follow=True, refresh_s=0.02)
    assert window.following and _xy(window, "M1")[0].size == 3
    _store(writer, range(3, 7))
    qtbot.waitUntil(lambda: _xy(window, "M1")[0].size == 7, timeout=2000)
    x, y = _xy(window, "M2")
    np.testing.assert_allclose(y, mass_at(x).imag)
    record(RunStop("aborted", "operator", 7))
    qtbot.waitUntil(lambda: not window.following, timeout=2000)
    assert "status aborted  |  7 of 10 points" in window.info_label.text()


def test_a_file_damaged_while_followed_stops_the_follow_with_a_message(qtbot, tmp_path):
    path = tmp_path / "live.h5"
    writer = RunFileWriter(path, SYNTHETIC_SAMPLE, LOAD)
    record = RunRecorder(writer)
    record(run_start(10))
    _store(writer, [0])
    window = _viewer(qtbot, path, follow=True, refresh_s=0.02)
    writer.close()
    size = path.stat().st_size
    with open(path, "r+b") as f:        # everything after the superblock overwritten
        f.seek(48)
        f.write(b"\xff" * (size - 48))
    qtbot.waitUntil(lambda: window.error is not None, timeout=2000)
    assert not window.following and str(path) in str(window.error)
    assert window.error_box.isVisible() and window.error_box.text() == str(window.error)
    assert _xy(window, "M1")[0].size == 1           # what was shown stays


@pytest.mark.parametrize("damage", ["garbage", "truncated", "missing"])
def test_a_bad_file_is_a_storage_error_naming_it(qtbot, tmp_path, damage):
    path = tmp_path / "bad.h5"
    if damage == "garbage":
        path.write_bytes(b"this is not HDF5\n" * 100)
    elif damage == "truncated":
        writer = RunFileWriter(path, SYNTHETIC_SAMPLE, LOAD)
        record = RunRecorder(writer)
        record(run_start(10))
        writer.close("completed")
        path.write_bytes(path.read_bytes()[:4096])
    for follow in (False, True):
        with pytest.raises(StorageError, match=str(path)):
            RunViewerWindow(path, follow=follow)


def test_damage_anywhere_in_a_run_file_is_shown_or_a_storage_error(qtbot, tmp_path):
    path = tmp_path / "run.h5"
    writer = RunFileWriter(path, SYNTHETIC_SAMPLE, LOAD)
    record = RunRecorder(writer)
    record(run_start(10))
    record(point(0))
    writer.close("completed")
    original = path.read_bytes()
    outcomes = set()
    for start in range(0, len(original), 2048):     # one damaged 512-byte block at a time
        damaged = bytearray(original)
        damaged[start:start + 512] = b"\xff" * 512
        path.write_bytes(damaged)
        try:
            RunViewerWindow(path).close()
            outcomes.add("shown")
        except StorageError as exc:
            assert str(path) in str(exc)
            outcomes.add("refused")
    assert "refused" in outcomes


def test_show_run_file_puts_the_error_in_a_message_box_and_raises(qtbot, tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("M1 M2\n1 2\n")
    shown = []

    def close_box():
        box = QApplication.activeModalWidget()
        shown.append(box.text())
        box.close()

    QTimer.singleShot(50, close_box)
    with pytest.raises(StorageError) as err:
        show_run_file(path)
    assert shown == [str(err.value)] and str(path) in shown[0]


def test_the_scope_view_shows_a_stored_runs_raw_records_offline(qtbot, sim, tmp_path):
    import dataclasses

    from effmass.app.events import StepRecord

    simulated, rig = sim
    path, records = tmp_path / "raw.h5", {}

    def keep(event):
        if isinstance(event, StepRecord):
            records[event.index] = event

    SweepRunner(rig, SHORT, dataclasses.replace(SETTINGS, keep_raw_records=True),
                cup_mass=simulated.plant.cup_mass_kg, clock=rig.clock,
                subscribers=[keep, RunRecorder(RunFileWriter(path, SAMPLE))]).run()
    window = _viewer(qtbot, path)                  # from the file alone: no rig involved
    last = SHORT.n_points - 1
    assert window.point_box.maximum() == last and window.point_box.value() == last
    for index in (last, 2):
        window.point_box.setValue(index)
        event = records[index]
        x, y = window.scope.curves["force"].getData()
        np.testing.assert_array_equal(y, np.asarray(event.volts["force"], np.float32))
        np.testing.assert_allclose(x[1] - x[0], event.dt)
        assert window.scope.caption.toPlainText().startswith(f"raw record of point {index} (")

