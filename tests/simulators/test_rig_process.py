"""The simulated rig in a process of its own (simulators/rig_process.py): started, used through
the real drivers and the control port's virtual clock, ended by its pid, its death reported as
the simulated rig stopping, and never outliving the program that started it."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from effmass.analysis.spectrum import Spectrum
from effmass.app.commands.wiring import open_rig, simulated_session
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.runner import SweepRunner
from effmass.simulators.control import ControlClient
from effmass.simulators.errors import SimulatorConfigError
from effmass.simulators.rig_process import RigProcess, SimulatedRigStopped

DEADLINE_S = 60.0
SHORT = FrequencyPlan(start_hz=2000.0, stop_hz=2190.0, step_hz=10.0)


def _gone(pid: int, within_s: float = DEADLINE_S) -> bool:
    """Whether process ``pid`` has disappeared (or is a zombie) within ``within_s``."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
        except OSError:
            return True
        if state == "Z":
            return True
        time.sleep(0.05)
    return False


def _sweep(rig, sim_facts):
    points = []
    runner = SweepRunner(rig, SHORT, SweepSettings(), cup_mass=sim_facts.cup_mass_kg,
                         clock=rig.clock, subscribers=[points.append])
    summary = runner.run()
    measured = [e for e in points if hasattr(e, "mass")]
    return summary, np.array([e.mass for e in measured]), np.array([e.mass_std for e in measured])


def test_a_sweep_through_a_rig_process_is_the_sweep_of_the_same_rig_in_process(tmp_path):
    """Same seed, same exchanges: the same points and the same virtual time, so the child's
    clock is charged as the in-process one (the runner reads it over the port). Not to the
    last digit, in one process as in two: at what virtual time a write no one waits for is
    handled depends on how its emulator's thread interleaves with the control port's, and
    that can move a slow reply or restart a list."""
    results = {}
    for process in (True, False):
        with simulated_session(tmp_path / f"rig-{process}", process=process, timing="realistic",
                               seed=3) as (sim, hands, rig):
            if process:
                assert sim.pid != os.getpid() and not _gone(sim.pid, 0.0)
            t0 = hands.now()
            summary, mass, std = _sweep(rig, sim.facts)
            results[process] = (summary.status, mass, std, hands.now() - t0, sim.facts)
        if process:
            assert _gone(sim.pid)
    (status, mass, std, took, facts), (_, mass_in, std_in, took_in, facts_in) = \
        results[True], results[False]
    assert status == "completed" and mass.size == mass_in.size == SHORT.n_points
    assert np.all(np.abs(mass - mass_in) < 5 * np.hypot(std, std_in))
    assert took == pytest.approx(took_in, rel=0.1)
    assert facts == facts_in


def test_the_rig_config_the_child_writes_opens_like_an_in_process_one(tmp_path):
    with RigProcess(config_dir=tmp_path / "rig", preset="glass", fast=True, timing="ideal") as sim:
        assert sim.config_path == tmp_path / "rig" / "rig.toml"
        with open_rig(sim.config_path) as rig:
            assert set(rig.identities()) >= {"generator", "digitizer"}
            assert rig.clock.sleep(0.25) == pytest.approx(rig.clock.now())
        assert sim.stopped(wait_s=0.0) is None
        assert sim.facts.material == "glass beads" and sim.facts.preset == "glass"
        pid = sim.pid
    assert _gone(pid)


def test_a_sample_the_child_cannot_build_is_refused_with_its_own_error(tmp_path):
    with pytest.raises(SimulatorConfigError, match="packing:<material>"):
        RigProcess(config_dir=tmp_path, preset="packing:gold").start()


def test_a_killed_rig_process_ends_the_session_as_the_simulated_rig_stopping(tmp_path):
    with pytest.raises(SimulatedRigStopped) as stopped:
        with simulated_session(tmp_path / "rig", process=True, timing="ideal") as (sim, hands,
                                                                                   rig):
            os.kill(sim.pid, signal.SIGKILL)
            assert _gone(sim.pid)
            rig.shaker.generator.wait_complete()
    message = str(stopped.value)
    assert message.startswith("the simulated rig stopped") and "SIGKILL" in message


@contextlib.contextmanager
def _demo(tmp_path, **popen):
    """An ``effmass demo`` process (2 short stresses) once it is sweeping the empty cup:
    ``(demo, pid of its rig process, the rest of its stderr)``; killed and reaped after."""
    demo = subprocess.Popen(
        [sys.executable, "-m", "effmass.app.cli", "demo", "--out", str(tmp_path / "demo"),
         "--stresses", "2", "--step-hz", "100", "--rig-process"],
        stderr=subprocess.PIPE, text=True,
        env={**os.environ, "EFFMASS_LOG_DIR": str(tmp_path / "logs")}, **popen)
    try:
        line = demo.stderr.readline()
        assert "process" in line, line
        child = int(line.split("process ")[1].split(")")[0])
        assert demo.stderr.readline().startswith("1/4 cup mass")
        yield demo, child, demo.stderr.read
    finally:
        demo.kill()
        demo.wait()
        demo.stderr.close()


def test_the_demo_reports_its_rig_process_killed_mid_run_and_leaves_no_process(tmp_path):
    with _demo(tmp_path) as (demo, child, rest):
        os.kill(child, signal.SIGKILL)
        err = rest()
        assert demo.wait(timeout=DEADLINE_S) == 2
    assert "effmass demo: error: the simulated rig stopped" in err and "SIGKILL" in err
    assert "Traceback" not in err
    assert _gone(child)


def test_ctrl_c_reaches_the_demo_not_its_rig_process_which_ends_with_it(tmp_path):
    """The terminal's SIGINT goes to the foreground process group; the rig's process is in a
    session of its own, so the demo's safe path still finds the generator to switch off."""
    with _demo(tmp_path, start_new_session=True) as (demo, child, rest):
        time.sleep(0.5)          # into the empty cup's sweep
        os.killpg(demo.pid, signal.SIGINT)
        err = rest()
        assert demo.wait(timeout=DEADLINE_S) == 130
    assert "Generator output: OFF (read back from the generator)" in err
    assert _gone(child)


def test_a_rig_process_does_not_outlive_the_program_that_started_it(tmp_path):
    """A parent killed without a chance to stop its rig: the child sees its stdin close."""
    script = ("import sys; from effmass.simulators.rig_process import RigProcess\n"
              "sim = RigProcess(timing='ideal').start()\n"
              "print(sim.pid, flush=True)\n"
              "sys.stdin.read()\n")
    parent = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        assert not _gone(child, 0.0)
        parent.kill()
        parent.wait(timeout=DEADLINE_S)
    finally:
        parent.kill()
        parent.wait()
        parent.stdin.close()
        parent.stdout.close()
    assert _gone(child)



def test_a_rig_process_replays_a_spectrum_handed_to_it(tmp_path):
    """The options travel pickled, so a recorded spectrum object reaches the child whole."""
    f = np.linspace(100.0, 15000.0, 50)
    recorded = Spectrum(f_hz=f, mass=0.1 + 0.01j * np.sin(f / 1000), stress_pa=2e5,
                        static_mass_kg=0.1)
    with RigProcess(config_dir=tmp_path, replay=recorded, timing="ideal") as sim, \
            ControlClient.from_address(sim.resources["control"]) as hands:
        assert sim.facts.material == "replay" and hands.preset() == "replay"
        assert hands.stress_pa() >= 0.0
