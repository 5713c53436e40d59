"""SIGTERM/SIGHUP as Ctrl-C, and no second signal inside the safe path (findings 1 and 7)."""

from __future__ import annotations

import os
import signal

import pytest

from effmass.app.stop_signals import Interrupted, received, shielded, stopping_on_signals


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_the_first_signal_raises_an_interrupt_with_its_exit_code(signum):
    with stopping_on_signals():
        with pytest.raises(KeyboardInterrupt) as stop:
            os.kill(os.getpid(), signum)
    assert isinstance(stop.value, Interrupted) and stop.value.exit_code == 128 + signum


def test_a_signal_inside_the_safe_path_waits_for_its_end_and_a_second_is_ignored(capfd):
    done = []
    with stopping_on_signals():
        with pytest.raises(Interrupted):
            with shielded():
                os.kill(os.getpid(), signal.SIGINT)
                os.kill(os.getpid(), signal.SIGTERM)
                done.append("safe path finished")
        assert received() == signal.SIGINT
        os.kill(os.getpid(), signal.SIGINT)  # after the first: only acknowledged
    assert done == ["safe path finished"]
    assert "already stopping" in capfd.readouterr().err


def test_a_signal_during_a_failing_safe_path_keeps_the_failure():
    with stopping_on_signals():
        with pytest.raises(RuntimeError, match="instrument gone"):
            with shielded():
                os.kill(os.getpid(), signal.SIGTERM)
                raise RuntimeError("instrument gone")
