"""The multisine mode on the simulated rig, whose scope runs on its own clock (a few ppm off
the generator's) with its converter's noise: a linear plant raises no distortion flag, the
clock's offset is found, M per line keeps the plant's truth within its std."""

import json

import h5py
import numpy as np
import pytest

from effmass.app.multisine_sweep import MultisineOptions, measure_multisine
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.storage import layout
from effmass.app.storage.reader import read_run
from effmass.app.storage.sample import Sample

BAND = FrequencyPlan(start_hz=1000.0, stop_hz=6000.0)


def _measure(simulated, rig, out, options=None):
    sample = Sample(material="tungsten", static_mass_kg=simulated.plant.sample.static_mass_kg)
    return measure_multisine(rig, out, BAND, SweepSettings(), options or MultisineOptions(),
                             sample=sample, cup_mass=simulated.plant.cup_mass_kg)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_linear_plant_seen_by_a_scope_on_its_own_clock_shows_no_distortion(
        seed, start_simulated_rig, open_rig_on, tmp_path):
    simulated = start_simulated_rig(preset="tungsten", fast=True, seed=seed)
    truth_e = simulated.digitizer.frontend.clock_error
    assert 1e-7 < abs(truth_e) < 3e-6 and simulated.digitizer.frontend.adc_noise_lsb > 0
    result = _measure(simulated, open_rig_on(simulated), tmp_path / "ms.h5")
    assert not any(result.distortion_flagged)
    with h5py.File(tmp_path / "ms.h5", "r") as f:
        meta = json.loads(f[layout.RUN].attrs["metadata_json"])
    assert abs(meta["clock_error"] - truth_e) < 4 * meta["clock_error_std"] < 1e-8
    run = read_run(tmp_path / "ms.h5")
    z = np.abs(run.mass - simulated.plant.true_mass(run.f_hz)) / run.mass_std
    assert np.median(z) < 1.2 and np.quantile(z, 0.99) < 4.5
    assert not simulated.generator.output_on
