"""read_mass_curve: an overlay's frequencies and complex mass, as read_run reads them."""

import h5py
import numpy as np
import pytest

from effmass.app.errors import StorageError
from effmass.app.storage.reader import read_mass_curve, read_run


def test_the_curve_is_the_runs_frequencies_and_mass(finished_run):
    f_hz, mass = read_mass_curve(finished_run)
    run = read_run(finished_run)
    assert f_hz.size == run.completed_points > 0
    np.testing.assert_array_equal(f_hz, run.f_hz)
    np.testing.assert_array_equal(mass, run.mass)


def test_a_run_missing_its_mass_is_a_storage_error(finished_run):
    with h5py.File(finished_run, "r+") as f:
        del f["entry/mass/M2"]
    with pytest.raises(StorageError, match="damaged or incomplete"):
        read_mass_curve(finished_run)


def test_a_file_that_is_not_a_run(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(StorageError, match="other.h5 is not an effmass run file"):
        read_mass_curve(path)
