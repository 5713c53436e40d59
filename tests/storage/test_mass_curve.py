"""read_mass_curve: an overlay's frequencies and complex mass, as read_run reads them (the
files both refuse: test_reader_errors.py)."""

import numpy as np

from effmass.app.storage.reader import read_mass_curve, read_run


def test_the_curve_is_the_runs_frequencies_and_mass(finished_run):
    f_hz, mass = read_mass_curve(finished_run)
    run = read_run(finished_run)
    assert f_hz.size == run.completed_points > 0
    np.testing.assert_array_equal(f_hz, run.f_hz)
    np.testing.assert_array_equal(mass, run.mass)

