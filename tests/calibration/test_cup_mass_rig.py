"""Cup mass from a sweep of the simulated empty cup, then the known-mass check with it."""

import pytest

from effmass.app.calibration.cup_mass import cup_mass_from_run
from effmass.app.calibration.sensor_check import check_known_mass
from effmass.app.recording import sweep_to_file
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import Sample
from tests.calibration.rig_helpers import PLAN, SETTINGS, flat_mass


def _sweep(rig, path, sample, cup_mass):
    sweep_to_file(rig, RunFileWriter(path, sample), PLAN, SETTINGS, cup_mass=cup_mass)
    return read_run(path)


def test_empty_cup_sweep_gives_the_plants_cup_mass_and_a_solid_mass_reads_true(tmp_path, start_simulated_rig,
                                                                               open_rig_on):
    simulator = start_simulated_rig(replay=flat_mass(0.0))
    run = _sweep(open_rig_on(simulator), tmp_path / "empty.h5", Sample("empty cup", None), 0.0)
    truth = simulator.plant.cup.mass_kg
    for form in ("constant", "table"):
        cal = cup_mass_from_run(run, form=form)
        assert cal.mass_kg == pytest.approx(truth, rel=2e-3)
        assert cal.std_kg < 1e-3 * truth
        assert cal.record.source == str(tmp_path / "empty.h5")

    known = 0.150
    solid_rig = open_rig_on(start_simulated_rig(replay=flat_mass(known)))
    solid = _sweep(solid_rig, tmp_path / "solid.h5", Sample("steel block", known), cal.mass_at)
    check = check_known_mass(solid.f_hz, solid.mass, known, tolerance=0.01)
    assert check.passed, check
    check.require()
