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
