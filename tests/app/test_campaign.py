"""A campaign on the fast simulated rig: stress preview, load/unload runs, kill -9 and resume."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from effmass.app.calibration.cup_mass import calibrate_cup_mass, cup_mass_from_run
from effmass.app.calibration.press import calibrate_press
from effmass.app.calibration.press_data import PressProcedure, record_press_cycle
from effmass.app.campaign import Campaign
from effmass.app.commands.wiring import open_rig
from effmass.app.errors import CalibrationError, PlanError, StorageError
from effmass.app.events import LogMessage, PointMeasured
from effmass.app.plan import FrequencyPlan
from effmass.app.recording import sweep_to_file
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import Sample
from effmass.common.stress_path import LoadBranch
from effmass.simulators.control import ControlClient
from tests.calibration.rig_helpers import PLAN, SETTINGS, flat_mass

ROOT = Path(__file__).resolve().parents[2]


def _cup_mass(folder, rig):
    """Cup mass from a sweep of the simulated empty cup on ``rig``."""
    sweep_to_file(rig, RunFileWriter(folder / "empty_cup.h5", Sample("empty cup", None)), PLAN, SETTINGS)
    return cup_mass_from_run(read_run(folder / "empty_cup.h5"))


def _sample(simulator):
    model = simulator.plant.sample
    return Sample(material="tungsten powder", static_mass_kg=model.static_mass_kg,
                  size_m=150e-6, shape="irregular", coating="PDMS")


@pytest.fixture
def rig_and_calibrations(tmp_path, start_simulated_rig, open_rig_on, simulated_rig, simulated_rig_config):
    """The tungsten rig, opened, with its cup-mass and press calibrations."""
    cup = _cup_mass(tmp_path, open_rig_on(start_simulated_rig(replay=flat_mass(0.0))))
    with open_rig(simulated_rig_config) as rig:
        press = calibrate_press(record_press_cycle(rig.press, rig.clock,
                                                   PressProcedure(force_limit_n=2500.0)))
        yield simulated_rig, rig, simulated_rig_config, (cup, press)


def test_turns_preview_runs_on_both_branches_and_reopen(tmp_path, rig_and_calibrations):
    simulator, rig, _, calibrations = rig_and_calibrations
    campaign = Campaign.create(tmp_path / "c", _sample(simulator), calibrations, PLAN, SETTINGS)
    control = ControlClient.from_address(simulator.resources["control"])
    try:
        entries = []
        for turns in (1.0, 2.0, 1.5):
            preview = campaign.load_for_turns(turns)
            control.cap_turns = turns           # the operator's hand on the cap
            if preview.branch is LoadBranch.LOAD:     # the press map's load branch is the plant's
                assert preview.stress_pa == pytest.approx(control.stress_pa(), rel=0.01)
            entries.append(campaign.run_turn(rig, turns))
    finally:
        control.close()
    assert [e.branch for e in entries] == [LoadBranch.LOAD, LoadBranch.LOAD, LoadBranch.UNLOAD]
    assert all(e.status == "completed" and e.completed_points == PLAN.n_points for e in entries)
    assert entries[2].stress_pa < campaign.cap.stress_for_turns(1.5, LoadBranch.LOAD)
    assert entries[0].file == f"run_01_{entries[0].stress_pa:.0f}Pa.h5"

    run = read_run(tmp_path / "c" / entries[1].file)
    assert run.sample["stress_pa"] == entries[1].stress_pa
    assert run.sample["cap_turns"] == 2.0 and run.sample["direction"] == "load"
    assert {r.id for r in run.calibrations} == {r.id for r in campaign.records}
    # M = F/a - M_c: the sample's static mass shows at the low end of the sweep.
    assert run.mass[0].real == pytest.approx(simulator.plant.sample.static_mass_kg, rel=0.1)

    again = Campaign.open(tmp_path / "c")
    assert again.runs == campaign.runs and again.incomplete_run() is None
    spectra = again.spectra()
    assert [s.stress_pa for s in spectra] == [e.stress_pa for e in entries]
    with pytest.raises(CalibrationError, match="outside the calibrated range"):
        again.load_for_turns(50.0)
    with pytest.raises(StorageError, match="already holds a campaign"):
        Campaign.create(tmp_path / "c", _sample(simulator), calibrations, PLAN, SETTINGS)

    # A sweep refused before anything is stored leaves no run behind.
    too_high = FrequencyPlan(start_hz=1000.0, stop_hz=30000.0, step_hz=1000.0)
    other = Campaign.create(tmp_path / "d", _sample(simulator), calibrations, too_high, SETTINGS)
    with pytest.raises(PlanError, match="leave the rig range"):
        other.run_turn(rig, 1.0)
    assert Campaign.open(tmp_path / "d").runs == [] and not list((tmp_path / "d").glob("*.h5"))


def test_campaign_needs_static_mass_and_both_calibrations(tmp_path):
    f = np.array([100.0, 200.0])
    cup = calibrate_cup_mass(f, [0.05, 0.05], [1.0, 1.0], [1.0, 1.0])
    with pytest.raises(CalibrationError, match="static mass"):
        Campaign.create(tmp_path / "x", Sample("glass", None), [cup], PLAN, SETTINGS)
    with pytest.raises(CalibrationError, match="needs a press calibration"):
        Campaign.create(tmp_path / "x", Sample("glass", 0.05), [cup], PLAN, SETTINGS)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "campaign.json").write_text("{}")
    with pytest.raises(StorageError, match="not an effmass campaign"):
        Campaign.open(tmp_path / "bad")
    with pytest.raises(StorageError, match="cannot read campaign file"):
        Campaign.open(tmp_path / "nowhere")


def sweep_in_subprocess(folder: str, rig_config: str, turns: float) -> None:
    """Body of the process the kill test kills: one campaign sweep, printing "stored <n>"
    whenever the event bus runs idle after delivering n points (the writer, subscribed
    first, has flushed all but at most the last ``MIN_WRITE_INTERVAL_S`` of them)."""
    class Progress:
        stored = 0

        def __call__(self, event):
            if isinstance(event, PointMeasured):
                self.stored = event.index + 1
            elif isinstance(event, LogMessage):
                print(event.text, flush=True)

        def idle(self):
            print(f"stored {self.stored}", flush=True)

    campaign = Campaign.open(folder)
    with open_rig(rig_config) as rig:
        campaign.run_turn(rig, turns, progress=Progress())


def test_sigkill_mid_sweep_then_the_campaign_resumes(tmp_path, rig_and_calibrations, request):
    simulator, rig, rig_config, calibrations = rig_and_calibrations
    plan = FrequencyPlan(start_hz=500.0, stop_hz=1990.0, step_hz=10.0)
    folder = tmp_path / "c"
    Campaign.create(folder, _sample(simulator), calibrations, plan, SETTINGS)
    with ControlClient.from_address(simulator.resources["control"]) as control:
        control.cap_turns = 1.0
    rig.close()  # one controller per rig: the sweeping process must hold it alone
    code = ("from tests.app.test_campaign import sweep_in_subprocess as s; "
            f"s({str(folder)!r}, {str(rig_config)!r}, 1.0)")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    seen, stored = [], 0
    try:
        for line in proc.stdout:
            seen.append(line.strip())
            if seen[-1].startswith("stored "):
                stored = int(seen[-1].split()[1])
            if stored >= 21:
                os.kill(proc.pid, signal.SIGKILL)
                break
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
        errors = proc.stderr.read()
        proc.stdout.close()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL, (seen[-3:], errors)
    # The operator saw the stress before the sweep started.
    assert seen[0].startswith("cap at 1 turns: "), seen[:2]

    campaign = Campaign.open(folder)
    entry = campaign.incomplete_run()
    assert entry is not None and entry.status == "running"
    rig = open_rig(rig_config)
    request.addfinalizer(rig.close)
    partial = read_run(folder / entry.file)
    # The sweep went on between the line read last and the kill: the file may hold more
    # points than that line said, never all of them (killed mid-sweep), and none is torn.
    assert 0 < partial.completed_points < plan.n_points and stored < plan.n_points
    assert np.all(np.isfinite(partial.mass))
    with pytest.raises(StorageError, match="resume_incomplete"):
        campaign.run_turn(rig, 1.2)

    done = campaign.resume_incomplete(rig)
    assert done.status == "completed" and done.completed_points == plan.n_points
    run = read_run(folder / entry.file)
    assert run.run["resume_count"] == 1 and run.status == "completed"
    np.testing.assert_allclose(run.f_hz, plan.frequencies())
    assert np.all(np.isfinite(run.mass))
    # The points on both sides of the resume belong to one smooth curve.
    k = partial.completed_points
    assert abs(run.mass[k] - run.mass[k - 1]) < 0.05 * abs(run.mass[k - 1])
    assert Campaign.open(folder).incomplete_run() is None
