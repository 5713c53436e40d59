"""``effmass sweep --mode multisine`` on the simulated rig: one run file of the multisine's
lines with the mode and the distortion per band, read by ``effmass analyze`` like any run,
M per line against the plant's truth within its std, and the shaker off at the end."""

import numpy as np
import pytest

from effmass.analysis.model import oscillator_pole, pole_expansion
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.spectrum import Spectrum
from effmass.app.spectra import spectrum_of
from effmass.app.storage.reader import read_run
from tests.cup_records import save_constant_cup
from tests.e2e.cli import effmass

BAND = ["--start-hz", "2000", "--stop-hz", "6000"]


def test_a_multisine_run_holds_every_line_with_its_std(capsys, simulated_rig,
                                                       simulated_rig_config, cup, tmp_path):
    out = tmp_path / "ms.h5"
    code, text, err = effmass(capsys, "sweep", "--rig", simulated_rig_config, "--cup-mass", cup,
                              "--out", out, "--mode", "multisine", *BAND,
                              "--static-mass-kg", simulated_rig.plant.sample.static_mass_kg)
    assert code == 0, err
    assert "multisine completed" in text
    run = read_run(out)
    meta = run.run["metadata"]
    assert meta["mode"] == "multisine" and run.plan["mode"] == "multisine"
    assert len(meta["distortion_flagged"]) == len(meta["distortion_band_edges_hz"]) - 1
    f = run.f_hz
    assert np.all(np.diff(f) > 0) and np.allclose(f % 10.0, 5.0)       # odd lines of 5 Hz
    assert f[0] >= 2000 and f[-1] <= 6000 and f.size > 250
    z = np.abs(run.mass - simulated_rig.plant.true_mass(f)) / run.mass_std
    assert np.median(z) < 1.5
    assert not simulated_rig.generator.output_on                       # made safe
    assert simulated_rig.generator.function == "SIN"
    code, out_text, err = effmass(capsys, "analyze", out)
    assert code in (0, 1) and "ms.h5" in out_text, err


def test_a_target_uncertainty_adds_periods_within_the_time_budget(capsys, start_simulated_rig,
                                                                tmp_path):
    """One clean mode (a replayed table) at a low drive, so that the fit's std of omega* is
    noise: asked for far less than it can reach, the multisine adds periods until the budget
    is spent and records the target, the budget, the std reached (that of the fit of its own
    lines) and why it stopped."""
    pole, residue = oscillator_pole(0.05, 3000.0, 8.0)
    f = np.linspace(10.0, 20000.0, 20000)
    sim = start_simulated_rig(replay=Spectrum(f, pole_expansion(2 * np.pi * f, [pole], [residue])),
                              fast=True)
    config = sim.write_config(tmp_path / "rig")
    cup_file = save_constant_cup(tmp_path / "cup.json", sim.plant.cup_mass_kg)
    out = tmp_path / "ms.h5"
    code, text, err = effmass(capsys, "sweep", "--rig", config, "--cup-mass", cup_file,
                              "--out", out, "--mode", "multisine", *BAND, "--max-drive-vpp", 0.05,
                              "--target-uncertainty", 1e-6, "--time-budget-s", 3)
    assert code == 0, err
    meta = read_run(out).run["metadata"]
    assert meta["target_rel_std"] == 1e-6 and meta["time_budget_s"] == 3.0
    assert meta["target_stop"] == "time budget spent" and meta["periods"] > 4
    assert meta["sweep_time_s"] <= 3.0 + 1e-9
    fit = fit_poles(spectrum_of(read_run(out)))
    assert meta["achieved_rel_std"] == pytest.approx(fit.abs_omega_star_std / fit.abs_omega_star,
                                                     rel=1e-6)
    assert f"{meta['periods']} periods (time budget spent)" in text
    assert not sim.generator.output_on


def test_combined_measures_by_the_stepped_sine_where_the_distortion_costs_information(
        capsys, start_simulated_rig, tmp_path):
    sim = start_simulated_rig(preset="tungsten", fast=True, seed=0, softening=0.02)
    config = sim.write_config(tmp_path / "rig")
    cup_file = save_constant_cup(tmp_path / "cup.json", sim.plant.cup_mass_kg)
    out = tmp_path / "c.h5"
    code, text, err = effmass(capsys, "sweep", "--rig", config, "--cup-mass", cup_file, "--out", out,
                              "--mode", "combined", *BAND,
                              "--static-mass-kg", sim.plant.sample.static_mass_kg)
    assert code == 0, err
    run = read_run(out)
    meta = run.run["metadata"]
    decision = meta["decision"]
    # (At the shaker's limits the softening sample distorts every band of so narrow a band,
    # omega*'s too: the stepped sine measures there, by the information criterion or, where
    # the lines show no resonance to weigh, on the standard grid of the distorted bands.)
    assert meta["mode"] == "combined" and meta["confirmed_bands_hz"]
    stepped = np.isclose(run.f_hz % 10.0, 0.0)                   # the standard grid's points
    inside = np.zeros(run.f_hz.size, bool)
    for lo, hi in meta["confirmed_bands_hz"]:
        inside |= (run.f_hz >= lo) & (run.f_hz < hi)
    assert np.all(inside[stepped]) and not np.any(inside[~stepped])
    assert meta["stepped_points"] == np.count_nonzero(stepped) > 0
    assert meta["multisine_lines"] == np.count_nonzero(~stepped)
    f_star = abs(sim.plant.sample.omega_star(sim.plant.sample_stress_pa)) / (2 * np.pi)
    assert any(lo <= f_star < hi for lo, hi in meta["confirmed_bands_hz"])
    grid = np.arange(2000.0, 6000.0 + 1e-6, 10.0)
    in_bands = sum(np.count_nonzero((grid >= lo) & (grid < hi))
                   for lo, hi in meta["confirmed_bands_hz"])
    if decision["rule"].startswith("no resonance"):
        assert meta["stepped_points"] == in_bands
    else:
        assert decision["rule"].startswith("stepped sine where the information")
        assert decision["predicted_rel_std_trusted"] > decision["target_rel_std"]
        assert meta["stepped_points"] < in_bands
    assert not sim.generator.output_on
    code, out_text, err = effmass(capsys, "analyze", out)
    assert code in (0, 1) and "c.h5" in out_text, err


def test_an_aborted_multisine_with_a_target_says_when_it_stopped(start_simulated_rig, open_rig_on,
                                                                 tmp_path):
    """Aborted at its first record, the run stopped before the target said why: the
    closing line of ``effmass sweep --mode multisine`` says it was aborted, not "(None)"."""
    from effmass.app.commands.adaptive import _target
    from effmass.app.events import LogMessage
    from effmass.app.multisine_sweep import MultisineOptions, measure_multisine
    from effmass.app.plan import FrequencyPlan, SweepSettings
    from effmass.app.storage.sample import Sample

    simulated = start_simulated_rig(preset="tungsten", fast=True, seed=0)
    options = MultisineOptions(target_rel_std=1e-3)

    def abort_at_first_record(run, start_index, metadata):
        run.subscribers.append(lambda event: isinstance(event, LogMessage) and run.abort("test"))
        return run.run(start_index, metadata)

    result = measure_multisine(open_rig_on(simulated), tmp_path / "ms.h5",
                               FrequencyPlan(start_hz=2000.0, stop_hz=6000.0), SweepSettings(),
                               options, sample=Sample(material="tungsten",
                                                 static_mass_kg=simulated.plant.sample.static_mass_kg),
                               cup_mass=simulated.plant.cup_mass_kg,
                               execute=abort_at_first_record)
    assert result.status == "aborted" and result.target_stop is None
    line = _target(options, result)
    assert line.endswith(f"for target 0.001 aborted after {result.periods} periods"), line
    assert "None" not in line
    assert not simulated.generator.output_on
