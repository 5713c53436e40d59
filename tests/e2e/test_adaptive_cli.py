"""``effmass sweep --mode adaptive`` on the simulated rig: stages, one run file of the
non-uniform grid with its mode and uncertainty, read by ``effmass analyze`` unchanged, and a
resume of an interrupted adaptive sweep."""

import json

import numpy as np
import pytest

from effmass.analysis.pole_fit import fit_poles
from effmass.app.adaptive_sweep import stage_folder
from effmass.app.cli import EXIT_OPERATOR_ERROR
from effmass.app.spectra import spectrum_of
from effmass.app.storage.reader import read_run
from tests.e2e.cli import effmass

BAND = ["--start-hz", "2800", "--stop-hz", "4600", "--step-hz", "20"]
WIDE = ["--start-hz", "2000", "--stop-hz", "6000", "--step-hz", "20"]   # 22 coarse points


def test_an_adaptive_sweep_stores_its_grid_mode_and_uncertainty(capsys, simulated_rig,
                                                                simulated_rig_config, cup,
                                                                tmp_path):
    out = tmp_path / "adaptive.h5"
    m0 = simulated_rig.plant.sample.static_mass_kg
    code, text, err = effmass(capsys, "sweep", "--rig", simulated_rig_config, "--cup-mass", cup,
                              "--out", out, "--static-mass-kg", m0, "--mode", "adaptive",
                              "--time-budget-s", "3", "--target-uncertainty", "0.001", *WIDE)
    assert code == 0, err
    assert "adaptive completed" in text
    run = read_run(out)
    meta = run.run["metadata"]
    assert meta["mode"] == "adaptive" and run.plan["mode"] == "adaptive"
    stages = meta["stages"]
    assert stages[0]["role"] == "coarse" and len(stages) >= 2
    assert sum(s["points"] for s in stages) == run.completed_points
    # The non-uniform grid as measured: ascending, distinct, on the standard grid of the band.
    grid = np.arange(2000.0, 6001.0, 20.0)
    assert np.all(np.diff(run.f_hz) > 0) and np.all(np.isin(run.f_hz, grid))
    assert np.unique(np.diff(run.f_hz)).size > 1 or run.completed_points == grid.size
    fit = fit_poles(spectrum_of(run))
    assert meta["achieved_rel_std"] == pytest.approx(fit.abs_omega_star_std / fit.abs_omega_star)
    truth = abs(simulated_rig.plant.sample.omega_star(simulated_rig.plant.sample_stress_pa))
    assert abs(fit.abs_omega_star - truth) < 5 * fit.abs_omega_star_std
    for s in stages:
        assert read_run(stage_folder(out) / s["file"]).status == "completed"
    code, _, err = effmass(capsys, "analyze", out, "--json", tmp_path / "a.json")
    assert code == 0, err
    result = json.loads((tmp_path / "a.json").read_text())
    assert result["runs"][0]["f_star_hz"] == pytest.approx(fit.f_star_hz)


def test_adaptive_options_need_the_adaptive_mode_and_a_stop(capsys, simulated_rig_config, cup,
                                                           tmp_path):
    code, _, err = effmass(capsys, "sweep", "--rig", simulated_rig_config, "--cup-mass", cup,
                           "--out", tmp_path / "a.h5", "--time-budget-s", "3", *BAND)
    assert code == EXIT_OPERATOR_ERROR and "--mode adaptive" in err
    code, _, err = effmass(capsys, "sweep", "--rig", simulated_rig_config, "--cup-mass", cup,
                           "--out", tmp_path / "a.h5", "--mode", "adaptive", *BAND)
    assert code == EXIT_OPERATOR_ERROR and "--target-uncertainty" in err
    assert not (tmp_path / "a.h5").exists() and not stage_folder(tmp_path / "a.h5").exists()


def test_an_interrupted_adaptive_sweep_resumes_at_its_stage(sim, tmp_path):
    """A stage aborted by the operator leaves the stages for a resume; the resumed sweep
    keeps the stages measured before and finishes into one run file."""
    from effmass.app.adaptive_sweep import AdaptiveOptions, AdaptiveSweep
    from effmass.app.plan import FrequencyPlan, SweepSettings
    from effmass.app.storage.sample import Sample

    simulated, rig = sim
    out = tmp_path / "a.h5"
    grid = FrequencyPlan(start_hz=2800.0, stop_hz=4600.0, step_hz=20.0)
    started = []

    def abort_second_stage(runner, start_index, metadata):
        started.append(metadata["stage_index"])
        if metadata["stage_index"] == 1:
            runner.abort("operator test")
        return runner.run(start_index=start_index, metadata=metadata)

    def sweep(execute=None):
        return AdaptiveSweep(rig, out, grid, SweepSettings(),
                             AdaptiveOptions(target_rel_std=1e-4, time_budget_s=2.0),
                             sample=Sample("tungsten", static_mass_kg=simulated.plant.sample.static_mass_kg),
                             cup_mass=simulated.plant.cup_mass_kg, execute=execute).run()

    first = sweep(abort_second_stage)
    assert first.status == "aborted" and started == [0, 1] and not out.exists()
    coarse = read_run(stage_folder(out) / "stage_00.h5")
    done = sweep()
    assert done.status == "completed" and out.exists()
    again = read_run(stage_folder(out) / "stage_00.h5")
    assert again.run["run_id"] == coarse.run["run_id"] and again.run["resume_count"] == 0
    assert read_run(stage_folder(out) / "stage_01.h5").run["resume_count"] == 1
    assert read_run(out).completed_points == sum(s.n_points for s in done.stages)


def new_campaign(capsys, rig, cup, tmp_path, plan):
    """``tmp_path/camp``: a tungsten campaign with ``plan`` and a press calibration of ``rig``."""
    camp = tmp_path / "camp"
    code, _, err = effmass(capsys, "calibrate-press", "--rig", rig, "--out",
                           tmp_path / "press.json", "--max-force-n", 3500)
    assert code == 0, err
    code, _, err = effmass(capsys, "campaign", "new", camp, "--material", "tungsten",
                           "--static-mass-kg", 0.1019, "--cup-mass", cup,
                           "--press", tmp_path / "press.json", *plan)
    assert code == 0, err
    return camp


def test_a_campaign_turn_in_adaptive_mode_is_a_run_of_the_campaign(capsys, simulated_rig_config,
                                                                   cup, tmp_path):
    rig, camp = simulated_rig_config, new_campaign(capsys, simulated_rig_config, cup, tmp_path,
                                                    BAND)
    code, out, err = effmass(capsys, "campaign", "turn", camp, "--rig", rig, "--turns", 0.3,
                             "--mode", "adaptive", "--time-budget-s", 2,
                             "--target-uncertainty", 0.001)
    assert code == 0, err
    assert "completed" in out
    entry = json.loads((camp / "campaign.json").read_text())["runs"][0]
    run = read_run(camp / entry["file"])
    assert run.run["metadata"]["mode"] == "adaptive"
    assert run.run["metadata"]["run_index"] == 1
    # (With no fit on the coarse pass of so narrow a band, the rest of the grid is filled in.)
    assert entry["completed_points"] == run.completed_points <= len(np.arange(2800, 4601, 20))
    assert sum(s["points"] for s in run.run["metadata"]["stages"]) == run.completed_points
    # On this 1.8 kHz band at 0.5 MPa the fit may leave structure (exit 1: analyze's "do not
    # use these poles" warning, which the run's final check also reports); either way the
    # file is read and fitted like a standard run's.
    code, out, err = effmass(capsys, "analyze", camp / entry["file"])
    assert code in (0, 1) and entry["file"] in out and "Hz" in out, err
    assert (code == 1) == ("WARNING" in out)
