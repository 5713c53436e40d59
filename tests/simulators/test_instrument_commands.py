"""Commands of the emulators as the programmer's guides spell them (33500B, InfiniiVision
3000T/4000X), sent by a plain socket client in long and short forms and any case, with the
replies byte for byte; and what the instruments refuse (a list longer than 128 points, more
segments than the model holds), refused the same way."""

from __future__ import annotations

import socket

import pytest

from effmass.simulators.clock import SimClock
from effmass.simulators.digitizer_emulator import DigitizerEmulator
from effmass.simulators.generator_emulator import GeneratorEmulator
from effmass.simulators.line_server import LineServer
from tests.simulators.test_emulators import SignalSource


class Client:
    """A client written from the guides: one program message per line, reads a reply line."""

    def __init__(self, port: int):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        self.data = b""

    def write(self, message: str) -> None:
        self.sock.sendall(message.encode("ascii") + b"\n")

    def ask(self, message: str) -> bytes:
        self.write(message)
        while b"\n" not in self.data:
            chunk = self.sock.recv(65536)
            assert chunk, "the instrument closed the connection"
            self.data += chunk
        line, _, self.data = self.data.partition(b"\n")
        return line

    def ask_block(self, message: str) -> bytes:
        """A query answered by an IEEE 488.2 definite-length block (and the terminator)."""
        self.write(message)
        while len(self.data) < 2 or len(self.data) < 2 + int(self.data[1:2]):
            self.data += self.sock.recv(65536)
        digits = int(self.data[1:2])
        total = 2 + digits + int(self.data[2:2 + digits]) + 1
        while len(self.data) < total:
            self.data += self.sock.recv(65536)
        block, self.data = self.data[:total], self.data[total:]
        return block

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def rig():
    """Generator and scope over one SignalSource (fast clock), the generator's sync wired
    to the scope's EXTernal trigger, each on its own port."""
    clock = SimClock(fast=True)
    source = SignalSource()
    generator = GeneratorEmulator(source, clock)
    scope = DigitizerEmulator(source, clock, trigger=generator.next_sync_edge)
    servers = [LineServer(d.session, port=0, name=n).start()
               for d, n in ((generator, "generator"), (scope, "scope"))]
    clients = {"generator": Client(servers[0].port), "scope": Client(servers[1].port)}
    yield {"source": source, "clock": clock, **clients}
    for client in clients.values():
        client.close()
    for server in servers:
        server.stop()


def test_waveform_setup_queries_in_long_short_and_lower_case(rig):
    scope = rig["scope"]
    scope.write(":waveform:points:mode raw;:WAVeform:UNSigned 0;:wav:byteorder LSBFirst")
    assert scope.ask(":WAVeform:POINts:MODE?;:wav:uns?;:WAVEFORM:BYTEORDER?") == b"RAW;0;LSBF"
    assert scope.ask(":WAVeform:VIEW?") == b"MAIN"
    assert scope.ask(":SYSTem:ERRor? STRing") == b'+0,"No error"'


def test_error_query_number_and_string_forms(rig):
    scope = rig["scope"]
    scope.write(":TIMebase:BOGus 1")
    scope.write(":CHANnel5:SCALe 1")
    assert scope.ask(":SYST:ERR? NUMB") == b"-113"
    assert scope.ask(":syst:err? str") == (
        b'-114,"Header suffix out of range; :CHANnel5:SCALe: suffix 5 is not in 1..4"')
    assert scope.ask(":SYSTem:ERRor?") == b'+0,"No error"'


def test_operation_register_shows_run_until_a_digitize_completes(rig):
    scope = rig["scope"]
    assert scope.ask(":OPERegister:CONDition?") == b"+8"
    scope.write(":TIMebase:RANGe 1e-3;:TRIGger:SOURce LINE")
    assert scope.ask(":DIGitize CHANnel1;*OPC?") == b"1"
    assert scope.ask(":OPER:COND?") == b"+0"
    scope.write(":RUN")
    assert scope.ask(":oper:cond?") == b"+8"


def test_segmented_acquisition_and_one_transfer_of_all_segments(rig):
    scope = rig["scope"]
    scope.write(":ACQuire:MODE SEGMented;:ACQuire:SEGMented:COUNt 3")
    scope.write(":TIMebase:RANGe 1e-3;:WAVeform:POINts 100;:TRIGger:SOURce LINE")
    assert scope.ask(":ACQ:MODE?;:ACQ:SEGM:COUN?") == b"SEGM;+3"
    assert scope.ask(":DIGitize CHANnel1;*OPC?") == b"1"
    assert scope.ask(":WAVeform:SEGMented:COUNt?") == b"+3"
    # Auto-triggered segments follow each other after the 1 us re-arm time.
    assert scope.ask(":ACQuire:SEGMented:INDex 2;:WAVeform:SEGMented:TTAG?") == \
        b"+1.0010000000E-03"
    scope.write(":WAVeform:FORMat BYTE;:WAVeform:SOURce CHANnel1")
    assert scope.ask_block(":WAVeform:DATA?")[:5] == b"#3100"     # the indexed segment
    assert scope.ask(":WAVeform:SEGMented:ALL ON;ALL?") == b"1"
    assert scope.ask_block(":WAV:DATA?")[:5] == b"#3300"           # all three in one block
    assert scope.ask(":WAVeform:PREamble?").split(b",")[2] == b"+100"   # points per segment


def test_segment_count_above_the_model_is_clipped_with_an_error(rig):
    scope = rig["scope"]
    scope.write(":ACQuire:SEGMented:COUNt 1001")
    assert scope.ask(":SYSTem:ERRor?") == \
        b'-222,"Data out of range; segment count clipped to upper limit 1000"'
    assert scope.ask(":ACQuire:SEGMented:COUNt?") == b"+1000"


def test_a_list_longer_than_128_points_is_refused(rig):
    generator = rig["generator"]
    generator.write("SOURce1:LIST:FREQuency " + ",".join(str(100 + i) for i in range(129)))
    assert generator.ask("SYSTem:ERRor?") == \
        b'-223,"Too much data; LIST:FREQuency holds at most 128 points, got 129"'
    assert generator.ask("LIST:FREQ:POIN?") == b"+1"
    generator.write("list:freq " + ",".join(str(100 + i) for i in range(128)))
    assert generator.ask("SOUR:LIST:FREQ:POIN?;:SYST:ERR?") == b'+128;+0,"No error"'


def test_the_generator_steps_a_list_on_its_own_clock_and_triggers_one_segment_each(rig):
    generator, scope, source = rig["generator"], rig["scope"], rig["source"]
    generator.write("OUTPut ON;FREQuency:MODE LIST;LIST:FREQuency 1000,2000,3000")
    generator.write("LIST:DWELl 0.01;TRIGger:SOURce IMMediate;TRIGger:DELay 0.005")
    assert generator.ask("FREQ:MODE?;LIST:DWEL?;TRIG:SOUR?;TRIG:DEL?") == \
        b"LIST;+1.00000000000000E-02;IMM;+5.00000000000000E-03"
    scope.write(":ACQ:MODE SEGM;:ACQ:SEGM:COUN 3;:TIM:REF LEFT;:TIM:POS 0.002;:TIM:RANG 0.005")
    scope.write(":TRIGger:EDGE:SOURce EXTernal")
    t_init = rig["clock"].now()
    assert generator.ask("INITiate;*OPC?") == b"1"
    assert scope.ask(":DIGitize CHANnel1;*OPC?") == b"1"
    steps = [(c[0], at) for c, at in zip(source.drive_changes, source.changes_at)][-3:]
    assert [f for f, _ in steps] == [1000.0, 2000.0, 3000.0]
    starts = [at for _, at in steps]
    assert starts[0] == pytest.approx(t_init + 0.005)
    assert starts[1] - starts[0] == pytest.approx(0.01) and starts[2] - starts[1] == pytest.approx(0.01)
    # One segment per list step, starting 2 ms (the trigger delay of the timebase) after it.
    assert [t0 for t0, _, _ in source.acquired[-3:]] == pytest.approx([t + 0.002 for t in starts])
    assert scope.ask(":ACQ:SEGM:IND 3;:WAV:SEGM:TTAG?") == b"+2.0000000000E-02"


def test_a_command_during_a_list_run_ends_it_and_output_off_stops_the_drive(rig):
    generator, source = rig["generator"], rig["source"]
    generator.write("OUTP ON;FREQ:MODE LIST;LIST:FREQ 1000,2000,3000;LIST:DWEL 1;INIT")
    assert generator.ask("*OPC?") == b"1"
    scheduled = len(source.drive_changes)
    generator.write("OUTPut OFF")
    assert generator.ask("OUTP?") == b"0"
    assert len(source.drive_changes) < scheduled + 1     # the later steps were withdrawn
    assert source.drive_changes[-1][3] is False
    assert max(at for at in source.changes_at if at is not None) == source.changes_at[-1]


def test_a_list_run_on_a_bus_trigger_is_refused(rig):
    generator = rig["generator"]
    generator.write("FREQ:MODE LIST;TRIG:SOUR BUS;INIT")
    assert generator.ask("SYST:ERR?") == \
        b'-221,"Settings conflict; INITiate with TRIGger:SOURce BUS: only IMMediate list runs are emulated"'
