"""SCPI layer, clock and the generator / digitizer emulators over real localhost sockets.

The emulators are exercised here against a small deterministic signal source with the
plant's interface, so that the codes on the wire can be predicted exactly; the emulators
over the real Plant are tested in test_launcher.py.
"""

from __future__ import annotations

import contextlib
import math
import re
import socket
import threading
import time

import numpy as np
import pytest
import pyvisa
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.simulators.clock import SimClock
from effmass.simulators.digitizer_emulator import DigitizerEmulator, quantise
from effmass.simulators.errors import SimulatorError
from effmass.simulators.generator_emulator import GeneratorEmulator, vpp_from_unit, vpp_to_unit
from effmass.simulators.line_server import LineServer
from effmass.simulators.scpi_parser import (
    ErrorQueue,
    ScpiDevice,
    ScpiError,
    header_regex,
    keyword_regex,
    parse_number,
)


class SignalSource:
    """Plant stand-in: records drive changes; `acquire` returns ``shape(t)`` on every channel."""

    def __init__(self, shape=None):
        self.drive_changes = []
        self.changes_at = []
        self.shape = shape or (lambda t: 0.5 * np.sin(2 * np.pi * 1e3 * t))
        self.acquired = []

    def set_generator(self, frequency_hz, amplitude_vpp, offset_v, output_on,
                      phase_continuous=True, at=None, harmonics=()):
        self.harmonics = harmonics
        self.drive_changes.append((frequency_hz, amplitude_vpp, offset_v, output_on,
                                   phase_continuous))
        self.changes_at.append(at)
        self.changed_at = at

    def cancel_changes_after(self, t):
        kept = [i for i, at in enumerate(self.changes_at) if at is None or at <= t]
        self.drive_changes = [self.drive_changes[i] for i in kept]
        self.changes_at = [self.changes_at[i] for i in kept]

    def acquire(self, t0, n, dt):
        self.acquired.append((t0, n, dt))
        t = t0 + dt * np.arange(n)
        v = self.shape(t)
        return {"force": v, "accel1": 2.0 * v, "accel2": -v, "drive": 0.1 * v}


@pytest.fixture
def bench():
    """A generator and a digitizer emulator on free ports over one SignalSource, fast clock."""
    clock = SimClock(fast=True)
    source = SignalSource()
    generator = GeneratorEmulator(source, clock)
    digitizer = DigitizerEmulator(source, clock, trigger=generator.next_sync_edge)
    with contextlib.ExitStack() as started:         # a server that started is stopped, whatever follows
        servers = [started.enter_context(LineServer(d.session, port=0, name=n))
                   for d, n in ((generator, "generator"), (digitizer, "digitizer"))]
        yield {"clock": clock, "source": source, "generator": generator, "digitizer": digitizer,
               "ports": {"generator": servers[0].port, "digitizer": servers[1].port}}


@pytest.fixture
def visa():
    rm = pyvisa.ResourceManager("@py")
    opened = []

    def open_port(port, timeout_ms=3000):
        inst = rm.open_resource(f"TCPIP0::127.0.0.1::{port}::SOCKET", read_termination="\n",
                                write_termination="\n", timeout=timeout_ms)
        opened.append(inst)
        return inst

    yield open_port
    for inst in opened:
        inst.close()
    rm.close()


class RawClient:
    def __init__(self, port):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=3)
        self.buffer = b""

    def send(self, line: str):
        self.sock.sendall(line.encode() + b"\n")

    def do(self, line: str) -> None:
        """Send commands and wait until the instrument has executed them."""
        assert self.query(f"{line};*OPC?").endswith("1")

    def query(self, line: str) -> str:
        self.send(line)
        while b"\n" not in self.buffer:
            self.buffer += self.sock.recv(4096)
        reply, _, self.buffer = self.buffer.partition(b"\n")
        return reply.decode()

    def close(self):
        self.sock.close()


@pytest.fixture
def raw():
    clients = []

    def connect(port):
        clients.append(RawClient(port))
        return clients[-1]

    yield connect
    for c in clients:
        c.close()


# ------------------------------------------------------------------ SCPI parsing

keyword = st.tuples(st.text("ABCDEFGHIJKLMNOPQRSTUVWXYZ", min_size=1, max_size=4),
                    st.text("abcdefghijklmnopqrstuvwxyz", min_size=0, max_size=6))


def random_case(draw, text):
    flips = draw(st.lists(st.booleans(), min_size=len(text), max_size=len(text)))
    return "".join(c.lower() if f else c.upper() for c, f in zip(text, flips))


@settings(deadline=None, max_examples=60)
@given(parts=keyword, data=st.data())
def test_keyword_matches_short_and_long_form_in_any_case(parts, data):
    short, rest = parts
    regex = re.compile(keyword_regex(short + rest) + "$", re.IGNORECASE)
    assert regex.match(random_case(data.draw, short))
    assert regex.match(random_case(data.draw, short + rest))
    for cut in range(1, len(rest)):       # SCPI allows no form between short and long
        assert not regex.match(short + rest[:cut])


@settings(deadline=None, max_examples=40)
@given(suffix=st.integers(1, 9), use_prefix=st.booleans(), long_form=st.booleans(),
       colon=st.booleans(), data=st.data())
def test_header_pattern_with_optional_prefix_and_suffix(suffix, use_prefix, long_form,
                                                        colon, data):
    regex = header_regex("[SOURce#:]FREQuency?")
    head = ("SOURCE" if long_form else "SOUR") + str(suffix) + ":" if use_prefix else ""
    text = (":" if colon else "") + random_case(data.draw, head + "FREQ") + "?"
    match = regex.match(text)
    assert match is not None
    assert (int(match.group(1)) if match.group(1) else 1) == (suffix if use_prefix else 1)
    assert not regex.match(text[:-1])     # a query pattern does not match the command


@settings(deadline=None, max_examples=80)
@given(value=st.floats(-1e300, 1e300, allow_nan=False),
       style=st.sampled_from(["{:.17g}", "{:+.14E}", "{:e}", "{!r}"]))
def test_parse_number_reads_back_what_was_formatted(value, style):
    text = style.format(value)
    assert parse_number(text) == pytest.approx(float(text), rel=0, abs=0)


def test_parse_number_specials_and_errors():
    assert parse_number("min", minimum=1e-6, maximum=2e7, default=1e3) == 1e-6
    assert parse_number("MAXimum", minimum=1e-6, maximum=2e7) == 2e7
    assert parse_number(" DEF ", default=1e3) == 1e3
    with pytest.raises(ScpiError) as err:
        parse_number("MAX")               # no maximum for this parameter
    assert err.value.code == -224
    with pytest.raises(ScpiError) as err:
        parse_number("12 volts")
    assert err.value.code == -104
    with pytest.raises(ScpiError) as err:
        parse_number("1.8E+308")          # overflows a double
    assert err.value.code == -222


def test_error_queue_is_fifo_bounded_and_cleared():
    queue = ErrorQueue()
    assert queue.pop() == '+0,"No error"'
    for i in range(ErrorQueue.capacity + 5):
        queue.push(-222, f"entry {i}")
    entries = [queue.pop() for _ in range(ErrorQueue.capacity)]
    assert entries[0] == '-222,"entry 0"'
    assert entries[-1] == '-350,"Queue overflow"'
    assert queue.pop() == '+0,"No error"'


class Thing(ScpiDevice):
    idn = "Test,Thing,0,1"

    def reset(self):
        self.level = 1.0

    def commands(self):
        from effmass.simulators.scpi_parser import Command
        return [Command("LEVel", lambda c: setattr(self, "level", self.clamp(
                    parse_number(c.arg(), maximum=10.0), 0.0, 10.0, "level")), 1),
                Command("LEVel?", lambda c: repr(self.level)),
                Command("SUB:LEVel?", lambda c: "sub")]


def test_device_dispatch_errors_and_compound_paths():
    thing = Thing()
    assert thing.execute(b"*idn?;LEV 3;lev?") == b"Test,Thing,0,1;3.0\n"
    assert thing.execute(b"LEVEL 12") is None and thing.level == 10.0   # clamped
    assert thing.execute(b"NOPE;LEV xyz;LEV;LEV 1,2") is None
    errors = [thing.execute(b"SYST:ERR?").decode().strip() for _ in range(6)]
    assert [int(e.split(",")[0]) for e in errors] == [-222, -113, -104, -109, -108, 0]
    assert "Undefined header" in errors[1] and "NOPE" in errors[1]
    assert thing.execute(b":SUB:LEV?;LEV?") == b"sub;sub\n"   # relative to SUB
    assert thing.execute(b"SUB:LEV?;:LEV?") == b"sub;10.0\n"  # ':' returns to the root
    thing.execute(b"LEV 2;*RST;*CLS")
    assert thing.level == 1.0 and len(thing.errors) == 0


@settings(deadline=None, max_examples=60)
@given(vpp=st.floats(2e-3, 20.0), unit=st.sampled_from(["VPP", "VRMS", "DBM"]),
       load=st.floats(1.0, 1e4))
def test_amplitude_units_round_trip(vpp, unit, load):
    assert vpp_from_unit(vpp_to_unit(vpp, unit, load), unit, load) == pytest.approx(vpp)
    if unit == "VRMS":
        assert vpp_to_unit(vpp, unit, load) == pytest.approx(vpp / (2 * math.sqrt(2)))


@settings(deadline=None, max_examples=60)
@given(u=st.lists(st.floats(-0.49, 0.49), min_size=1, max_size=50),
       range_v=st.floats(8e-3, 40.0), offset_v=st.floats(-2.0, 2.0),
       fmt=st.sampled_from(["BYTE", "WORD"]))
def test_codes_decode_within_half_a_step(u, range_v, offset_v, fmt):
    volts = offset_v + range_v * np.array(u)
    codes = quantise(volts, range_v, offset_v, fmt).astype(float)
    bits, adc_steps = (8, 256) if fmt == "BYTE" else (16, 4096)
    decoded = (codes - 2 ** (bits - 1)) * range_v / 2 ** bits + offset_v
    assert np.all(np.abs(decoded - volts) <= 0.5 * range_v / adc_steps * (1 + 1e-9))


@settings(deadline=None, max_examples=60)
@given(range_s=st.floats(1e-8, 500.0), points=st.integers(100, 65536))
def test_record_fills_the_timebase_at_the_requested_points(range_s, points):
    scope = DigitizerEmulator(SignalSource(), SimClock(fast=True))
    scope.execute(f":TIMebase:RANGe {range_s!r};:WAVeform:POINts {points}".encode())
    n, dt = scope.record_timing()
    assert n == min(points, max(2, int(range_s * 5e9)))       # capped at 5 GSa/s
    assert n * dt == pytest.approx(range_s, rel=1e-12)
    assert float(scope.execute(b":ACQuire:SRATe?")) == pytest.approx(n / range_s, rel=1e-9)


# ------------------------------------------------------------------ clock

def test_fast_clock_moves_only_when_told_and_is_thread_safe():
    clock = SimClock(fast=True)
    assert clock.now() == 0.0
    workers = [threading.Thread(target=lambda: [clock.advance(1e-3) for _ in range(500)])
               for _ in range(4)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert clock.now() == pytest.approx(2.0, abs=1e-9)
    assert clock.sleep_until(1.0) == pytest.approx(2.0)     # never goes back
    assert clock.sleep_until(5.5) == 5.5
    with pytest.raises(SimulatorError, match="non-negative"):
        clock.advance(-1.0)
    with pytest.raises(SimulatorError, match="finite"):
        clock.sleep_until(math.nan)


def test_real_clock_follows_wall_time():
    clock = SimClock(fast=False)
    wall_before = time.monotonic()
    start = clock.now()
    after = clock.advance(0.02)
    wall_after = time.monotonic()
    assert after - start >= 0.02 - 1e-9                 # advancing waits the whole step
    assert after - start <= wall_after - wall_before    # and never runs ahead of the wall clock


# ------------------------------------------------------------------ generator

def test_generator_over_raw_socket_load_and_ranges(bench, raw):
    gen = raw(bench["ports"]["generator"])
    source = bench["source"]
    assert gen.query("*IDN?").startswith("Agilent Technologies,33522B,")
    gen.do("FREQ 1234.5;VOLT 1.0;OUTP ON")
    assert gen.query("OUTP?") == "1"
    assert float(gen.query("SOURce1:FREQuency?")) == 1234.5
    # One drive change per program line, with the EMF: 1 Vpp into 50 ohm is 2 Vpp open.
    assert source.drive_changes[-1] == (1234.5, 2.0, 0.0, True, True)
    gen.do("OUTP:LOAD INF")
    assert float(gen.query("VOLT?")) == pytest.approx(2.0)   # display doubles, output same
    assert source.drive_changes[-1][1] == 2.0
    gen.do("VOLT 25")                                        # above 20 Vpp at high Z
    assert gen.query("SYST:ERR?").startswith('-222,"Data out of range')
    assert float(gen.query("VOLT?")) == pytest.approx(20.0)
    gen.do("VOLT:UNIT VRMS;VOLT 1")
    assert source.drive_changes[-1][1] == pytest.approx(2 * math.sqrt(2))
    gen.do("VOLT:UNIT DBM")
    assert gen.query("SYST:ERR?").startswith("-221,")            # dBm needs a finite load
    gen.do("PHAS 90")
    assert source.drive_changes[-1][4] is False                  # a phase jump
    gen.do("SOUR2:FREQ 10")
    assert gen.query("SYST:ERR?").startswith("-114,")
    gen.do("APPL:SIN 500,0.5,0.1")
    assert gen.query("APPL?") == \
        '"SIN +5.00000000000000E+02,+5.00000000000000E-01,+1.00000000000000E-01"'
    assert gen.query("SYST:ERR?") == '+0,"No error"'


def test_generator_sync_edges_follow_the_phase(bench):
    gen, clock = bench["generator"], bench["clock"]
    assert gen.next_sync_edge(0.0) is None                       # output off: no sync
    gen.execute(b"FREQ 100;OUTP ON")
    clock.advance(0.0123)
    edge = gen.next_sync_edge(clock.now())
    assert edge == pytest.approx(0.02)
    gen.execute(b"FREQ 1000")                                    # phase-continuous change
    assert gen.next_sync_edge(clock.now()) == pytest.approx(0.0123 + 0.77 / 1e3)   # 0.77 cycle left


def test_generator_through_pyvisa(bench, visa):
    gen = visa(bench["ports"]["generator"])
    assert gen.query("*IDN?").split(",")[1] == "33522B"
    gen.write("*RST;*CLS;OUTP:LOAD INF;FUNC SIN;FREQ 2e3;VOLT 0.75;OUTP ON")
    assert float(gen.query("FREQ?")) == 2e3
    assert float(gen.query("OUTP:LOAD?")) == 9.9e37
    assert gen.query("SYST:ERR?") == '+0,"No error"'
    # One change for the whole line; *RST restarts the carrier, so it is a phase jump.
    assert bench["source"].drive_changes[-1] == (2e3, 0.75, 0.0, True, False)


# ------------------------------------------------------------------ digitizer

def read_block(inst, fmt):
    return inst.query_binary_values(":WAVeform:DATA?", datatype="H" if fmt == "WORD" else "B",
                                    is_big_endian=True, container=np.array)


def test_digitize_and_fetch_word_and_byte_through_pyvisa(bench, visa):
    scope = visa(bench["ports"]["digitizer"])
    scope.write(":TIMebase:RANGe 2e-3;:TIMebase:REFerence LEFT;:TIMebase:POSition 0")
    scope.write(":WAVeform:POINts 4096;:CHANnel1:RANGe 2.0;:CHANnel2:RANGe 2.4")
    assert float(scope.query(":ACQuire:SRATe?")) == pytest.approx(4096 / 2e-3)
    scope.write(":DIGitize CHANnel1,CHANnel2")
    assert scope.query("*OPC?") == "1"
    t0, n, dt = bench["source"].acquired[-1]
    expected = {1: 0.5 * np.sin(2 * np.pi * 1e3 * (t0 + dt * np.arange(n)))}
    expected[2] = 2 * expected[1]
    for fmt, lsb_fraction in (("WORD", 1 / 4096), ("BYTE", 1 / 256)):
        for ch, range_v in ((1, 2.0), (2, 2.4)):
            scope.write(f":WAVeform:SOURce CHANnel{ch};:WAVeform:FORMat {fmt}")
            pre = [float(x) for x in scope.query(":WAVeform:PREamble?").split(",")]
            codes = read_block(scope, fmt)
            assert codes.size == pre[2] == n == 4096
            assert pre[4] == pytest.approx(dt) and pre[5] == 0.0
            volts = (codes - pre[9]) * pre[7] + pre[8]
            assert np.max(np.abs(volts - expected[ch])) <= 0.51 * lsb_fraction * range_v
    assert scope.query(":SYST:ERR?") == '+0,"No error"'


def test_block_payload_with_terminator_bytes_survives(bench, visa):
    # A ramp over the whole screen produces every code, 0x0A and 0x0D included.
    bench["source"].shape = lambda t: np.linspace(-1.0, 1.0, t.size)
    scope = visa(bench["ports"]["digitizer"])
    scope.write(":CHANnel1:RANGe 2;:WAVeform:POINts 65536;:DIGitize CHANnel1")
    scope.write(":WAVeform:FORMat BYTE;:WAVeform:SOURce CHANnel1")
    codes = read_block(scope, "BYTE")
    assert {0x0A, 0x0D} <= set(codes.tolist())
    np.testing.assert_array_equal(codes, quantise(np.linspace(-1, 1, 65536), 2.0, 0.0, "BYTE"))
    assert scope.query("*IDN?").startswith("KEYSIGHT")   # the stream is still in step


def test_clip_codes_when_the_signal_exceeds_the_range(bench, visa):
    bench["source"].shape = lambda t: 3.0 * np.sin(2 * np.pi * 1e3 * t)
    scope = visa(bench["ports"]["digitizer"])
    scope.write(":CHANnel1:RANGe 2;:TIMebase:RANGe 1e-3;:WAVeform:POINts 1000")
    scope.write(":DIGitize CHANnel1;:WAVeform:SOURce CHANnel1;:WAVeform:FORMat BYTE")
    byte = read_block(scope, "BYTE")
    scope.write(":WAVeform:FORMat WORD")
    word = read_block(scope, "WORD")
    assert {0x01, 0xFF} <= set(byte.tolist())
    assert {0x0100, 0xFF00} <= set(word.tolist())
    valid = (word >> 8 >= 0x02) & (word >> 8 <= 0xFE)
    np.testing.assert_array_equal(valid, (byte >= 0x02) & (byte <= 0xFE))
    assert np.all(word[valid] & 0x000F == 0)              # 12-bit ADC, left-justified


def test_quantise_marks_holes_and_signed_codes(bench, raw):
    assert quantise(np.array([np.nan, 0.0]), 1.0, 0.0, "WORD").tolist() == [0, 32768]
    bench["source"].shape = lambda t: np.full(t.size, 0.25)
    scope = raw(bench["ports"]["digitizer"])
    scope.send(":CHAN1:RANG 1;:WAV:UNS OFF;:WAV:FORM BYTE;:WAV:POIN 100;:DIG CHAN1")
    assert scope.query(":WAV:PRE?").split(",")[-1] == "+0"
    scope.send(":WAV:DATA?")
    reply = b""
    while len(reply) < 2 + 3 + 100 + 1:
        reply += scope.sock.recv(4096)
    assert reply[:5] == b"#3100" and reply[-1:] == b"\n"
    assert set(np.frombuffer(reply[5:-1], dtype=np.int8).tolist()) == {64}


def test_digitize_advances_fast_clock_to_the_end_of_the_record(bench, raw):
    clock = bench["clock"]
    bench["generator"].execute(b"FREQ 100;OUTP ON")
    clock.advance(0.0031)
    scope = raw(bench["ports"]["digitizer"])
    scope.send(":TIM:RANG 0.05;:TIM:REF CENT;:TIM:POS 0;:WAV:POIN 5000")
    assert scope.query(":DIG CHAN1;*OPC?") == "1"
    t0, n, dt = bench["source"].acquired[-1]
    # Trigger on the first sync edge after the 25 ms pre-trigger part has filled.
    assert t0 == pytest.approx(0.03 - 0.025)
    assert clock.now() == pytest.approx(0.03 + 0.025)
    assert float(scope.query(":WAV:PRE?").split(",")[5]) == pytest.approx(-0.025)


def test_data_before_any_record_is_an_empty_block_and_an_error(bench, raw):
    scope = raw(bench["ports"]["digitizer"])
    assert scope.query(":WAV:SOUR CHAN2;:WAV:DATA?") == "#10"
    assert scope.query(":SYST:ERR?").startswith("-230,")
    scope.send(":DIG CHAN7")
    assert scope.query(":SYST:ERR?").startswith("-224,")
    # :SINGle takes one record of the displayed channels (after *RST only CHANnel1).
    assert scope.query(":SINGle;:WAV:SOUR CHAN1;:WAV:FORM BYTE;:WAV:POIN?") == "+1000"
    assert scope.query(":WAV:SOUR CHAN2;:WAV:DATA?;:SYST:ERR?").startswith("#10;-230,")


# ------------------------------------------------------------------ server lifecycle

def test_stop_joins_threads_and_closes_sockets():
    before = set(threading.enumerate())
    server = LineServer(Thing().session, port=0, name="lifecycle").start()
    port = server.port
    clients = [RawClient(port) for _ in range(3)]
    assert [c.query("*IDN?") for c in clients] == ["Test,Thing,0,1"] * 3
    server.stop()
    assert set(threading.enumerate()) == before
    for c in clients:
        assert c.sock.recv(10) == b""                      # the server closed its side
        c.close()
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=1).close()


def test_busy_port_is_a_clear_error():
    with LineServer(Thing().session, port=0, name="first") as first:
        with pytest.raises(SimulatorError, match="cannot listen on .* another port"):
            LineServer(Thing().session, port=first.port, name="second").start()


def test_control_port_changes_what_is_in_the_cup(simulated_rig):
    from effmass.simulators.control import ControlClient

    f = np.array([1000.0, 5000.0])
    powder = simulated_rig.plant.true_mass(f)
    with ControlClient.from_address(simulated_rig.resources["control"]) as control:
        control.load_empty_cup()
        assert np.allclose(simulated_rig.plant.true_mass(f), 0.0)
        assert control.query("SAMPle:LOAD?") == "EMPTY"
        control.load_solid_mass(0.125)
        assert np.allclose(simulated_rig.plant.true_mass(f), 0.125)
        with pytest.raises(SimulatorError, match="MASS"):
            control.load_solid_mass(-1.0)
        control.load_preset_sample()
        assert np.allclose(simulated_rig.plant.true_mass(f), powder)


@pytest.mark.parametrize("buffer, lines, rest", [
    (b"A 1\nB 2\nC", [b"A 1", b"B 2"], b"C"),
    (b"D X,#14\n;,\"\nE\n", [b"D X,#14\n;,\"", b"E"], b""),       # a terminator in a block
    (b"D X,#15\n;,\n", [], b"D X,#15\n;,\n"),                   # the block not all there
    (b"D X,#2", [], b"D X,#2"), (b"D #", [], b"D #"),            # its header not all there
    (b"F #H1F;#0\n", [b"F #H1F;#0"], b""),                       # '#' that begins no block
])
def test_request_lines_end_at_the_terminator_outside_definite_length_blocks(buffer, lines, rest):
    from effmass.simulators.line_server import split_requests

    assert split_requests(buffer, b"\n") == (lines, rest)
