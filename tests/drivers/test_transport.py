"""Transports over real localhost sockets: wrong resources, silent and vanishing peers."""

import socket
import time

import pytest

from effmass.drivers.errors import ConnectionFailed, InstrumentTimeout
from effmass.drivers.press import Press
from effmass.drivers.transport import SerialTransport, VisaTransport
from effmass.drivers.waveform_generator import WaveformGenerator
from tests.drivers import peers
from tests.drivers.peers import free_port, serving


@pytest.fixture
def silent_listener():
    """A TCP server that accepts connections and never answers: (port, accepted sockets)."""
    with peers.silent_listener() as listener:
        yield listener


# A refused connection is reported as such, not waited out: the instrument timeout is far longer
# than this test's, so waiting for it would end the run as a hang instead of raising.
@pytest.mark.timeout(20)
def test_nothing_listening_gives_connection_failed_without_waiting_for_the_timeout():
    resource = f"TCPIP0::127.0.0.1::{free_port()}::SOCKET"
    with pytest.raises(ConnectionFailed) as err:
        WaveformGenerator.open(resource, timeout_s=60.0)
    message = str(err.value)
    assert message.startswith(f"could not open {resource} for the waveform generator: ")
    assert "Check the address/port in the rig config and that the instrument is on." in message


@pytest.mark.parametrize("resource", ["garbage", "TCPIP0::127.0.0.1::notaport::SOCKET"])
def test_invalid_resource_string(resource):
    with pytest.raises(ConnectionFailed, match=f"could not open {resource} for the"):
        WaveformGenerator.open(resource, timeout_s=0.5)


def test_silent_instrument_times_out_within_the_timeout(silent_listener):
    port, _ = silent_listener
    with pytest.raises(InstrumentTimeout, match="did not answer '\\*IDN\\?' within 0.3 s"):
        WaveformGenerator.open(f"TCPIP0::127.0.0.1::{port}::SOCKET", timeout_s=0.3)


def test_press_nothing_listening():
    url = f"socket://127.0.0.1:{free_port()}"
    with pytest.raises(ConnectionFailed, match=f"could not open {url} for the press"):
        Press.open(url, timeout_s=0.5)


def test_press_silent_times_out(silent_listener):
    port, _ = silent_listener
    with pytest.raises(InstrumentTimeout, match="press .* did not answer 'p'"):
        Press.open(f"socket://127.0.0.1:{port}", timeout_s=0.2)


def answer_once_then_hang_up(conn):
    conn.recv(16)
    conn.sendall(b"SC\r\n")


def test_peer_that_vanishes_after_answering_is_a_lost_connection():
    with serving(answer_once_then_hang_up) as port:
        link = SerialTransport.open(f"socket://127.0.0.1:{port}", instrument="press",
                                    timeout_s=0.5)
        try:
            assert link.query("p") == "SC"
            with pytest.raises(ConnectionFailed, match="lost the connection to the press"):
                for _ in range(5):   # the first writes after a hang-up may still be accepted
                    link.query("x")
        finally:
            link.close()


def test_visa_timeout_setter_round_trips(silent_listener):
    port, _ = silent_listener
    link = VisaTransport.open(f"TCPIP0::127.0.0.1::{port}::SOCKET", instrument="digitizer",
                              timeout_s=1.5)
    try:
        assert link.timeout_s == 1.5
        link.timeout_s = 0.25
        assert link.timeout_s == 0.25
    finally:
        link.close()


def test_visa_socket_sends_small_writes_immediately(silent_listener):
    port, _ = silent_listener
    link = VisaTransport.open(f"TCPIP0::127.0.0.1::{port}::SOCKET", instrument="digitizer",
                              timeout_s=0.5)
    try:
        resource = link._resource
        sock = resource.visalib.sessions[resource.session].interface
        assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)
    finally:
        link.close()


def echo_lines_first_one_late(conn, late=True):
    buffer = b""
    while data := conn.recv(4096):
        buffer += data
        while b"\n" in buffer:
            line, buffer = buffer.split(b"\n", 1)
            if late:
                time.sleep(0.3)
                late = False
            conn.sendall(b"reply to " + line + b"\n")


def test_late_reply_after_a_timeout_does_not_answer_the_next_query():
    with serving(echo_lines_first_one_late) as port:
        link = VisaTransport.open(f"TCPIP0::127.0.0.1::{port}::SOCKET", instrument="digitizer",
                                  timeout_s=0.15)
        try:
            with pytest.raises(InstrumentTimeout):
                link.query("FIRST?")
            time.sleep(0.3)                     # the late reply arrives meanwhile
            link.timeout_s = 1.0
            assert link.query("SECOND?") == "reply to SECOND?"
        finally:
            link.close()


def first_connection_silent_then_closed(conn):
    """The first connection swallows one query and closes; later ones answer."""
    first = not getattr(first_connection_silent_then_closed, "used", False)
    first_connection_silent_then_closed.used = True
    if first:
        conn.recv(4096)
        time.sleep(0.3)
        return  # closes the connection after the client's timeout
    echo_lines_first_one_late(conn, late=False)


def test_a_timeout_then_a_closed_peer_reconnects_instead_of_draining_forever():
    # Issue 12 finding 2: pyvisa-py's clear() spun forever on a connection the peer closed.
    with serving(first_connection_silent_then_closed) as port:
        link = VisaTransport.open(f"TCPIP0::127.0.0.1::{port}::SOCKET", instrument="generator",
                                  timeout_s=0.15)
        try:
            with pytest.raises(InstrumentTimeout):
                link.query("FIRST?")
            time.sleep(0.4)                     # the peer has closed the first connection
            assert link.stale
            assert link.query("SECOND?") == "reply to SECOND?"
            assert not link.stale
        finally:
            link.close()


def test_a_peer_that_closes_is_reported_as_a_lost_connection_not_a_timeout():
    with serving(lambda conn: conn.recv(4096)) as port:
        link = VisaTransport.open(f"TCPIP0::127.0.0.1::{port}::SOCKET", instrument="digitizer",
                                  timeout_s=0.3)
        try:
            with pytest.raises(ConnectionFailed, match="closed the connection"):
                link.query("*OPC?")
        finally:
            link.close()
