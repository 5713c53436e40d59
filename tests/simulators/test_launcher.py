"""The simulated rig as the drivers see it: real pyvisa-py and pyserial over localhost."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import tomllib
from types import SimpleNamespace

import numpy as np
import pytest
import serial

from effmass.app.estimation import complex_amplitude, effective_mass
from effmass.drivers.digitizer import Digitizer
from effmass.drivers.sensors import load_sensor_file
from effmass.drivers.waveform_generator import WaveformGenerator
from effmass.simulators.control import ControlClient
from effmass.simulators.errors import SimulatorConfigError, SimulatorConnectionError, SimulatorError
from effmass.simulators.launcher import SimulatedRig


def test_resources_and_config_files_follow_the_formats(simulated_rig, simulated_rig_config):
    from effmass.app.config import RigConfig

    res = simulated_rig.resources
    ports = {name: server.port for name, server in simulated_rig.servers.items()}
    assert res["generator"] == f"TCPIP0::127.0.0.1::{ports['generator']}::SOCKET"
    assert res["digitizer"] == f"TCPIP0::127.0.0.1::{ports['digitizer']}::SOCKET"
    assert res["press"] == f"socket://127.0.0.1:{ports['press']}"
    assert res["control"] == f"127.0.0.1:{ports['control']}"
    assert len(set(ports.values())) == 4
    cfg = RigConfig.load(simulated_rig_config)
    assert cfg.clock.kind == "simulated" and cfg.clock.control == res["control"]
    assert cfg.generator.resource == res["generator"] and cfg.press.resource == res["press"]
    raw = tomllib.loads(simulated_rig_config.read_text())
    assert raw["shaker"] == simulated_rig.plant.shaker_limits_dict()
    sensors = load_sensor_file(cfg.sensor_file)
    expected = simulated_rig.plant.sensor_file_dict()["accel2"]["sensitivity_mv_per_ms2"]
    assert sensors.accel2.sensitivity_v_per_unit == pytest.approx(expected * 1e-3)


def measure_mass(rig, config, f):
    """M(f) in kg measured through the real drivers: one record, 3-parameter sine fits."""
    sensors = load_sensor_file(config.parent / "sensors.toml")
    with WaveformGenerator.open(rig.resources["generator"]) as gen, \
            Digitizer.open(rig.resources["digitizer"]) as scope:
        gen.write("OUTP:LOAD INF")
        gen.frequency, gen.amplitude, gen.output = f, 0.4, True
        for ch in (1, 2, 3):
            scope.setup_channel(ch, 1.0, coupling="AC")
        dt, n = scope.set_record(0.02, 8192)
        rig.clock.advance(0.2)                       # let the transient die out
        start = rig.clock.now()
        scope.digitize([1, 2, 3])
        capture = scope.fetch([1, 2, 3])
        assert rig.clock.now() - start >= n * dt - 1e-12   # the record took its time
    assert not any(capture.overload.values())
    phasors = {ch: complex_amplitude(v, capture.dt, f, capture.t0)[0]
               for ch, v in capture.volts.items()}
    si = sensors.to_si(phasors)
    return effective_mass(complex(si["force"]), complex(si["accel1"]), complex(si["accel2"]),
                          rig.plant.cup_mass_kg).mass


def test_drivers_measure_the_plants_effective_mass(simulated_rig, simulated_rig_config):
    truth = complex(simulated_rig.plant.true_mass(2000.0))
    mass = measure_mass(simulated_rig, simulated_rig_config, 2000.0)
    assert abs(mass - truth) < 0.01 * abs(truth)


def test_replayed_spectrum_is_what_the_drivers_measure(tmp_path, start_simulated_rig):
    f_hz = np.linspace(100.0, 5000.0, 50)
    recorded = SimpleNamespace(f_hz=f_hz, mass=0.08 + 0.02j * np.sin(f_hz / 800.0),
                               stress_pa=1e5, static_mass_kg=0.1)
    rig = start_simulated_rig(replay=recorded, seed=2)
    mass = measure_mass(rig, rig.write_config(tmp_path), 1500.0)
    assert rig.control.preset == "replay"
    expected = 0.08 + 0.02j * np.sin(1500.0 / 800.0)
    assert abs(mass - expected) < 0.01 * abs(expected)


def test_control_port_time_cap_and_errors(simulated_rig):
    rig = simulated_rig
    with ControlClient.from_address(rig.resources["control"]) as control:
        assert control.identify() == "effmass,simulator,tungsten,fast"
        assert control.preset() == "tungsten"
        t0 = control.now()
        assert control.advance(1.5) == pytest.approx(t0 + 1.5)
        assert rig.clock.now() == pytest.approx(t0 + 1.5)
        control.cap_turns = 1.0
        assert control.cap_turns == 1.0 and rig.plant.cap_turns == 1.0
        assert control.stress_pa() == pytest.approx(rig.plant.stress_pa) and rig.plant.stress_pa > 0
        with pytest.raises(SimulatorError, match="non-negative"):
            control.advance(-1.0)
        assert control.query("TIME:ADV -1;:SYST:ERR?").startswith("-222,")
    port = rig.servers["control"].port
    rig.servers["control"].stop()
    with pytest.raises(SimulatorConnectionError, match="control port .*Start the simulator"):
        ControlClient("127.0.0.1", port, timeout_s=1.0)
    with pytest.raises(SimulatorError, match="host:port"):
        ControlClient.from_address("localhost")


class Stand:
    """pyserial link to the press emulator (CR out, CR LF back)."""

    def __init__(self, url):
        self.port = serial.serial_for_url(url, baudrate=115200, timeout=2)

    def ask(self, command: str) -> str:
        self.port.write(command.encode() + b"\r")
        line = self.port.read_until(b"\r\n")
        assert line.endswith(b"\r\n"), f"no reply to {command!r}: {line!r}"
        return line[:-2].decode()

    def travel_force(self):
        travel, force = self.ask("n").split(",")
        assert travel.endswith(" mm") and force.endswith(" N")
        return float(travel[:-3]) * 1e-3, float(force[:-2])


@pytest.fixture
def stand(simulated_rig):
    link = Stand(simulated_rig.resources["press"])
    yield link
    link.port.close()


def test_press_load_unload_cycle_has_hysteresis(simulated_rig, stand):
    clock = simulated_rig.clock
    assert stand.ask("p") == "SC"
    assert stand.ask("e0060.0") == "R"               # 60 mm/min = 1 mm/s
    assert stand.ask("d") == "R" and stand.ask("p") == "DC"
    load, unload = [], []
    for _ in range(70):                              # down to 7 mm: 2 mm past contact
        clock.advance(0.1)
        load.append(stand.travel_force())
    assert stand.ask("u") == "R"
    for _ in range(30):
        clock.advance(0.1)
        unload.append(stand.travel_force())
    assert stand.ask("s") == "R" and stand.ask("p") == "SC"
    load, unload = np.array(load), np.array(unload)
    assert load[-1, 0] == pytest.approx(7e-3, abs=1e-6)
    assert load[:50, 1].max() == 0.0 and load[-1, 1] > 100.0   # contact at 5 mm
    at = unload[10, 0]                               # same travel on both branches
    assert unload[10, 1] < np.interp(at, load[:, 0], load[:, 1])
    assert np.all(np.diff(load[50:, 1]) > 0)
    in_contact = unload[:, 0] > 5e-3
    assert np.all(np.diff(unload[in_contact, 1]) < 0) and np.all(unload[~in_contact, 1] == 0)


def test_press_limits_overload_and_errors(simulated_rig, stand):
    clock = simulated_rig.clock
    assert stand.ask("h6.00") == "R"
    stand.ask("e1100.0")
    stand.ask("d")
    clock.advance(10.0)
    assert stand.ask("p") == "SL"
    assert stand.ask("x") == "6.000 mm"
    assert stand.ask("h100.00") == "R" and stand.ask("d") == "R"
    clock.advance(60.0)                              # far past the gauge capacity
    assert stand.ask("p") == "SL"
    assert float(stand.ask("/?\\")[:-2]) == pytest.approx(5000.0, abs=0.2)
    assert stand.ask("z") == "R" and stand.ask("x") == "0.000 mm"
    assert stand.ask("q") == "*10"
    assert stand.ask("e2000") == "*11" and stand.ask("gabc") == "*11"


def test_rig_stop_joins_all_threads_and_rejects_bad_ports():
    before = set(threading.enumerate())
    with SimulatedRig(preset="glass", seed=3) as rig:
        with WaveformGenerator.open(rig.resources["generator"]) as gen:
            gen.frequency = 500.0
    assert set(threading.enumerate()) == before
    with pytest.raises(SimulatorConfigError, match="unknown server"):
        SimulatedRig(ports={"scope": 5026})


def test_real_time_record_is_over_on_the_wall_clock_when_digitize_returns(start_simulated_rig):
    rig = start_simulated_rig(fast=False)
    assert not rig.clock.fast                         # simulated time is the monotonic wall clock
    with Digitizer.open(rig.resources["digitizer"]) as scope:
        dt, n = scope.set_record(0.05, 1000)
        scope.digitize([1])
        returned = rig.clock.now()
        capture = scope.fetch([1])
    assert returned >= capture.t0 + n * dt


def test_serve_forever_prints_resources_and_stops_on_ctrl_c(tmp_path):
    code = ("from effmass.simulators.launcher import serve_forever; serve_forever(preset='steel', "
            f"fast=True, cap_turns=2.0, config_dir={str(tmp_path)!r})")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if "Ctrl-C" in line:
                break
        resource = next(line.split()[1] for line in lines if line.split()[:1] == ["generator"])
        assert f"rig config: {(tmp_path / 'rig.toml').resolve()}" in "".join(lines)
        with WaveformGenerator.open(resource) as gen:
            assert gen.query("*IDN?").startswith("Agilent")
        control = next(line.split()[1] for line in lines if line.split()[:1] == ["control"])
        with ControlClient.from_address(control) as client:
            assert client.cap_turns == 2.0 and client.preset() == "steel"
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0 and "simulated rig stopped" in rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_control_port_gives_the_sample_exact_poles(simulated_rig):
    rig = simulated_rig
    with ControlClient.from_address(rig.resources["control"]) as control:
        control.cap_turns = 0.5
        truth = control.sample_poles()
        stress = rig.plant.sample_stress_pa
        poles, residues = rig.plant.sample.poles_residues(stress)
        assert truth["stress_pa"] == stress
        np.testing.assert_array_equal(np.array(truth["poles_rad_s"]) @ [1, 1j], poles)
        np.testing.assert_array_equal(np.array(truth["residues_kg_rad_s"]) @ [1, 1j], residues)
        assert complex(*truth["omega_star_rad_s"]) == rig.plant.sample.omega_star(stress)
        control.load_empty_cup()
        empty = control.sample_poles()
        assert empty["poles_rad_s"] == [] and empty["omega_star_rad_s"] is None


def test_control_port_states_how_long_a_packing_takes_to_settle(start_simulated_rig, tmp_path, monkeypatch):
    monkeypatch.setenv("EFFMASS_PACKING_CACHE", str(tmp_path / "packings"))
    rig = start_simulated_rig(preset="packing:steel:30", fast=True, seed=0)
    with ControlClient.from_address(rig.resources["control"]) as control:
        assert control.settle_wait_s() == rig.plant.sample.change_wait_s > 5.0
        control.cap_turns = 0.5                          # a new stress, within that wait
        assert control.sample_poles()["stress_pa"] == rig.plant.sample_stress_pa


def test_a_pole_model_settles_at_once(simulated_rig):
    with ControlClient.from_address(simulated_rig.resources["control"]) as control:
        assert control.settle_wait_s() == 0.0


def _slow_control_port(settle_s: float, answer_after_s: float | None):
    """A control port on 127.0.0.1 that states ``settle_s`` and answers the next command after
    ``answer_after_s`` (None: never); yields its port."""
    import socket
    import time

    server = socket.create_server(("127.0.0.1", 0))

    def serve():
        peer, _ = server.accept()
        with peer:
            peer.recv(4096)
            peer.sendall(f"{settle_s!r}\n".encode())          # the answer to SAMPle:SETTle?
            peer.recv(4096)
            if answer_after_s is not None:
                time.sleep(answer_after_s)
                peer.sendall(b'+0,"No error"\n')
            peer.recv(4096)                                   # until the client closes

    thread = threading.Thread(target=serve)
    thread.start()
    return server, thread


@pytest.mark.parametrize("answer_after_s", [0.6, None])
def test_a_slow_sample_is_waited_for_up_to_its_stated_bound_then_named(answer_after_s):
    server, thread = _slow_control_port(1.0, answer_after_s)
    try:
        with ControlClient("127.0.0.1", server.getsockname()[1], timeout_s=0.2) as control:
            if answer_after_s is not None:
                control.cap_turns = 1.0                       # 0.6 s: past the timeout, within the bound
            else:
                with pytest.raises(SimulatorConnectionError, match="did not reach its new equilibrium"):
                    control.cap_turns = 1.0
    finally:
        thread.join(timeout=10)
        server.close()
