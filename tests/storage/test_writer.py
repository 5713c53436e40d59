"""The writer stores what the events say; the reader gives it back; bad use is refused."""

import dataclasses
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.app.errors import StorageError
from effmass.app.events import RunStop
from effmass.app.recording import RunRecorder
from effmass.app.spectra import spectrum_of
from effmass.app.storage.builder import check_free_space
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from tests.storage.conftest import N_POINTS
from tests.storage.synthetic_run import CUP, LOAD, SAMPLE, mass_at, point, run_start, write_run

ROOT = Path(__file__).resolve().parents[2]


def test_round_trip_of_points_quality_and_description(finished_run):
    run = read_run(finished_run)
    expected = [point(i) for i in range(N_POINTS)]
    np.testing.assert_allclose(run.f_hz, [p.frequency_hz for p in expected])
    np.testing.assert_allclose(run.mass, [mass_at(f) for f in run.f_hz])
    np.testing.assert_allclose(run.force, [p.force for p in expected])
    np.testing.assert_allclose(run.accel1, [p.accel1 for p in expected])
    np.testing.assert_allclose(run.time_s, [p.time_s for p in expected])
    np.testing.assert_array_equal(run.quality["overload_accel2"],
                                  [p.quality.overload["accel2"] for p in expected])
    np.testing.assert_array_equal(run.quality["retries"], [p.quality.retries for p in expected])
    assert run.status == "completed" and run.completed_points == N_POINTS
    assert run.sample["material"] == "tungsten" and run.sample["direction"] == "load"
    assert run.instruments["generator"].startswith("Agilent")
    assert run.calibrations == (CUP,)
    assert run.run["metadata"] == {"operator": "test"}
    assert not run.mass.flags.writeable and not run.quality["retries"].flags.writeable


def test_to_spectrum_carries_stress_and_static_mass(finished_run):
    spectrum = spectrum_of(read_run(finished_run))
    assert spectrum.stress_pa == LOAD.stress_pa
    assert spectrum.static_mass_kg == SAMPLE.static_mass_kg
    assert spectrum.f_hz.size == N_POINTS and spectrum.source == str(finished_run)
    np.testing.assert_allclose(spectrum.mass_std, 1e-4)


def test_aborted_run_keeps_its_points_and_status(tmp_path):
    path = tmp_path / "aborted.h5"
    writer = RunFileWriter(path, SAMPLE, LOAD)
    record = RunRecorder(writer)
    record(run_start(N_POINTS))
    for i in range(4):
        record(point(i))
    record(RunStop(status="aborted", reason="operator", n_points=4))
    run = read_run(path)
    assert run.status == "aborted" and run.completed_points == 4
    assert run.run["planned_points"] == N_POINTS
    assert not (tmp_path / "aborted.h5.lock").exists()


def test_existing_file_and_missing_folder_are_refused(finished_run, tmp_path):
    with pytest.raises(StorageError, match="already exists"):
        RunFileWriter(finished_run, SAMPLE, LOAD)
    with pytest.raises(StorageError, match="does not exist"):
        RunFileWriter(tmp_path / "nowhere" / "run.h5", SAMPLE, LOAD)


def test_folder_removed_before_the_run_starts(tmp_path):
    folder = tmp_path / "runs"
    folder.mkdir()
    writer = RunFileWriter(folder / "run.h5", SAMPLE, LOAD)
    record = RunRecorder(writer)
    folder.rmdir()
    with pytest.raises(StorageError, match=r"run\.h5.*writable"):
        record(run_start(N_POINTS))


def test_a_gap_in_the_point_indices_is_refused(tmp_path):
    writer = RunFileWriter(tmp_path / "gap.h5", SAMPLE, LOAD)
    record = RunRecorder(writer)
    record(run_start(N_POINTS))
    record(point(0))
    with pytest.raises(StorageError, match="point index 2 does not follow the 1 points"):
        record(point(2))
    writer.close("failed")


def test_an_io_error_mid_run_keeps_flushed_points(tmp_path, monkeypatch):
    path = tmp_path / "full.h5"
    writer = RunFileWriter(path, SAMPLE, LOAD)
    record = RunRecorder(writer)
    record(run_start(N_POINTS))
    for i in range(5):
        record(point(i))
        writer.flush()

    def no_space(self):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(h5py.File, "flush", no_space)
    record(point(5))
    with pytest.raises(StorageError, match="the 5 points flushed before are safe"):
        writer.flush()
    monkeypatch.undo()
    # Closing retries the point the failed flush held back, so it is kept too.
    writer.close()
    run = read_run(path)
    assert run.completed_points == 6 and run.status == "running"
    assert np.all(np.isfinite(run.mass))


def test_a_second_writer_cannot_open_a_run_in_progress(tmp_path):
    path = tmp_path / "busy.h5"
    writer = RunFileWriter(path, SAMPLE, LOAD)
    record = RunRecorder(writer)
    record(run_start(N_POINTS))
    record(point(0))
    with pytest.raises(StorageError, match="being written by another process"):
        RunFileWriter.resume(path, run_start(N_POINTS).plan.frequencies())
    writer.close("completed")


def test_calibrations_that_are_not_records_are_refused(tmp_path):
    with pytest.raises(StorageError, match="carries no CalibrationRecord"):
        RunFileWriter(tmp_path / "x.h5", SAMPLE, LOAD, calibrations=[0.05])


def test_resume_of_a_clean_partial_run_continues_at_its_count(tmp_path):
    path = tmp_path / "partial.h5"
    writer = RunFileWriter(path, SAMPLE, LOAD)
    write_run(writer, N_POINTS, stop_status=None)
    writer.close()
    with pytest.raises(StorageError, match="another plan"):
        RunFileWriter.resume(path, np.arange(3.0))
    resumed = RunFileWriter.resume(path, run_start(N_POINTS).plan.frequencies())
    assert resumed.resume_index == N_POINTS
    resumed.close("completed")
    with pytest.raises(StorageError, match="complete already"):
        RunFileWriter.resume(path, run_start(N_POINTS).plan.frequencies())


finite = st.floats(allow_nan=False, allow_infinity=False, width=64, min_value=-1e6, max_value=1e6)
number = st.one_of(finite, st.just(float("nan")))
phasor = st.builds(complex, finite, finite)


@settings(deadline=None, max_examples=15)
@given(force=phasor, mass=st.builds(complex, number, number), snr=number, retries=st.integers(0, 99),
       overload=st.booleans())
def test_any_point_values_round_trip(tmp_path_factory, force, mass, snr, retries, overload):
    path = tmp_path_factory.mktemp("rt") / "run.h5"
    base = point(0)
    quality = dataclasses.replace(base.quality, snr_db={"force": snr}, retries=retries,
                                  overload={"accel1": overload})
    event = dataclasses.replace(base, force=force, mass=mass, quality=quality)
    writer = RunFileWriter(path, SAMPLE, LOAD)
    record = RunRecorder(writer)
    record(run_start(2))
    record(event)
    writer.close("completed")
    run = read_run(path)
    np.testing.assert_array_equal(run.force, [force])
    np.testing.assert_array_equal(run.mass, [mass])
    np.testing.assert_array_equal(run.quality["snr_db_force"], [snr])
    np.testing.assert_array_equal(run.quality["snr_db_accel1"], [np.nan])  # not given
    assert run.quality["retries"][0] == retries and run.quality["overload_accel1"][0] == overload
    assert run.quality["overload_force"][0] == -1  # not given


def test_a_run_the_disk_cannot_hold_is_refused_before_it_starts(tmp_path):
    check_free_space(tmp_path / "run.h5", 1490)
    with pytest.raises(StorageError, match=r"MB free under .* needs about"):
        check_free_space(tmp_path / "run.h5", 10**13)


WRITE_LIMITED = """
import resource, signal, sys
from pathlib import Path
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (30_000, 30_000))
from effmass.app.errors import StorageError
from effmass.app.recording import RunRecorder
from effmass.app.storage.runfile import RunFileWriter
from tests.storage.synthetic_run import LOAD, SAMPLE, run_start
writer = RunFileWriter(Path(sys.argv[1]) / "run.h5", SAMPLE, LOAD)
record = RunRecorder(writer)
try:
    record(run_start(1490))
except StorageError as exc:
    print("StorageError:", exc)
"""


def test_a_failing_disk_while_creating_leaves_no_file(tmp_path):
    # The file-size limit makes the kernel refuse writes past 30 kB, as a full disk would.
    done = subprocess.run([sys.executable, "-c", WRITE_LIMITED, str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith("StorageError: creating ") and "free disk space" in done.stdout
    assert list(tmp_path.iterdir()) == []


def test_points_arriving_faster_than_writes_are_stored_in_blocks(tmp_path):
    from effmass.app.events import EventBus

    path = tmp_path / "fast.h5"
    writer = RunFileWriter(path, SAMPLE, LOAD)
    flushed_at_idle = []

    class Watcher:
        def __call__(self, event):
            pass

        def idle(self):
            flushed_at_idle.append(writer.completed_points)

    with EventBus([RunRecorder(writer), Watcher()]) as bus:
        bus.publish(run_start(N_POINTS))
        for i in range(N_POINTS):
            bus.publish(point(i))
        deadline = time.monotonic() + 60.0        # only a hang takes this long
        while N_POINTS not in flushed_at_idle and time.monotonic() < deadline:
            time.sleep(0.01)
        bus.publish(RunStop(status="completed", reason="", n_points=N_POINTS))
    # When the bus ran idle, everything it had delivered was flushed already.
    assert flushed_at_idle[-1] == N_POINTS
    run = read_run(path)
    assert run.completed_points == N_POINTS and run.status == "completed"
    np.testing.assert_allclose(run.mass, [point(i).mass for i in range(N_POINTS)])
