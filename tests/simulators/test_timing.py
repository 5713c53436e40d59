"""Timing profiles of the emulators (simulators/timing.py): what each figure does to the
simulated time in fast mode, the relay ranges and the interrupted-query error.

All in virtual time (deterministic for a seed); nothing here measures the wall clock.
"""

from __future__ import annotations

import socket

import pytest

from effmass.simulators.clock import SimClock
from effmass.simulators.digitizer_emulator import DigitizerEmulator
from effmass.simulators.errors import SimulatorConfigError
from effmass.simulators.generator_emulator import GeneratorEmulator
from effmass.simulators.line_server import LineServer
from effmass.simulators.timing import PROFILES, DeviceTiming, profile, relay_range
from tests.simulators.test_emulators import SignalSource

REALISTIC = PROFILES["realistic"]


def _lines(sock: socket.socket, count: int) -> list[bytes]:
    data = b""
    while data.count(b"\n") < count:
        chunk = sock.recv(4096)
        assert chunk, "server closed the connection"
        data += chunk
    return data.split(b"\n")[:count]


@pytest.fixture
def generator_server(request):
    """A generator emulator over a SignalSource on a free port, fast clock, given profile."""
    clock = SimClock(fast=True)
    device = GeneratorEmulator(SignalSource(), clock, DeviceTiming(request.param, clock, 0))
    with LineServer(device.session, port=0, name="generator") as server:
        with socket.create_connection(("127.0.0.1", server.port), timeout=5) as sock:
            yield sock


@pytest.mark.parametrize("generator_server", ["realistic"], indirect=True)
def test_second_query_before_the_first_reply_is_read_is_interrupted(generator_server):
    sock = generator_server
    sock.sendall(b"FREQ?\n*IDN?\n")      # no read between the two queries
    assert _lines(sock, 1) == [b"Agilent Technologies,33522B,MY00000001,4.00-1.19-2.00-52-00"]
    sock.sendall(b"SYST:ERR?\n")
    assert _lines(sock, 1) == [b'-410,"Query INTERRUPTED"']
    sock.sendall(b"SYST:ERR?\n")
    assert _lines(sock, 1) == [b'+0,"No error"']


@pytest.mark.parametrize("generator_server", ["ideal"], indirect=True)
def test_ideal_profile_answers_every_query_in_turn(generator_server):
    sock = generator_server
    sock.sendall(b"FREQ?\n*IDN?\nSYST:ERR?\n")
    assert _lines(sock, 3)[0::2] == [b"+1.00000000000000E+03", b'+0,"No error"']


@pytest.mark.parametrize("vpp, index", [
    (0.004, 0), (0.060, 0), (0.0601, 1), (0.1999, 1), (0.200, 2), (0.5999, 2), (0.600, 3),
    (2.000, 3), (2.001, 4), (6.000, 4), (6.001, 5), (20.0, 5)])
def test_relay_ranges_of_the_33500b(vpp, index):
    assert relay_range(vpp) == index


def test_frequency_change_takes_effect_after_its_processing_time():
    clock = SimClock(fast=True)
    source = SignalSource()
    generator = GeneratorEmulator(source, clock, DeviceTiming(REALISTIC, clock, 0))
    generator.execute(b"OUTP ON")
    before = clock.now()
    generator.execute(b"FREQ 2000")
    delay = source.changed_at - before
    assert REALISTIC.frequency_change.low_s <= delay
    assert delay <= REALISTIC.frequency_change.high_s + 2 * REALISTIC.command.high_s
    # The write leaves the clock alone; a query waits for the instrument (*OPC?).
    assert clock.now() == before
    generator.execute(b"*OPC?")
    assert clock.now() >= source.changed_at + REALISTIC.round_trip.low_s


def test_relay_range_crossing_blanks_the_output_then_restores_it():
    clock = SimClock(fast=True)
    source = SignalSource()
    generator = GeneratorEmulator(source, clock, DeviceTiming(REALISTIC, clock, 0))
    generator.execute(b"OUTP:LOAD INF;VOLT 0.1;OUTP ON")
    start = len(source.drive_changes)
    generator.execute(b"VOLT 1.0")            # 0.1 -> 1.0 Vpp crosses 199.9 and 599.9 mVpp
    blank, back = source.drive_changes[start:]
    assert blank[1] == 0.0 and back[1] == pytest.approx(1.0)
    generator.execute(b"VOLT 1.5")            # same range: no glitch
    assert [c[1] for c in source.drive_changes[start + 2:]] == [pytest.approx(1.5)]


def test_digitize_costs_the_record_plus_arm_and_complete_in_virtual_time():
    clock = SimClock(fast=True)
    source = SignalSource()
    digitizer = DigitizerEmulator(source, clock, timing=DeviceTiming(REALISTIC, clock, 0))
    digitizer.execute(b":TIM:RANG 0.01;:TIM:REF LEFT;:TRIG:SOUR LINE")
    before = clock.now()
    assert digitizer.execute(b":DIG CHAN1;*OPC?") == b"1\n"
    least = 0.01 + REALISTIC.digitize_arm.low_s + REALISTIC.digitize_complete.low_s
    assert clock.now() - before >= least + REALISTIC.round_trip.low_s


def test_transfer_costs_the_bytes_at_the_transfer_rate():
    clock = SimClock(fast=True)
    digitizer = DigitizerEmulator(SignalSource(), clock, timing=DeviceTiming(REALISTIC, clock, 0))
    digitizer.execute(b":WAV:POIN 4000;:TIM:RANG 0.01;:TRIG:SOUR LINE;:WAV:FORM WORD;:DIG CHAN1")
    before = clock.now()
    reply = digitizer.execute(b":WAV:DATA?")
    fixed = REALISTIC.transfer_fixed.low_s + REALISTIC.round_trip.low_s
    assert clock.now() - before >= fixed + len(reply) / REALISTIC.transfer_bytes_per_s


def test_unknown_profile_is_refused_with_the_known_names():
    with pytest.raises(SimulatorConfigError, match="ideal, realistic"):
        profile("fastest")
