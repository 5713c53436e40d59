"""Faults reported as an operator needs them (issue 12, finding 4): one final line naming what
failed and the read-back output state, details in a log file, no tracebacks on the terminal."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from effmass.app.cli import main
from effmass.app.storage.reader import read_run
from effmass.simulators.faults import Fault

PLAN = ["--start-hz", "1000", "--stop-hz", "3000", "--step-hz", "100"]


@pytest.fixture(autouse=True)
def command_logs(tmp_path, monkeypatch):
    """The commands' log files go to the test's folder."""
    monkeypatch.setenv("EFFMASS_LOG_DIR", str(tmp_path / "logs"))


def sweep(rig_config, cup, out, capsys):
    code = main(["sweep", "--rig", str(rig_config), "--cup-mass", str(cup), "--out", str(out),
                 *PLAN])
    return code, capsys.readouterr().err


def test_a_digitizer_that_drops_off_is_named_and_the_output_read_back_off(
        simulated_rig, simulated_rig_config, cup, tmp_path, capsys):
    simulated_rig.faults["digitizer"].add(Fault("drop", match=":DIG", at=5))
    simulated_rig.faults["digitizer"].add(Fault("refuse", match=":DIG", at=5, duration_s=60.0))
    code, err = sweep(simulated_rig_config, cup, tmp_path / "run.h5", capsys)
    final = err.strip().splitlines()[-1]
    assert code == 2
    assert "digitizer" in final and "sync" not in final
    assert "Generator output: OFF (read back from the generator)" in final
    assert "Traceback" not in err
    measured = int(re.search(r"run failed: (\d+) points", err).group(1))
    run = read_run(tmp_path / "run.h5")
    assert run.status == "failed" and run.completed_points == measured > 0  # none lost
    # The way on it names is one the CLI takes: the scope back, it finishes the run.
    assert "restart the run" not in final
    again = re.search(r"once fixed, go on with '([^']+)'", final).group(1)
    assert again == (f"effmass sweep --resume --rig {simulated_rig_config} --cup-mass {cup} "
                     f"--out {tmp_path / 'run.h5'}")
    simulated_rig.faults["digitizer"].clear()
    assert main(again.split()[1:]) == 0
    assert read_run(tmp_path / "run.h5").status == "completed"


def test_an_unreachable_generator_is_named_and_the_output_not_claimed_off(
        simulated_rig, simulated_rig_config, cup, tmp_path, capsys):
    simulated_rig.faults["generator"].add(Fault("refuse", match="FREQ", at=3, duration_s=60.0))
    code, err = sweep(simulated_rig_config, cup, tmp_path / "run.h5", capsys)
    final = err.strip().splitlines()[-1]
    assert code == 2 and "waveform generator" in final
    assert "NOT VERIFIED OFF" in final and "front panel" in final
    log = final.split("Details: ")[1].rstrip(".")
    assert "Traceback" in Path(log).read_text() and "Traceback" not in err


def test_a_campaign_run_an_instrument_left_incomplete_names_the_resume_that_finishes_it(
        simulated_rig, simulated_rig_config, cup, tmp_path, capsys):
    from tests.e2e.test_adaptive_cli import new_campaign

    camp = new_campaign(capsys, simulated_rig_config, cup, tmp_path, PLAN)
    simulated_rig.faults["digitizer"].add(Fault("drop", match=":DIG", at=5))
    simulated_rig.faults["digitizer"].add(Fault("refuse", match=":DIG", at=5, duration_s=60.0))
    code = main(["campaign", "turn", str(camp), "--rig", str(simulated_rig_config), "--turns", "0.3"])
    final = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2 and "digitizer" in final and "restart the run" not in final
    again = re.search(r"once fixed, go on with '([^']+)'", final).group(1)
    assert again == f"effmass campaign resume {camp} --rig {simulated_rig_config}"
    simulated_rig.faults["digitizer"].clear()
    assert main(again.split()[1:]) == 0
    assert "run 1: " in capsys.readouterr().out
    assert json.loads((camp / "campaign.json").read_text())["runs"][0]["status"] == "completed"
