"""The multisine and combined modes on ``campaign turn`` and ``demo``: a 2-stress campaign in
each mode, its run files with the mode recorded, analysed by ``effmass analyze`` unchanged,
and the resume of an interrupted multisine (measured again) and combined run (its stages kept)."""

import json

import pytest

from effmass.app.calibration.press import calibrate_press
from effmass.app.calibration.press_data import PressProcedure, record_press_cycle
from effmass.app.campaign import Campaign, RunEntry
from effmass.app.cli import EXIT_OPERATOR_ERROR
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.storage.reader import read_run
from effmass.app.storage.sample import Sample
from effmass.simulators.control import ControlClient
from tests.cup_records import constant_cup
from tests.e2e.cli import effmass
from tests.e2e.test_adaptive_cli import new_campaign

BAND = ["--start-hz", "2000", "--stop-hz", "8000", "--step-hz", "20"]


def _check_runs(folder, mode, n_runs):
    """The campaign's runs: completed, of ``mode``, each file with its mode and run index."""
    entries = json.loads((folder / "campaign.json").read_text())["runs"]
    assert [e["mode"] for e in entries] == [mode] * n_runs
    assert [e["status"] for e in entries] == ["completed"] * n_runs
    for e in entries:
        run = read_run(folder / e["file"])
        assert run.run["metadata"]["mode"] == mode and run.plan["mode"] == mode
        assert run.run["metadata"]["run_index"] == e["index"]
        assert run.completed_points == e["completed_points"] > 0
    return entries


@pytest.mark.parametrize("mode", ["multisine", "combined"])
def test_a_campaign_turn_in_each_mode_is_a_run_of_the_campaign(capsys, simulated_rig_config,
                                                               cup, tmp_path, mode):
    rig, camp = simulated_rig_config, new_campaign(capsys, simulated_rig_config, cup, tmp_path,
                                                    BAND)
    # The second turn with a (loose) target uncertainty: the multisine's, recorded with the
    # run in campaign.json and in the run file beside the std its fit reached.
    for turns, target in ((0.3, []), (0.6, ["--target-uncertainty", 0.5])):
        code, out, err = effmass(capsys, "campaign", "turn", camp, "--rig", rig,
                                 "--turns", turns, "--mode", mode, *target)
        assert code == 0, err
        assert "completed" in out
    entries = _check_runs(camp, mode, 2)
    assert [e["multisine"]["target_rel_std"] for e in entries] == [0, 0.5]
    meta = read_run(camp / entries[1]["file"]).run["metadata"]
    ms = meta if mode == "multisine" else meta["multisine"]
    assert ms["target_rel_std"] == 0.5 and 0 < ms["achieved_rel_std"] <= 0.5
    assert ms["target_stop"] == "target reached"
    code, out, err = effmass(capsys, "campaign", "status", camp)
    assert code == 0 and all(e["file"] in out for e in entries), err
    # (The fit on so narrow a band may leave structure: exit 1 is analyze's warning.)
    code, out, err = effmass(capsys, "analyze", camp, "--json", tmp_path / "a.json")
    assert code in (0, 1) and all(e["file"] in out for e in entries), err
    doc = json.loads((tmp_path / "a.json").read_text())
    assert [r["stress_pa"] for r in doc["runs"]] == pytest.approx([e["stress_pa"] for e in entries])
    assert all(r["f_star_hz"] > 0 for r in doc["runs"])


def test_a_mode_refuses_the_options_it_does_not_take(capsys, simulated_rig_config, tmp_path):
    code, _, err = effmass(capsys, "campaign", "turn", tmp_path / "c", "--rig",
                           simulated_rig_config, "--turns", 1, "--mode", "combined",
                           "--time-budget-s", 3)
    assert code == EXIT_OPERATOR_ERROR and len(err.strip().splitlines()) == 1
    assert "--mode combined" in err and "--mode adaptive or --mode multisine" in err


@pytest.mark.parametrize("mode", ["multisine", "combined"])
def test_the_demo_in_each_mode_measures_and_analyses_its_campaign(tmp_path, capsys, mode):
    out = tmp_path / "demo"
    code, stdout, err = effmass(capsys, "demo", "--out", out, "--stresses", 2,
                                "--step-hz", 100, "--mode", mode, "--target-uncertainty", 0.5)
    assert code == 0 and "Omega'" in stdout, err
    entries = _check_runs(out / "campaign", mode, 2)
    for e in entries:              # the target reached by each run's multisine, as recorded
        meta = read_run(out / "campaign" / e["file"]).run["metadata"]
        ms = meta if mode == "multisine" else meta["multisine"]
        assert ms["target_rel_std"] == 0.5 and 0 < ms["achieved_rel_std"] <= 0.5
    doc = json.loads((out / "analysis.json").read_text())
    assert len(doc["runs"]) == 2
    assert doc["runs"][1]["f_star_hz"] > doc["runs"][0]["f_star_hz"]    # stiffer when pressed
    assert entries[1]["stress_pa"] > 100 * entries[0]["stress_pa"]


@pytest.fixture
def soft_campaign(start_simulated_rig, open_rig_on, tmp_path):
    """A campaign on a rig whose sample softens with the drive (the multisine finds
    distortion, the combined mode confirms bands by the stepped sine), cap at 0.3 turns."""
    sim = start_simulated_rig(preset="tungsten", fast=True, seed=0, softening=0.02)
    rig = open_rig_on(sim)
    cup_mass = constant_cup(sim.plant.cup_mass_kg)
    press = calibrate_press(record_press_cycle(rig.press, rig.clock,
                                               PressProcedure(force_limit_n=2500.0)))
    campaign = Campaign.create(tmp_path / "c", Sample("tungsten", sim.plant.sample.static_mass_kg),
                               (cup_mass, press),
                               FrequencyPlan(start_hz=2000.0, stop_hz=6000.0, step_hz=20.0),
                               SweepSettings())
    control = ControlClient.from_address(sim.resources["control"])
    try:
        control.cap_turns = 0.3
    finally:
        control.close()
    return campaign, rig


def test_an_interrupted_combined_run_resumes_its_stepped_sine(soft_campaign):
    campaign, rig = soft_campaign
    stages = []

    def abort_stepped(runner, start_index, metadata):
        stages.append(metadata["stage"])
        if metadata["stage"] == "stepped":
            runner.abort("operator test")
        return runner.run(start_index=start_index, metadata=metadata)

    first = campaign.run_turn(rig, 0.3, mode="combined", execute=abort_stepped)
    assert stages == ["multisine", "stepped"] and first.status == "running"
    folder = campaign.folder / (first.file + ".stages")
    multisine = read_run(folder / "multisine.h5").run["run_id"]
    again = Campaign.open(campaign.folder)
    assert again.incomplete_run().mode == "combined"
    done = again.resume_incomplete(rig)
    assert done.status == "completed"
    assert read_run(folder / "multisine.h5").run["run_id"] == multisine       # not measured again
    assert read_run(folder / "stepped.h5").run["resume_count"] == 1
    run = read_run(campaign.folder / done.file)
    assert run.run["metadata"]["mode"] == "combined" and run.run["metadata"]["stepped_points"] > 0
    assert done.completed_points == run.completed_points
    assert len(again.spectra()) == 1


def test_an_interrupted_multisine_run_is_measured_again(soft_campaign):
    campaign, rig = soft_campaign
    load = campaign.load_for_turns(0.3)
    # What a crash mid-multisine leaves: the run listed as running, no run file (it is
    # written whole at the end).
    campaign.runs.append(RunEntry(index=1, file=f"run_01_{load.stress_pa:.0f}Pa.h5", turns=0.3,
                                  stress_pa=load.stress_pa, branch=load.branch, status="running",
                                  completed_points=0, mode="multisine"))
    campaign.save()
    again = Campaign.open(campaign.folder)
    done = again.resume_incomplete(rig)
    assert done.status == "completed" and done.mode == "multisine"
    run = read_run(campaign.folder / done.file)
    assert run.run["metadata"]["mode"] == "multisine"
    assert run.run["metadata"]["campaign_id"] == campaign.id
    assert again.incomplete_run() is None and len(again.spectra()) == 1


def test_a_combined_run_aborted_in_its_multisine_measures_the_multisine_again(soft_campaign):
    campaign, rig = soft_campaign

    def abort_multisine(runner, start_index, metadata):
        runner.abort("operator test")
        return runner.run(start_index=start_index, metadata=metadata)

    first = campaign.run_turn(rig, 0.3, mode="combined", execute=abort_multisine)
    assert first.status == "running" and not rig.generator.output
    folder = campaign.folder / (first.file + ".stages")
    aborted = read_run(folder / "multisine.h5")
    assert aborted.status == "aborted" and aborted.run["metadata"]["stop_reason"] == "operator test"
    done = campaign.resume_incomplete(rig)
    assert done.status == "completed"
    assert read_run(folder / "multisine.aborted.h5").run["run_id"] == aborted.run["run_id"]
    assert read_run(folder / "multisine.h5").status == "completed"
