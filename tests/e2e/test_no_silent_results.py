"""No silent wrong results: what was not fully measured is refused or flagged, never passed off.

Run files are written through the real writer from synthetic events (a one-mode mass with
its pole at 5000 Hz, ``tests/storage/synthetic_run.py``), so the truth is known.
"""

from __future__ import annotations

import json

import pytest

from effmass.app.cli import EXIT_OPERATOR_ERROR, main
from effmass.app.events import RunStop
from effmass.app.recording import RunRecorder
from effmass.app.storage.runfile import RunFileWriter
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


def _effmass(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_an_incomplete_run_is_refused_unless_asked_for(capsys, runs, tmp_path):
    complete, partial = runs
    code, _, err = _effmass(capsys, "analyze", partial.parent)
    assert code == EXIT_OPERATOR_ERROR
    assert "partial.h5" in err and "560 of 600 points" in err and "--allow-incomplete" in err
    assert len(err.strip().splitlines()) == 1

    code, out, _ = _effmass(capsys, "analyze", complete, partial, "--allow-incomplete",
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
    code, out, _ = _effmass(capsys, "analyze", complete, "--json", tmp_path / "a.json")
    assert code == 0 and "WARNING" not in out
    assert json.loads((tmp_path / "a.json").read_text())["runs"][0]["incomplete"] is None
