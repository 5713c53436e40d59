"""A press whose gauge is unplugged, end to end: the emulator over a real socket, the CLI."""

from __future__ import annotations

import pytest

from effmass.app.cli import EXIT_OPERATOR_ERROR, main
from effmass.drivers.errors import IdentityMismatch
from effmass.drivers.press import Press


def test_driver_reports_the_empty_gauge_reply(simulated_rig):
    simulated_rig.press.gauge_connected = False
    with pytest.raises(IdentityMismatch) as err:
        Press.open(simulated_rig.resources["press"], timeout_s=1.0)
    assert err.value.answered == ""
    assert simulated_rig.resources["press"] in err.value.message


def test_calibrate_press_prints_one_line_and_exits_2(simulated_rig, simulated_rig_config, tmp_path,
                                                     capsys):
    simulated_rig.press.gauge_connected = False
    out = tmp_path / "press.json"
    code = main(["calibrate-press", "--rig", str(simulated_rig_config), "--out", str(out)])
    stdout, stderr = capsys.readouterr()
    assert code == EXIT_OPERATOR_ERROR
    assert stderr.startswith("effmass calibrate-press: error: the press at socket://127.0.0.1:")
    assert "instead of a force reading" in stderr and "force gauge is connected" in stderr
    assert stderr.count("\n") == 1 and "Traceback" not in stderr
    assert stdout == "" and not out.exists()
