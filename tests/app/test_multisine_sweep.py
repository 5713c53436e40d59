"""The multisine mode on the simulated rig, whose scope runs on its own clock (a few ppm off
the generator's) with its converter's noise: a linear plant raises no distortion flag, the
clock's offset is found, M per line keeps the plant's truth within its std."""

import logging

import numpy as np
import pytest

from effmass.analysis.model import oscillator_pole, pole_expansion
from effmass.analysis.spectrum import Spectrum
from effmass.app.errors import PlanError
from effmass.app.multisine_sweep import LEVEL_ROUNDS, MultisineOptions, measure_multisine
from effmass.app.plan import FrequencyPlan, SweepSettings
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
    run = read_run(tmp_path / "ms.h5")
    meta = run.run["metadata"]
    assert abs(meta["clock_error"] - truth_e) < 4 * meta["clock_error_std"] < 1e-8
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
        run = read_run(out)
        meta = run.run["metadata"]
        times[late] = result.sweep_s
        assert meta["late_replies"] == int(late)
        assert not any(result.distortion_flagged) and not simulated.generator.output_on
        z = np.abs(run.mass - simulated.plant.true_mass(run.f_hz)) / run.mass_std
        assert np.median(z) < 1.2
    assert len(fault.fired) == 1 and "measured again" in caplog.text
    record_s = MultisineOptions().periods * 0.2
    assert times[True] > times[False] + record_s


def test_a_scope_clipping_in_every_record_ends_in_a_clear_error_with_the_output_off(
        start_simulated_rig, open_rig_on, tmp_path):
    """Every record clipped (the emulator's overload fault on every waveform fetch): no level
    is found within the rounds, which the error says with the last drive, the drive off."""
    from effmass.simulators.faults import Fault

    simulated = start_simulated_rig(preset="tungsten", fast=True, seed=0)
    simulated.faults["digitizer"].add(Fault("overload", match=r"DATA\?", probability=1.0,
                                            count=10_000))
    sample = Sample(material="tungsten", static_mass_kg=simulated.plant.sample.static_mass_kg)
    # From the smallest range, the rounds run out before the largest range is reached.
    settings = SweepSettings(initial_range_v=8e-3)
    with pytest.raises(PlanError, match=rf"no level .* in {LEVEL_ROUNDS} records \(last [0-9.]+ Vpp"):
        measure_multisine(open_rig_on(simulated), tmp_path / "ms.h5", BAND, settings,
                          MultisineOptions(), sample=sample, cup_mass=simulated.plant.cup_mass_kg)
    assert not simulated.generator.output_on


def _metadata(path):
    return read_run(path).run["metadata"]


def test_a_target_uncertainty_adds_the_periods_the_noise_part_of_the_std_asks_for(
        start_simulated_rig, open_rig_on, tmp_path):
    """One clean mode (a replayed table: the fit's std of omega* is noise) at a low level:
    asked for 0.8 of the std of 4 periods, the std says how many more periods it needs and
    they lower it; beyond one scope record they come in several."""
    pole, residue = oscillator_pole(0.05, 3000.0, 8.0)
    f = np.linspace(10.0, 20000.0, 20000)
    simulated = start_simulated_rig(replay=Spectrum(f, pole_expansion(2 * np.pi * f, [pole],
                                                                      [residue])), fast=True)
    rig = open_rig_on(simulated)
    four = MultisineOptions(peak_fraction=0.01, target_rel_std=0.5)
    _measure(simulated, rig, tmp_path / "four.h5", four)
    first = _metadata(tmp_path / "four.h5")
    assert first["periods"] == 4 and first["achieved_rel_std"] <= 0.5
    more = MultisineOptions(peak_fraction=0.01, target_rel_std=0.8 * first["achieved_rel_std"],
                            max_periods=20)
    _measure(simulated, rig, tmp_path / "more.h5", more)
    meta = _metadata(tmp_path / "more.h5")
    assert 4 < meta["periods"] <= 20 and meta["achieved_rel_std"] < first["achieved_rel_std"]


def test_no_periods_are_added_where_the_std_is_the_model_orders(start_simulated_rig,
                                                                open_rig_on, tmp_path, caplog):
    """On the preset (many modes, the std of omega* the model order's): a target far below
    it adds no period, and says why."""
    caplog.set_level(logging.INFO, logger="effmass.app.multisine_sweep")
    simulated = start_simulated_rig(preset="tungsten", fast=True, seed=0)
    _measure(simulated, open_rig_on(simulated), tmp_path / "far.h5",
             MultisineOptions(target_rel_std=1e-7))
    meta = _metadata(tmp_path / "far.h5")
    assert meta["periods"] == MultisineOptions().periods and meta["achieved_rel_std"] > 1e-7
    assert "not noise that more periods lower" in caplog.text
