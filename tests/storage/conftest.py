"""Fixtures of the storage tests: a finished synthetic run file."""

import pytest

from effmass.app.storage.runfile import RunFileWriter
from tests.storage.synthetic_run import LOAD, SAMPLE, write_run

N_POINTS = 12


@pytest.fixture
def finished_run(tmp_path):
    """Path of a completed 12-point run written from synthetic events."""
    path = tmp_path / "run_01_44800Pa.h5"
    write_run(RunFileWriter(path, SAMPLE, LOAD), N_POINTS)
    return path
