"""No silent wrong results: what was not fully measured is refused or flagged, never passed off.

Run files are written through the real writer from synthetic events (a one-mode mass with
its pole at 5000 Hz, ``tests/storage/synthetic_run.py``), so the truth is known.
"""

from __future__ import annotations

import json

import pytest

from effmass.app.cli import EXIT_OPERATOR_ERROR
from effmass.app.events import RunStop
from effmass.app.recording import IMPLAUSIBLE_POINTS, RunRecorder
from effmass.app.storage import layout
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from tests.cup_records import save_constant_cup
from tests.e2e.cli import effmass
from tests.e2e.test_bad_input import Listener, refused, write_rig
from tests.storage.synthetic_run import LOAD, SAMPLE, point, run_start

N_PLAN = 600  # 100..6090 Hz: the mode at 5000 Hz inside


def _run(path, measured: int, status: str):
    record = RunRecorder(RunFileWriter(path, SAMPLE, LOAD))
    record(run_start(N_PLAN))
    for i in range(measured):
        record(point(i))
    record(RunStop(status=status, reason="test", n_points=measured))
    return path


@pytest.fixture
def runs(tmp_path):
    folder = tmp_path / "camp"
    folder.mkdir()
    return (_run(folder / "complete.h5", N_PLAN, "completed"),
            _run(folder / "partial.h5", 560, "aborted"))


def test_an_incomplete_run_is_refused_unless_asked_for(capsys, runs, tmp_path):
    complete, partial = runs
    code, _, err = effmass(capsys, "analyze", partial.parent)
    assert code == EXIT_OPERATOR_ERROR
    assert "partial.h5" in err and "560 of 600 points" in err and "--allow-incomplete" in err
    assert len(err.strip().splitlines()) == 1

    code, out, _ = effmass(capsys, "analyze", complete, partial, "--allow-incomplete",
                           "--json", tmp_path / "a.json")
    assert code == 0
    assert "WARNING: " + str(partial) + " is incomplete (560 of 600 points, aborted)" in out
    doc = json.loads((tmp_path / "a.json").read_text())
    by_source = {r["source"]: r for r in doc["runs"]}
    assert by_source[str(complete)]["incomplete"] is None
    assert by_source[str(partial)]["incomplete"] == {"completed_points": 560, "planned_points": 600,
                                                     "status": "aborted"}
    # Both find the known mode (the partial one stops at 5690 Hz), but only one is complete.
    for run in by_source.values():
        assert run["f_star_hz"] == pytest.approx(5000.0, rel=0.01)


def test_a_complete_run_analyses_without_a_flag(capsys, runs, tmp_path):
    complete, _ = runs
    code, out, _ = effmass(capsys, "analyze", complete, "--json", tmp_path / "a.json")
    assert code == 0 and "WARNING" not in out
    assert json.loads((tmp_path / "a.json").read_text())["runs"][0]["incomplete"] is None


def test_resume_with_another_cup_mass_is_refused_before_the_rig_is_opened(capsys, tmp_path):
    with Listener() as lst:
        files = {"rig": write_rig(tmp_path / "rig", lst.port), "tmp": tmp_path,
                 "run": _run(tmp_path / "r.h5", 100, "aborted"), "cup": _other_cup(tmp_path)}
        refused(capsys, ["sweep", "--rig", "{rig}", "--cup-mass", "{cup}", "--out", "{run}",
                         "--resume"], files, ["cup mass", "--allow-calibration-change"])
        assert lst.connections() == 0
        refused(capsys, ["sweep", "--rig", "{rig}", "--cup-mass", "{cup}", "--out", "{tmp}/new.h5",
                         "--allow-calibration-change"], files, ["--resume"])


def test_resume_with_an_allowed_calibration_change_records_both(capsys, simulated_rig_config,
                                                                tmp_path):
    run = _run(tmp_path / "r.h5", 560, "aborted")
    code, out, err = effmass(capsys, "sweep", "--rig", simulated_rig_config, "--cup-mass",
                             _other_cup(tmp_path), "--out", run, "--resume",
                             "--allow-calibration-change")
    assert code == 0, err
    stored = read_run(run)
    assert stored.status == "completed" and stored.completed_points == N_PLAN
    assert stored.run["layout_version"] == layout.LAYOUT_VERSION
    cups = {r.id: r for r in stored.calibrations if r.kind == "cup_mass"}
    assert len(cups) == 2
    new = stored.calibration_in_force("cup_mass")
    assert new.number("mass_kg") == pytest.approx(0.5)
    assert stored.calibration_from[new.id] == 560
    assert sorted(stored.calibration_from[i] for i in cups) == [0, 560]


def _other_cup(tmp_path):
    return save_constant_cup(tmp_path / "other-cup.json", 0.5)


def test_a_force_gauge_read_1000_times_too_sensitive_stops_the_sweep(capsys, simulated_rig,
                                                                     simulated_rig_config, tmp_path):
    """A sensitivity in V/N typed as mV/N passes the file check (both are plausible gauges) but
    the force then reads 1000 times too small: M = -M_c everywhere unless the sweep stops."""
    coarse = ["--step-hz", "500"]
    assert effmass(capsys, "calibrate-cup", "--rig", simulated_rig_config, "--out",
                   tmp_path / "cup.json", *coarse)[0] == 0
    sensors = simulated_rig_config.parent / "sensors.toml"
    text = sensors.read_text()
    line = next(s for s in text.splitlines() if s.startswith("sensitivity_mv_per_n"))
    value = float(line.split("=")[1])
    sensors.write_text(text.replace(line, f"sensitivity_mv_per_n = {value * 1000!r}"))
    code, _, err = effmass(capsys, "sweep", "--rig", simulated_rig_config, "--cup-mass",
                           tmp_path / "cup.json", "--out", tmp_path / "r.h5", *coarse)
    assert code == EXIT_OPERATOR_ERROR
    assert "the force reads" in err and "sensitivity in sensors.toml" in err
    # Stopped before the end (how many points the runner measures before it sees the listener's
    # failure depends on the event bus thread's pace, at least IMPLAUSIBLE_POINTS).
    stored = read_run(tmp_path / "r.h5")
    assert stored.status == "failed"
    assert IMPLAUSIBLE_POINTS <= stored.completed_points < stored.run["planned_points"]
    assert not simulated_rig.generator.output_on
