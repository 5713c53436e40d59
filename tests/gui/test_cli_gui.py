"""The CLI's --gui sweeps and the viewer, offscreen, against the simulated rig."""

from effmass.app.cli import main
from effmass.app.storage.reader import read_run


def test_sweep_with_the_live_window_stores_the_run_and_leaves_the_shaker_off(
        simulated_rig, simulated_rig_config, tmp_path, capsys):
    cup = tmp_path / "cup.json"
    assert main(["calibrate-cup", "--rig", str(simulated_rig_config), "--out", str(cup),
                 "--step-hz", "1000"]) == 0
    run = tmp_path / "run.h5"
    assert main(["sweep", "--rig", str(simulated_rig_config), "--cup-mass", str(cup),
                 "--out", str(run), "--step-hz", "500", "--gui"]) == 0
    assert "completed" in capsys.readouterr().out
    stored = read_run(run)
    assert stored.status == "completed" and stored.completed_points == 30
    assert not simulated_rig.generator.output_on


def test_viewing_a_missing_file_is_an_operator_error(tmp_path, capsys):
    assert main(["view", str(tmp_path / "none.h5")]) == 2
    assert "none.h5" in capsys.readouterr().err


def _look_and_close_the_window_soon(seen):
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication

    from effmass.app.gui.main_window import OperatorWindow

    def look_and_close():
        # (a window an earlier test closed is still a top-level widget, hidden)
        windows = [w for w in QApplication.topLevelWidgets()
                   if isinstance(w, OperatorWindow) and w.isVisible()]
        seen.extend(w.instruments.table.item(0, 2).text() for w in windows)
        for w in windows:
            w.close()

    QTimer.singleShot(200, look_and_close)


def test_gui_sim_opens_the_operator_window_on_the_simulated_rig(qtbot, tmp_path):
    seen = []
    _look_and_close_the_window_soon(seen)
    assert main(["gui", "--sim", "--config-dir", str(tmp_path / "rig")]) == 0
    [identity] = seen
    assert identity.startswith("Agilent Technologies,335")
    assert (tmp_path / "rig" / "rig.toml").exists()


def test_gui_on_a_rig_config_opens_the_window_with_its_watchdog(qtbot, monkeypatch, simulated_rig,
                                                               simulated_rig_config):
    from effmass.app.rig import Rig

    seen, watched = [], []
    opened = Rig.open

    def open_and_note(*args, **kwargs):
        watched.append(kwargs.get("watchdog"))
        return opened(*args, **kwargs)

    monkeypatch.setattr(Rig, "open", open_and_note)
    _look_and_close_the_window_soon(seen)
    assert main(["gui", "--rig", str(simulated_rig_config)]) == 0
    [identity] = seen
    assert identity.startswith("Agilent Technologies,335")
    assert watched == [True] and not simulated_rig.generator.output_on


def test_a_qt_that_cannot_start_is_an_operator_error_not_an_abort(tmp_path):
    import os
    import subprocess
    import sys

    env = {**os.environ, "QT_QPA_PLATFORM": "xcb", "DISPLAY": ":97"}   # no such display
    done = subprocess.run([sys.executable, "-m", "effmass.app.cli", "gui", "--sim",
                           "--config-dir", str(tmp_path)], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("effmass gui: error: Qt cannot start (")
    assert "QT_QPA_PLATFORM=offscreen" in done.stderr
