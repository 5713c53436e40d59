"""A campaign follows no path out of its folder and appends only to its own run files.

Campaigns here are built from synthetic calibrations and run files written through the real
writer from synthetic events, so no rig is needed; ``campaign resume`` is pointed at a rig
whose instruments are a connection-counting listener, to show that a refusal comes before
any instrument is opened.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from effmass.app.calibration.press import calibrate_press
from effmass.app.campaign import Campaign, RunEntry
from effmass.app.errors import StorageError
from effmass.app.events import RunStop
from effmass.app.recording import RunRecorder
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample
from effmass.common.stress_path import LoadBranch
from tests.calibration.synthetic_press import press_cycle
from tests.cup_records import constant_cup
from tests.e2e.test_bad_input import Listener, refused, write_rig
from tests.storage.synthetic_run import plan, point, run_start

N = 50
SAMPLE = Sample(material="tungsten", static_mass_kg=0.1)


@pytest.fixture
def campaign(tmp_path):
    cup = constant_cup(0.05, np.linspace(100.0, 600.0, 20))
    camp = Campaign.create(tmp_path / "camp", SAMPLE, (cup, calibrate_press(press_cycle())),
                           plan(N), run_start(N).settings)
    return camp


def _interrupted(camp, path, sample=SAMPLE, stress=None, metadata=None, index=1):
    """An interrupted run file at ``path`` and its 'running' entry in the campaign."""
    expected = camp.stress_for_turns(0.5)
    stress = expected if stress is None else stress  # the file's, the entry keeps the campaign's
    start = dataclasses.replace(run_start(N), metadata=metadata or {},
                                calibrations={"cup_mass": camp.cup_mass.record})
    record = RunRecorder(RunFileWriter(path, sample, LoadState(stress, LoadBranch.LOAD, 0.5)))
    record(start)
    for i in range(20):
        record(point(i))
    record(RunStop("aborted", "test", 20))
    name = str(path.relative_to(camp.folder)) if path.is_relative_to(camp.folder) else str(path)
    camp.runs.append(RunEntry(index=index, file=name, turns=0.5, stress_pa=expected,
                              branch=LoadBranch.LOAD, status="running", completed_points=20))
    camp.save()
    return path


def _own(camp):
    return {"campaign": str(camp.folder), "campaign_id": camp.id, "run_index": 1}


def test_a_run_file_of_this_campaign_passes_the_check(campaign):
    _interrupted(campaign, campaign.folder / "run_01.h5", metadata=_own(campaign))
    campaign.check_run_file(Campaign.open(campaign.folder).incomplete_run())
    assert len(campaign.id) == 32


@pytest.mark.parametrize(("change", "words"), [
    (dict(metadata={"campaign_id": "0" * 32, "run_index": 1}), ["campaign id"]),
    (dict(metadata={"run_index": 3}), ["run index 3"]),
    (dict(stress=1.0), ["stress 1.0 Pa"]),
    (dict(sample=Sample(material="glass", static_mass_kg=0.1)), ["sample material 'glass'"]),
])
def test_resume_refuses_another_sweep_before_the_rig_is_opened(campaign, capsys, tmp_path, change,
                                                               words):
    kwargs = {"metadata": _own(campaign), **change}
    if "metadata" in change:
        kwargs["metadata"] = {**_own(campaign), **change["metadata"]}
    path = _interrupted(campaign, campaign.folder / "run_01.h5", **kwargs)
    with Listener() as lst:
        files = {"rig": write_rig(tmp_path / "rig", lst.port), "camp": campaign.folder}
        line = refused(capsys, ["campaign", "resume", "{camp}", "--rig", "{rig}"], files, words)
        assert "not run 1 of the campaign" in line
        assert lst.connections() == 0
    assert read_run(path).completed_points == 20 and read_run(path).status == "aborted"


def test_a_run_file_outside_the_folder_is_refused(campaign, tmp_path):
    outside = _interrupted(campaign, tmp_path / "elsewhere.h5", metadata=_own(campaign))
    with pytest.raises(StorageError, match="elsewhere.h5.*outside the campaign folder"):
        Campaign.open(campaign.folder)
    assert read_run(outside).completed_points == 20


@pytest.mark.parametrize("name", ["../cup.json", "/etc/passwd", "calibrations/../../x.json"])
def test_a_calibration_file_outside_the_folder_is_refused(campaign, name):
    path = campaign.folder / "campaign.json"
    data = json.loads(path.read_text())
    data["calibrations"][0]["file"] = name
    path.write_text(json.dumps(data))
    with pytest.raises(StorageError, match="outside the campaign folder"):
        Campaign.open(campaign.folder)


def test_a_link_out_of_the_folder_is_refused(campaign, tmp_path):
    (tmp_path / "real.h5").write_bytes(b"")
    (campaign.folder / "run_01.h5").symlink_to(tmp_path / "real.h5")
    campaign.runs.append(RunEntry(1, "run_01.h5", 0.5, 1e4, LoadBranch.LOAD, "running", 0))
    campaign.save()
    with pytest.raises(StorageError, match="outside the campaign folder"):
        Campaign.open(campaign.folder)


def test_a_sensor_file_outside_the_rig_folder_is_refused(campaign, capsys, tmp_path):
    campaign.cup_mass.record.save(tmp_path / "cup.json")
    with Listener() as lst:
        rig = write_rig(tmp_path / "rig", lst.port, sensors="../sensors.toml")
        (tmp_path / "sensors.toml").write_text((tmp_path / "rig" / "sensors.toml").read_text())
        refused(capsys, ["sweep", "--rig", "{rig}", "--cup-mass", "{tmp}/cup.json", "--out",
                         "{tmp}/r.h5"],
                {"rig": rig, "tmp": tmp_path}, ["outside", "sensors.toml"])
        assert lst.connections() == 0
