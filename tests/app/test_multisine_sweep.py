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


def test_a_late_digitizer_reply_costs_its_record_which_is_measured_again(
        start_simulated_rig, open_rig_on, tmp_path, caplog):
    """A waveform transfer of the measurement's record answered past its due time: the
    reply guard switched the drive off meanwhile, so that record is not used; the drive goes
    back on, settles and the record is taken again (one more record's time)."""
    from effmass.simulators.faults import Fault

    times = {}
    for late in (False, True):
        simulated = start_simulated_rig(preset="tungsten", fast=True, seed=0)
        if late:
            # DATA? 1-3 fetch the one-period probe record, 4 the measurement's first channel.
            fault = simulated.faults["digitizer"].add(Fault("delay", match=r"DATA\?", at=4,
                                                            duration_s=1.5))
        out = tmp_path / f"ms-{late}.h5"
        result = _measure(simulated, open_rig_on(simulated), out)
        with h5py.File(out, "r") as f:
            meta = json.loads(f[layout.RUN].attrs["metadata_json"])
        times[late] = result.sweep_s
        assert meta["late_replies"] == int(late)
        assert not any(result.distortion_flagged) and not simulated.generator.output_on
        run = read_run(out)
        z = np.abs(run.mass - simulated.plant.true_mass(run.f_hz)) / run.mass_std
        assert np.median(z) < 1.2
    assert len(fault.fired) == 1 and "measured again" in caplog.text
    record_s = MultisineOptions().periods * 0.2
    assert times[True] > times[False] + record_s


def test_a_target_uncertainty_asks_for_more_periods_while_they_lower_the_fits_std(
        start_simulated_rig, open_rig_on, tmp_path):
    """Far below what noise alone sets: periods are added up to ``max_periods`` or until they
    stop lowering the std; within reach of the first record: no period more."""
    simulated = start_simulated_rig(preset="tungsten", fast=True, seed=0)
    rig = open_rig_on(simulated)
    for target, name in ((1e-7, "far"), (0.5, "near")):
        # 14: more than one record holds (8 periods of 8000 samples): the periods come in two.
        options = MultisineOptions(target_rel_std=target, max_periods=14)
        _measure(simulated, rig, tmp_path / f"{name}.h5", options)
        with h5py.File(tmp_path / f"{name}.h5", "r") as f:
            meta = json.loads(f[layout.RUN].attrs["metadata_json"])
        assert meta["target_rel_std"] == target and 0 < meta["achieved_rel_std"]
        if name == "near":
            assert meta["periods"] == options.periods and meta["achieved_rel_std"] <= target
        else:
            assert options.periods < meta["periods"] <= options.max_periods
            assert meta["achieved_rel_std"] > target
