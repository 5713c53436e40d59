"""Fault injection in the emulators (simulators/faults.py), seen through the real drivers."""

from __future__ import annotations

import pytest

from effmass.drivers.digitizer import Digitizer
from effmass.drivers.errors import ConnectionFailed, InstrumentReportedError, InstrumentTimeout, MalformedReply
from effmass.drivers.waveform_generator import WaveformGenerator
from effmass.simulators.errors import SimulatorConfigError
from effmass.simulators.faults import Fault


@pytest.fixture
def generator(simulated_rig):
    # A long timeout: a dropped or refused connection must be seen as such at once, not
    # by a timeout racing the emulator's thread on a loaded machine.
    gen = WaveformGenerator.open(simulated_rig.resources["generator"], 10.0)
    yield gen
    gen.close()


def test_a_dropped_connection_is_a_lost_link_and_the_next_query_reconnects(simulated_rig, generator):
    simulated_rig.faults["generator"].add(Fault("drop", match="FREQ", at=1))
    with pytest.raises(ConnectionFailed, match="lost the connection"):
        _ = generator.frequency
    assert generator.frequency == 1000.0


def test_a_late_reply_times_out_and_is_never_taken_for_the_next_answer(simulated_rig, generator):
    generator.transport.timeout_s = 0.3
    simulated_rig.faults["generator"].add(Fault("delay", match=r"\*OPC", at=1, duration_s=0.5))
    with pytest.raises(InstrumentTimeout):
        generator.wait_complete()
    assert generator.frequency == 1000.0  # not the late "1"


@pytest.mark.parametrize("kind", ["garble", "truncate"])
def test_a_garbled_or_truncated_reply_is_refused(simulated_rig, generator, kind):
    generator.transport.timeout_s = 0.3  # a truncated reply has no end: it times out
    simulated_rig.faults["generator"].add(Fault(kind, match="FREQ", at=1))
    with pytest.raises((MalformedReply, InstrumentTimeout)):
        _ = generator.frequency
    assert generator.frequency == 1000.0


def test_an_injected_error_and_a_reset_behind_the_controllers_back(simulated_rig, generator):
    generator.output = True
    plan = simulated_rig.faults["generator"]
    plan.add(Fault("error", match="OUTP", at=1))
    with pytest.raises(InstrumentReportedError, match="-350"):
        generator.output = True
    plan.add(Fault("reset", match="FREQ", at=1))
    _ = generator.frequency
    assert simulated_rig.generator.output_on is False and generator.output is False


def test_refused_connections_for_a_while(simulated_rig, generator):
    simulated_rig.faults["generator"].add(Fault("refuse", match="FREQ", at=1, duration_s=30.0))
    with pytest.raises(ConnectionFailed):
        _ = generator.frequency
    with pytest.raises(ConnectionFailed, match="unreachable"):
        _ = generator.frequency
    simulated_rig.faults["generator"].clear()
    assert generator.frequency == 1000.0


def test_overload_and_a_truncated_block_on_the_digitizer(simulated_rig):
    plan = simulated_rig.faults["digitizer"]
    with Digitizer.open(simulated_rig.resources["digitizer"], 1.0) as scope:
        scope.set_record(0.01, 1000)
        scope.digitize([1])
        plan.add(Fault("overload", match="DATA", at=1))
        assert scope.fetch([1]).overload[1]
        plan.add(Fault("truncate_block", match="DATA", at=1))
        with pytest.raises((MalformedReply, InstrumentTimeout)):
            scope.fetch([1])


def test_unknown_fault_kinds_are_refused():
    with pytest.raises(SimulatorConfigError, match="unknown fault kind"):
        Fault("gremlins")
