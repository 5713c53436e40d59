"""Files that are not readable runs raise StorageError naming the file and what to do."""

import h5py
import numpy as np
import pytest

from effmass.app.errors import StorageError
from effmass.app.storage.reader import read_mass_curve, read_run
from effmass.app.storage.superblock import clear_write_flags, lookup3


def test_missing_file(tmp_path):
    with pytest.raises(StorageError, match="nope.h5 does not exist"):
        read_run(tmp_path / "nope.h5")


def test_random_bytes_are_not_a_run(tmp_path):
    path = tmp_path / "noise.h5"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(StorageError, match="noise.h5.*not an HDF5 run file"):
        read_run(path)


def test_a_truncated_run_file(finished_run):
    data = finished_run.read_bytes()
    finished_run.write_bytes(data[: len(data) // 3])
    with pytest.raises(StorageError, match=str(finished_run.name)):
        read_run(finished_run)


# The overlays' reader (frequencies and mass only) refuses these files as the full reader does.
READERS = pytest.mark.parametrize("read", [read_run, read_mass_curve])


@READERS
def test_an_hdf5_file_that_is_not_a_run(tmp_path, read):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(StorageError, match="other.h5 is not an effmass run file"):
        read(path)


@READERS
def test_a_run_missing_a_dataset(finished_run, read):
    with h5py.File(finished_run, "r+") as f:
        del f["entry/mass/M2"]
    with pytest.raises(StorageError, match="damaged or incomplete"):
        read(finished_run)


def test_lookup3_reproduces_the_superblock_checksum_hdf5_wrote(tmp_path):
    for i in range(3):
        path = tmp_path / f"f{i}.h5"
        with h5py.File(path, "w", libver="latest") as f:
            f["x"] = np.arange(10 * i + 1)
        block = path.read_bytes()[:48]
        assert lookup3(block[:44]) == int.from_bytes(block[44:], "little")
    assert clear_write_flags(tmp_path / "f0.h5") is False


def test_clearing_flags_of_a_non_hdf5_file(tmp_path):
    path = tmp_path / "text.h5"
    path.write_text("f,M1,M2\n")
    with pytest.raises(StorageError, match="not an HDF5 file"):
        clear_write_flags(path)


def test_damage_anywhere_is_read_or_a_storage_error(finished_run, tmp_path):
    data = finished_run.read_bytes()
    block = 2048
    for start in range(0, len(data), block):
        damaged = tmp_path / f"damaged_{start}.h5"
        noise = np.random.default_rng(start).bytes(min(block, len(data) - start))
        damaged.write_bytes(data[:start] + noise + data[start + len(noise):])
        try:
            run = read_run(damaged)
        except StorageError as exc:
            assert damaged.name in str(exc)
        else:
            assert run.completed_points >= 0
