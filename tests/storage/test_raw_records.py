"""Raw records in the run file (settings.keep_raw_records): stored as the runner took them,
read back per point, continued by a resume, absent (and the file as before) by default."""

import h5py
import numpy as np
import pytest

from effmass.app.errors import StorageError
from effmass.app.events import StepRecord
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.recording import sweep_to_file
from effmass.app.storage import layout
from effmass.app.storage.reader import read_raw_record, read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import Sample

PLAN = FrequencyPlan(start_hz=2000.0, stop_hz=4000.0, step_hz=100.0)
RAW = SweepSettings(keep_raw_records=True)


class Records:
    """Subscriber keeping the runner's raw records by point index (the last one kept)."""

    def __init__(self):
        self.by_index = {}

    def __call__(self, event):
        if isinstance(event, StepRecord):
            self.by_index[event.index] = event


def _sweep(rig, path, settings, progress=None, writer=None, start_index=0, execute=None):
    writer = writer or RunFileWriter(path, Sample("tungsten powder", 0.1))
    return sweep_to_file(rig, writer, PLAN, settings, cup_mass=0.0551, progress=progress,
                         start_index=start_index, execute=execute)


def test_each_points_raw_record_is_stored_as_the_runner_took_it(sim, tmp_path):
    _, rig = sim
    path, seen = tmp_path / "raw.h5", Records()
    _sweep(rig, path, RAW, seen)
    run = read_run(path)
    assert run.run["raw_records"] and run.run["layout_version"] == layout.LAYOUT_VERSION == "1.3"
    assert sorted(seen.by_index) == list(range(PLAN.n_points))
    for i, event in seen.by_index.items():
        stored = read_raw_record(path, i)
        assert stored.dt == event.dt and set(stored.volts) == set(event.volts)
        for role, volts in event.volts.items():
            np.testing.assert_array_equal(stored.volts[role], np.asarray(volts, np.float32))
    with h5py.File(path, "r") as f:
        samples = f[layout.raw_channel("force")]
        assert samples.compression == "gzip" and samples.attrs["units"] == "V"
        assert f[layout.RAW_DT.path].attrs["units"] == "s"
    with pytest.raises(StorageError, match="point 99 is not stored"):
        read_raw_record(path, 99)


def test_raw_records_are_off_by_default_and_such_files_read_as_before(sim, tmp_path):
    _, rig = sim
    path = tmp_path / "plain.h5"
    _sweep(rig, path, SweepSettings())
    assert not read_run(path).run["raw_records"] and read_raw_record(path, 0) is None
    with h5py.File(path, "r+") as f:           # a file of the layout before raw records
        assert layout.RAW not in f
        f.attrs["layout_version"] = f[layout.RUN].attrs["layout_version"] = "1.2"
    old = read_run(path)
    assert old.run["layout_version"] == "1.2" and old.completed_points == PLAN.n_points


def test_a_resumed_run_continues_its_raw_records(sim, tmp_path):
    _, rig = sim
    path, seen = tmp_path / "resumed.h5", Records()

    def stop_at_8(runner, start_index, metadata):
        def abort_later(event):
            if isinstance(event, StepRecord) and event.index == 7:
                runner.abort("test: stop after point 7")
        runner.subscribers.append(abort_later)
        return runner.run(start_index=start_index, metadata=metadata)

    _sweep(rig, path, RAW, seen, execute=stop_at_8)
    kept = read_run(path).completed_points
    assert 8 <= kept < PLAN.n_points
    writer = RunFileWriter.resume(path, PLAN.frequencies())
    assert writer.keeps_raw_records
    _sweep(rig, path, RAW, seen, writer=writer, start_index=writer.resume_index)
    assert read_run(path).completed_points == PLAN.n_points
    for i in range(PLAN.n_points):
        stored = read_raw_record(path, i)
        np.testing.assert_array_equal(stored.volts["force"],
                                      np.asarray(seen.by_index[i].volts["force"], np.float32))
    with h5py.File(path, "r") as f:
        starts = f[layout.RAW_START.path][:]
    assert np.all(np.diff(starts) > 0)           # one record after the other, none overwritten
