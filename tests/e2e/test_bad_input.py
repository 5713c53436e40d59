"""Bad operator input: every refusal is one line ``effmass <command>: error: ...`` and exit 2.

The rig config of these tests points every instrument at a localhost listener that counts
connections: a refusal must come before any instrument is opened (no connection at all), so
nothing is driven and no large array is built first. Commands run in-process through
``main()``; nothing here needs a simulator.
"""

from __future__ import annotations

import socket

import h5py
import numpy as np
import pytest

from effmass.app.cli import EXIT_OPERATOR_ERROR, main
from tests.cup_records import save_constant_cup

SENSORS = """\
[force]
model = "PCB 208C01"
serial = "1"
sensitivity_mv_per_n = {force}
[accel1]
model = "PCB 352C23"
serial = "2"
sensitivity_mv_per_ms2 = 0.51
conditioner_gain = 10.0
[accel2]
model = "PCB 352C23"
serial = "3"
sensitivity_mv_per_ms2 = 0.52
conditioner_gain = 10.0
"""

RIG = """\
[generator]
resource = "TCPIP0::127.0.0.1::{port}::SOCKET"
timeout_s = 0.5
[shaker]
amplifier_gain = 10.0
max_drive_vpp = 4.0
max_acceleration_ms2 = 400.0
max_displacement_m = 2.0e-3
max_force_n = 100.0
min_frequency_hz = 5.0
max_frequency_hz = 20000.0
[digitizer]
resource = "TCPIP0::127.0.0.1::{port}::SOCKET"
timeout_s = 0.5
[press]
resource = "socket://127.0.0.1:{port}"
[sensors]
file = "{sensors}"
"""


class Listener:
    """A localhost socket that instruments would connect to; counts the connections."""

    def __init__(self):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]

    def connections(self) -> int:
        n = 0
        while True:
            try:
                conn, _ = self.sock.accept()
            except BlockingIOError:
                return n
            conn.close()
            n += 1

    def __enter__(self) -> Listener:
        return self

    def __exit__(self, *exc) -> None:
        self.sock.close()


def write_rig(folder, port, force_sensitivity="112.4", sensors="sensors.toml"):
    folder.mkdir(exist_ok=True)
    (folder / "sensors.toml").write_text(SENSORS.format(force=force_sensitivity))
    path = folder / "rig.toml"
    path.write_text(RIG.format(port=port, sensors=sensors))
    return path


@pytest.fixture
def files(tmp_path, listener):
    """``{rig}``, ``{cup}`` (a valid cup-mass record) and ``{tmp}`` for the argv templates."""
    return {"rig": write_rig(tmp_path / "rig", listener.port),
            "cup": save_constant_cup(tmp_path / "cup.json", 0.5),
            "tmp": tmp_path}


def refused(capsys, argv, files, words):
    """Run ``argv`` (templates filled from ``files``); assert a one-line refusal with exit 2."""
    argv = [str(a).format(**files) for a in argv]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse refuses what it cannot parse by exiting
        code = exc.code
    out, err = capsys.readouterr()
    assert code == EXIT_OPERATOR_ERROR, (argv, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"effmass {argv[0]}"), err
    for word in words:
        assert word in lines[0], (word, err)
    return lines[0]


SWEEP = ["sweep", "--rig", "{rig}", "--cup-mass", "{cup}", "--out", "{tmp}/r.h5"]
PLAN_CASES = [
    (["--stop-hz", "1e9"], ["frequencies", "raise step_hz"]),
    (["--step-hz", "1e-6"], ["frequencies", "100000"]),
    (["--step-hz", "5e-324"], ["inf frequencies"]),
    (["--points-per-decade", "0"], ["points_per_decade", "positive"]),
    (["--points-per-decade", "1e300"], ["frequencies"]),
    (["--points-per-decade", "10", "--step-hz", "5"], ["--step-hz", "--points-per-decade"]),
    (["--start-hz", "nan"], ["start_hz", "not finite"]),
    (["--stop-hz", "inf"], ["stop_hz", "not finite"]),
    (["--start-hz", "-5"], ["start_hz", "positive"]),
    (["--start-hz", "2000", "--stop-hz", "1000"], ["start_hz", "below"]),
    (["--step-hz", "abc"], ["--step-hz", "invalid float"]),
    (["--step-hz", ""], ["--step-hz"]),
    (["--settle-cycles", "-1"], ["settle_cycles", "negative"]),
    (["--settle-cycles", "1e30"], ["h per sweep"]),
    (["--measure-min-s", "1e9"], ["h per sweep"]),
    (["--measure-cycles", "0"], ["measure_cycles", "positive"]),
    (["--max-drive-vpp", "0"], ["max_drive_vpp"]),
    (["--max-drive-vpp", "nan"], ["max_drive_vpp"]),
    (["--accel-ms2", "-1"], ["level_value"]),
    (["--accel-ms2", "1", "--displacement-m", "1e-4"], ["--accel-ms2", "--displacement-m"]),
]


@pytest.mark.parametrize(("extra", "words"), PLAN_CASES)
def test_plan_options_are_refused_before_any_instrument_is_opened(capsys, files, listener, extra,
                                                                  words):
    refused(capsys, SWEEP + extra, files, words)
    assert listener.connections() == 0
    assert not (files["tmp"] / "r.h5").exists()


@pytest.mark.parametrize("command", [
    ["calibrate-cup", "--rig", "{rig}", "--out", "{tmp}/c.json"],
    ["check-mass", "--rig", "{rig}", "--cup-mass", "{cup}", "--mass-kg", "0.1", "--out", "{tmp}/k.h5"],
    ["campaign", "new", "{tmp}/camp", "--material", "x", "--static-mass-kg", "0.1",
     "--cup-mass", "{cup}", "--press", "{cup}"],
    ["demo", "--out", "{tmp}/demo"],
])
def test_every_sweeping_command_checks_its_plan_first(capsys, files, listener, command):
    refused(capsys, command + ["--step-hz", "1e-6"], files, ["frequencies"])
    assert listener.connections() == 0
    assert not (files["tmp"] / "demo").exists()


@pytest.mark.parametrize(("extra", "words"), [
    (["--step-hz", "20"], ["--step-hz", "--resume"]),
    (["--stress-pa", "1e5"], ["--stress-pa"]),
    (["--material", "glass"], ["--material"]),
    (["--no-adaptive-settle"], ["--adaptive-settle"]),
])
def test_resume_refuses_options_it_would_ignore(capsys, files, listener, extra, words):
    refused(capsys, SWEEP + ["--resume"] + extra, files, words)
    assert listener.connections() == 0


TURN = ["campaign", "turn", "{tmp}/camp", "--rig", "{rig}", "--turns", "1"]
DEMO = ["demo", "--out", "{tmp}/demo"]


@pytest.mark.parametrize(("argv", "words"), [
    (SWEEP + ["--target-uncertainty", "0.01"], ["--target-uncertainty", "--mode standard"]),
    (SWEEP + ["--mode", "multisine", "--target-uncertainty", "2"],
     ["target uncertainty 2", "between 0 and 1"]),
    (SWEEP + ["--mode", "combined", "--target-uncertainty", "-0.1"],
     ["target uncertainty -0.1", "between 0 and 1"]),
    (SWEEP + ["--mode", "adaptive", "--target-uncertainty", "0", "--time-budget-s", "3"],
     ["target uncertainty 0", "leave it out for none"]),
    (SWEEP + ["--mode", "multisine", "--time-budget-s", "3"], ["--target-uncertainty"]),
    (SWEEP + ["--mode", "multisine", "--target-uncertainty", "0.01", "--time-budget-s", "-1"],
     ["time budget", "positive"]),
    (SWEEP + ["--mode", "combined", "--time-budget-s", "3"],
     ["--time-budget-s", "--mode combined", "--mode adaptive or --mode multisine"]),
    (TURN + ["--mode", "combined", "--time-budget-s", "3"], ["--time-budget-s", "--mode combined"]),
    (TURN + ["--mode", "multisine", "--target-uncertainty", "1"], ["target uncertainty 1"]),
    (DEMO + ["--mode", "combined", "--time-budget-s", "3"], ["--time-budget-s", "--mode combined"]),
    (DEMO + ["--time-budget-s", "3"], ["--time-budget-s", "--mode standard"]),
    (SWEEP + ["--resume", "--target-uncertainty", "0.1"], ["--target-uncertainty"]),
    (SWEEP + ["--resume", "--mode", "adaptive", "--time-budget-s", "3"],
     ["--time-budget-s", "--resume"]),
])
def test_mode_options_a_mode_cannot_use_are_refused_first(capsys, files, listener, argv, words):
    refused(capsys, argv, files, words)
    assert listener.connections() == 0
    assert not any((files["tmp"] / name).exists() for name in ("r.h5", "camp", "demo"))


def test_press_options_with_a_csv_are_refused(capsys, files, tmp_path):
    (tmp_path / "p.csv").write_text("travel_mm,force_N\n0,0\n")
    refused(capsys, ["calibrate-press", "--out", "{tmp}/p.json", "--csv", "{tmp}/p.csv",
                     "--max-force-n", "100"], files, ["--max-force-n", "--csv"])
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("stresses", ["-3", "0", "1000000"])
def test_demo_refuses_a_bad_stress_count_before_anything_runs(capsys, files, stresses):
    refused(capsys, ["demo", "--out", "{tmp}/demo", "--stresses", stresses], files, ["--stresses"])
    assert not (files["tmp"] / "demo").exists()


@pytest.mark.parametrize("mass", ["0", "-1", "nan", "inf"])
def test_check_mass_refuses_a_mass_that_is_no_mass(capsys, files, listener, mass):
    refused(capsys, ["check-mass", "--rig", "{rig}", "--cup-mass", "{cup}", "--mass-kg", mass,
                     "--out", "{tmp}/k.h5"], files, ["--mass-kg"])
    assert listener.connections() == 0


@pytest.mark.parametrize(("value", "words"), [
    ("1e300", ["sensitivity_mv_per_n", "implausible"]),
    ("1e-300", ["sensitivity_mv_per_n", "implausible"]),
    ("-1", ["sensitivity_mv_per_n", "positive"]),
    ("nan", ["sensitivity_mv_per_n"]),
    ('"high"', ["sensitivity_mv_per_n"]),
])
def test_implausible_sensor_values_are_refused_before_the_rig_is_opened(capsys, files, listener,
                                                                         value, words):
    files["rig"] = write_rig(files["tmp"] / "rig", listener.port, force_sensitivity=value)
    refused(capsys, SWEEP, files, words)
    assert listener.connections() == 0


def test_a_missing_sensor_file_is_named(capsys, files, listener):
    files["rig"] = write_rig(files["tmp"] / "rig", listener.port, sensors="nowhere.toml")
    refused(capsys, SWEEP, files, ["nowhere.toml"])
    assert listener.connections() == 0


@pytest.mark.parametrize(("mutate", "words"), [
    (lambda t: t.replace("max_force_n = 100.0", "max_force_n = nan"), ["max_force_n"]),
    (lambda t: t.replace("max_force_n = 100.0", "max_force_n = inf"), ["max_force_n"]),
    (lambda t: t.replace("max_force_n = 100.0", 'max_force_n = "100"'), ["max_force_n"]),
    (lambda t: t.replace("max_force_n = 100.0", "max_force_n = -1.0"), ["max_force_n"]),
    (lambda t: t.replace("max_force_n = 100.0", ""), ["max_force_n", "missing"]),
    (lambda t: t.replace("timeout_s = 0.5", "timeout_s = 0", 1), ["timeout_s"]),
    (lambda t: t + "[extra]\n", ["extra"]),
    (lambda t: t.replace("[shaker]", "[shaker"), ["TOML"]),
    (lambda t: "", ["generator"]),
    (lambda t: t.replace("max_force_n = 100.0", "max_force_n = " + "9" * 5000), ["digits"]),
])
def test_rig_config_fields_are_checked(capsys, files, listener, mutate, words):
    path = files["rig"]
    path.write_text(mutate(path.read_text()))
    refused(capsys, SWEEP, files, words)
    assert listener.connections() == 0


def _text(tmp_path, name, body):
    path = tmp_path / name
    path.write_text(body)
    return path


def _spectrum_lines(mass, n=60, meta=("# stress_pa: 44800", "# static_mass_kg: 0.1"), m2=0.0002):
    rows = [f"{100 + 10 * i},{m},{m2}" for i, m in enumerate(mass(n))]
    return "\n".join([*meta, "f_hz,M1_kg,M2_kg", *rows]) + "\n"


@pytest.mark.parametrize(("body", "words"), [
    (_spectrum_lines(lambda n: [1e308] + [0.1] * (n - 1)), ["1e+308 kg"]),
    (_spectrum_lines(lambda n: [0.0] * n, m2=0.0), ["every mass is 0"]),
    (_spectrum_lines(lambda n: [0.1] * n, meta=("# static_mass_kg: 0.1",)), ["stress_pa"]),
    (_spectrum_lines(lambda n: [0.1] * n, meta=("# stress_pa: 1e5",)), ["static_mass_kg"]),
    (_spectrum_lines(lambda n: [0.1] * n, meta=("# stress_pa: nan", "# static_mass_kg: 0.1")),
     ["stress_pa"]),
    (_spectrum_lines(lambda n: [0.1] * n, meta=("# stress_pa: 1e5", "# static_mass_kg: -1")),
     ["static_mass_kg"]),
    (_spectrum_lines(lambda n: ["inf"] * n), ["infinite"]),
    ("", ["no header"]),
    ("f_hz,M1_kg,M2_kg\n", ["no data"]),
    ("f_hz;M1_kg;M2_kg\n1;2;3\n", ["unknown column"]),
    ("# stress_pa: 1\n# static_mass_kg: 1\nf_hz,M1_kg,M2_kg\n100,0.1\n", ["values"]),
])
def test_hostile_text_spectra_are_refused(capsys, files, tmp_path, body, words):
    path = _text(tmp_path, "s.csv", body)
    refused(capsys, ["analyze", path], files, words)


def test_binary_and_foreign_files_are_refused(capsys, files, tmp_path):
    noise = np.random.default_rng(1).bytes(2048)
    (tmp_path / "noise.csv").write_bytes(noise)
    refused(capsys, ["analyze", tmp_path / "noise.csv"], files, ["noise.csv"])
    (tmp_path / "noise.h5").write_bytes(noise)
    refused(capsys, ["analyze", tmp_path / "noise.h5"], files, ["noise.h5"])
    (tmp_path / "empty.h5").write_bytes(b"")
    refused(capsys, ["analyze", tmp_path / "empty.h5"], files, ["empty.h5"])
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f["entry/mass/f"] = np.arange(3.0)
    refused(capsys, ["analyze", tmp_path / "foreign.h5"], files, ["foreign.h5"])


def test_simulate_into_an_unwritable_folder_is_refused(capsys, files, tmp_path):
    (tmp_path / "a-file").write_text("")
    refused(capsys, ["simulate", "--config-dir", "{tmp}/a-file/rig"], files, ["--config-dir"])


def test_check_mass_dry_checks_the_force_the_known_mass_needs(capsys, simulated_rig,
                                                             simulated_rig_config, files):
    """A 1 t "known mass" needs 1e4 N at 10 m/s^2: refused before the mass goes in or anything
    is driven (it drove 224.7 N against a 100 N limit before)."""
    preset = simulated_rig.plant.sample
    files["rig"] = simulated_rig_config
    refused(capsys, ["check-mass", "--rig", "{rig}", "--cup-mass", "{cup}", "--mass-kg", "1e3",
                     "--out", "{tmp}/k.h5"], files, ["N", "1000.5 kg"])
    assert simulated_rig.plant.sample is preset
    assert not simulated_rig.generator.output_on
    assert not (files["tmp"] / "k.h5").exists()


@pytest.mark.parametrize(("argv", "words"), [
    (["simulate", "--seed", "-5", "--config-dir", "{tmp}/s"], ["--seed", "outside"]),
    (["replay", "{tmp}/x.csv", "--out", "{tmp}/r.h5", "--seed", "1e3"], ["--seed", "whole number"]),
    (["demo", "--out", "{tmp}/demo", "--seed", str(2**40)], ["--seed"]),
    (["simulate", "--turns", "nan", "--config-dir", "{tmp}/s"], ["turns", "not finite"]),
    (["analyze", "{tmp}/x.csv", "--stress-pa", "nan"], ["stress_pa", "not finite"]),
    (["analyze", "{tmp}/x.csv", "--static-mass-kg", "-1"], ["static_mass_kg", "positive"]),
    (["analyze", "{tmp}/x.csv", "--method", "magic"], ["--method", "invalid choice"]),
    (["analyze", "{tmp}/x.csv", "--press", "{tmp}/none.json"], ["none.json"]),
    (["import", "{tmp}/x.csv", "--out", "{tmp}/i.h5", "--stress-pa", "-5"], ["stress_pa"]),
    (["calibrate-press", "--out", "{tmp}/p.json", "--rig", "{rig}", "--max-force-n", "nan"],
     ["--max-force-n", "not finite"]),
])
def test_other_options_are_refused_on_one_line(capsys, files, listener, argv, words):
    (files["tmp"] / "x.csv").write_text(_spectrum_lines(lambda n: [0.1] * n))
    refused(capsys, argv, files, words)
    assert listener.connections() == 0
    assert not (files["tmp"] / "s").exists() and not (files["tmp"] / "demo").exists()
