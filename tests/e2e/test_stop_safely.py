"""Whatever ends a sweep process, the generator output ends up off (issue 12, findings 1, 3, 7).

A sweep runs as its own ``effmass`` process against the simulated rig of the test; it is
stopped by a signal, killed, or meets a second process. Afterwards the generator output is
read back through the real driver and the run file is read.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from effmass.app.cli import main
from effmass.app.errors import StorageError
from effmass.app.storage.reader import LiveRun, read_run
from effmass.drivers.waveform_generator import WaveformGenerator

LONG = ["--start-hz", "100", "--stop-hz", "14990", "--step-hz", "10"]
DEADLINE_S = 60.0


def _env(tmp_path):
    return {**os.environ, "EFFMASS_LOG_DIR": str(tmp_path / "logs")}


def start_sweep(rig_config, cup, out, tmp_path):
    """A sweep process, returned once its run file holds a measured point: the sweep is
    driving then (its stderr is a pipe, read by :func:`finish`)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "effmass.app.cli", "sweep", "--rig", str(rig_config),
         "--cup-mass", str(cup), "--out", str(out), *LONG],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=_env(tmp_path))
    return _once(proc, lambda: stored_points(out) > 0, "the sweep did not start")


def _once(proc, started, what: str):
    """``proc`` once ``started()`` holds; killed, and the test failed saying ``what``, if it
    exits or hangs before."""
    deadline = time.monotonic() + DEADLINE_S  # fails only on a hang, times nothing
    while not started():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            _, err = proc.communicate(timeout=DEADLINE_S)
            pytest.fail(f"{what} (exit {proc.returncode}): {err!r}")
        time.sleep(0.05)
    return proc


def stored_points(path) -> int:
    """The points the live run file at ``path`` holds; 0 until it is there and readable."""
    try:
        with LiveRun(path) as live:
            return live.refresh()
    except (StorageError, KeyError):  # not created yet, or not yet in SWMR mode
        return 0


def finish(proc) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=DEADLINE_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate(timeout=DEADLINE_S)
        pytest.fail("the sweep process hung after the signal")
    return proc.returncode, err


def output_is_on(simulated_rig) -> bool:
    with WaveformGenerator.open(simulated_rig.resources["generator"], 2.0) as gen:
        return gen.output


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_term_and_hup_take_the_ctrl_c_path(simulated_rig, simulated_rig_config, cup, tmp_path,
                                           signum, code):
    out = tmp_path / "run.h5"
    proc = start_sweep(simulated_rig_config, cup, out, tmp_path)
    assert simulated_rig.generator.output_on
    os.kill(proc.pid, signum)
    returncode, err = finish(proc)
    assert returncode == code, err
    final = err.strip().splitlines()[-1]
    assert signal.Signals(signum).name in final and "OFF (read back" in final
    assert not simulated_rig.generator.output_on and not output_is_on(simulated_rig)
    run = read_run(out)
    assert run.status == "aborted" and run.completed_points > 0


def test_a_second_ctrl_c_cannot_break_the_safe_path(simulated_rig, simulated_rig_config, cup,
                                                    tmp_path):
    out = tmp_path / "run.h5"
    proc = start_sweep(simulated_rig_config, cup, out, tmp_path)
    os.kill(proc.pid, signal.SIGINT)
    os.kill(proc.pid, signal.SIGINT)
    returncode, err = finish(proc)
    assert returncode == 130, err
    assert not simulated_rig.generator.output_on
    run = read_run(out)
    assert run.status == "aborted" and run.completed_points > 0


def test_the_watchdog_switches_the_output_off_after_sigkill(simulated_rig, simulated_rig_config,
                                                            cup, tmp_path):
    proc = start_sweep(simulated_rig_config, cup, tmp_path / "run.h5", tmp_path)
    assert simulated_rig.generator.output_on
    os.kill(proc.pid, signal.SIGKILL)
    returncode, err = finish(proc)
    assert returncode == -signal.SIGKILL
    deadline = time.monotonic() + DEADLINE_S  # fails only on a hang, times nothing
    while simulated_rig.generator.output_on and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not simulated_rig.generator.output_on
    assert read_run(tmp_path / "run.h5").status == "running"  # resumable


def test_a_second_process_is_refused_before_it_touches_the_rig(simulated_rig, simulated_rig_config,
                                                               cup, tmp_path, capsys):
    out = tmp_path / "run.h5"
    proc = start_sweep(simulated_rig_config, cup, out, tmp_path)
    try:
        code = main(["sweep", "--rig", str(simulated_rig_config), "--cup-mass", str(cup),
                     "--out", str(out), "--resume"])
        err = capsys.readouterr().err
        assert code == 2 and "in use" in err and f"process {proc.pid}" in err, err
        assert "Generator output" not in err  # it opened nothing, so it reports nothing
    finally:
        os.kill(proc.pid, signal.SIGTERM)
        returncode, first = finish(proc)
    # The running sweep was not disturbed: it stopped on the signal, not on a fault.
    assert returncode == 143, first
    assert read_run(out).status == "aborted"


def test_safe_command_switches_the_output_off_and_reads_it_back(simulated_rig, simulated_rig_config,
                                                                capsys):
    gen = WaveformGenerator.open(simulated_rig.resources["generator"], 2.0)
    gen.output = True
    assert gen.output is True
    gen.close()  # not its safe(): the output stays on
    assert main(["safe", "--rig", str(simulated_rig_config)]) == 0
    assert "OFF (read back)" in capsys.readouterr().out
    assert not simulated_rig.generator.output_on


def test_ctrl_c_during_a_multisine_switches_the_output_off_and_keeps_an_aborted_file(
        simulated_rig, simulated_rig_config, cup, tmp_path):
    """The multisine is one measurement written at its end: Ctrl-C while it drives takes
    the same safe path (output off, read back) and still leaves a run file, "aborted"."""
    out = tmp_path / "ms.h5"
    proc = subprocess.Popen(
        [sys.executable, "-m", "effmass.app.cli", "sweep", "--rig", str(simulated_rig_config),
         "--cup-mass", str(cup), "--out", str(out), "--mode", "multisine",
         "--start-hz", "2000", "--stop-hz", "6000"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=_env(tmp_path))
    _once(proc, lambda: simulated_rig.generator.output_on, "the multisine did not start driving")
    os.kill(proc.pid, signal.SIGINT)
    returncode, err = finish(proc)
    assert returncode == 130, err
    assert "OFF (read back" in err.strip().splitlines()[-1], err
    assert not simulated_rig.generator.output_on and not output_is_on(simulated_rig)
    run = read_run(out)
    assert run.status == "aborted" and run.run["metadata"]["stop_reason"] == "interrupted (Ctrl-C)"
