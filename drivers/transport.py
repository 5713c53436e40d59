"""Message links to instruments: pyvisa (pyvisa-py) resources and pyserial ports.

A transport sends one command string and reads one reply line; it turns every
library-level failure into a typed :mod:`drivers.errors` exception that names the
instrument, the resource and the command. Drivers never touch pyvisa or pyserial
directly, which is also what lets the tests replay recorded exchanges through a fake
resource with the same methods (``tests/drivers/protocol.py``).
"""

from __future__ import annotations

import select
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pyvisa
import pyvisa.constants
import pyvisa.errors
import pyvisa.rname
import serial

from effmass.drivers.errors import ConnectionFailed, InstrumentError, InstrumentTimeout, MalformedReply
from effmass.drivers.reply_guard import ReplyGuard, ReplyOverdue

_resource_manager: pyvisa.ResourceManager | None = None


def _visa() -> pyvisa.ResourceManager:
    # One manager for the process: each ResourceManager opens its own library session.
    # pyvisa shares managers per library, so anyone's rm.close() closes ours too: reopen then.
    global _resource_manager
    if _resource_manager is not None:
        try:
            _ = _resource_manager.session
        except pyvisa.errors.InvalidSession:
            _resource_manager = None
    if _resource_manager is None:
        _resource_manager = pyvisa.ResourceManager("@py")
    return _resource_manager


def _send_immediately(resource) -> None:
    """Switch Nagle's algorithm off on a pyvisa-py SOCKET resource.

    Short SCPI writes followed by a query otherwise wait for the peer's delayed ACK.
    pyvisa-py 0.8 refuses VI_ATTR_TCPIP_NODELAY for SOCKET resources, so the option
    is set on the session's socket; resources without one are left alone.
    """
    sock = _socket_of(resource)
    if sock is not None:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


def _socket_of(resource) -> socket.socket | None:
    sessions = getattr(getattr(resource, "visalib", None), "sessions", {})
    sock = getattr(sessions.get(getattr(resource, "session", None)), "interface", None)
    return sock if isinstance(sock, socket.socket) else None


def _peer_closed(resource) -> bool:
    """Has the instrument closed the connection (end of stream or reset)?

    pyvisa-py reports a closed peer as a timeout after the full timeout; this tells an
    instrument that is gone from one that is slow.
    """
    sock = _socket_of(resource)
    if sock is None:
        return False
    try:
        return sock.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT) == b""
    except BlockingIOError:
        return False
    except OSError:
        return True


def _buffered(resource) -> bool:
    """Has pyvisa-py already received bytes of a reply it has not handed out?"""
    sessions = getattr(getattr(resource, "visalib", None), "sessions", {})
    return bool(getattr(sessions.get(getattr(resource, "session", None)), "_pending_buffer", b""))


class _Link:
    """What both transports share: naming the instrument in errors."""

    def __init__(self, *, instrument: str, resource_name: str):
        self.instrument = instrument
        self.resource_name = resource_name
        # Until the first reply arrives a refused connection is an opening failure
        # (pyvisa-py connects lazily: a refused port only shows at the first write).
        self._answered = False

    def _connection_failed(self, reason: object, command: str = "") -> ConnectionFailed:
        if not self._answered:
            return ConnectionFailed(
                self.instrument,
                f"could not open {self.resource_name} for the {self.instrument}: {reason}. "
                "Check the address/port in the rig config and that the instrument is on.")
        return ConnectionFailed(
            self.instrument,
            f"lost the connection to the {self.instrument} at {self.resource_name} "
            f"during {command!r}: {reason}. Check the cable or network and that the "
            "instrument is on.")

    def _unreachable(self, command: str, reason: object) -> ConnectionFailed:
        return ConnectionFailed(
            self.instrument,
            f"the {self.instrument} at {self.resource_name} is unreachable (reconnecting for "
            f"{command!r} failed: {reason}). Check that it is switched on and on the network.")

    def _timed_out(self, command: str, timeout_s: float) -> InstrumentTimeout:
        return InstrumentTimeout(
            self.instrument,
            f"the {self.instrument} at {self.resource_name} did not answer {command!r} "
            f"within {timeout_s:g} s. Check that it is on, in remote mode and not busy, "
            "and that the timeout in the rig config is long enough.",
            command=command)

    def _malformed(self, command: str, reply: object, why: str) -> MalformedReply:
        return MalformedReply(
            self.instrument,
            f"the {self.instrument} at {self.resource_name} answered {command!r} with "
            f"{reply!r}, which {why}. Check that the resource points to the right "
            "instrument and that nothing else is talking to it.",
            reply=str(reply))


class VisaTransport(_Link):
    """A pyvisa message-based resource (e.g. ``TCPIP0::host::5025::SOCKET``).

    Parameters
    ----------
    resource : pyvisa.resources.MessageBasedResource or a look-alike
        An open resource with ``write``, ``query``, ``query_binary_values``,
        ``timeout`` (ms) and ``close``.
    instrument : str
        Operator-facing instrument name used in error messages.
    resource_name : str
        The resource string, for error messages.
    """

    def __init__(self, resource, *, instrument: str, resource_name: str):
        super().__init__(instrument=instrument, resource_name=resource_name)
        self._resource = resource
        # True while an exchange is in flight and after one failed (timed out, interrupted,
        # peer gone): a late reply may still arrive on that connection, so the next exchange
        # opens a new one instead of draining the old (pyvisa-py's clear() never ends on a
        # connection the peer has closed). A late reply then cannot answer another query.
        self._stale = False
        self._reopen_with: dict | None = None
        #: Acts when a reply is overdue (see :mod:`drivers.reply_guard`); None: no guard.
        self.guard: ReplyGuard | None = None
        self._expected_s = 0.0

    @classmethod
    def open(cls, resource_name: str, *, instrument: str, timeout_s: float,
             termination: str = "\n") -> VisaTransport:
        """Open ``resource_name`` through pyvisa-py with the given termination and timeout.

        Raises
        ------
        ConnectionFailed
            The resource string is invalid or the instrument cannot be reached.
        """
        timeout_ms = max(1, round(timeout_s * 1000))
        link = cls(None, instrument=instrument, resource_name=resource_name)
        try:
            parsed = pyvisa.rname.parse_resource_name(resource_name)
        except pyvisa.rname.InvalidResourceName as exc:
            raise link._connection_failed(exc) from exc
        # pyvisa-py leaks its socket when the port is not a number: refuse it here.
        if isinstance(parsed, pyvisa.rname.TCPIPSocket) and not str(parsed.port).isdigit():
            raise link._connection_failed(f"port {parsed.port!r} is not a number")
        link._reopen_with = {"read_termination": termination, "write_termination": termination}
        link._resource = link._connect(timeout_ms)
        return link

    def _connect(self, timeout_ms: int):
        try:
            resource = _visa().open_resource(self.resource_name, timeout=timeout_ms,
                                             open_timeout=timeout_ms, **self._reopen_with)
        # pyvisa-py raises a bare Exception for unparsable ports, so nothing narrower works.
        except Exception as exc:
            raise self._connection_failed(exc) from exc
        _send_immediately(resource)
        return resource

    def _reconnect(self, command: str) -> None:
        """Close the stale connection and open a new one (bounded by the open timeout)."""
        timeout_ms = self._resource.timeout
        try:
            self._resource.close()
        except Exception:  # a broken session may fail to close: the new one matters
            pass
        self._resource = None
        try:
            self._resource = self._connect(timeout_ms)
        except InstrumentError as exc:
            raise self._unreachable(command, exc.__cause__ or exc) from exc
        # The stale link is gone; a failure on the new one is judged afresh.
        self._stale = False

    @property
    def timeout_s(self) -> float:
        return self._resource.timeout / 1000.0

    @timeout_s.setter
    def timeout_s(self, seconds: float) -> None:
        self._resource.timeout = max(1, round(seconds * 1000))

    @contextmanager
    def _mapped(self, command: str) -> Iterator[None]:
        try:
            yield
        except pyvisa.errors.VisaIOError as exc:
            if exc.error_code == pyvisa.constants.StatusCode.error_timeout:
                if _peer_closed(self._resource):
                    raise self._connection_failed("the instrument closed the connection",
                                                  command) from exc
                raise self._timed_out(command, self.timeout_s) from exc
            raise self._connection_failed(exc, command) from exc
        except OSError as exc:
            raise self._connection_failed(exc, command) from exc
        except UnicodeDecodeError as exc:
            raise self._malformed(command, exc.object, "is not ASCII text") from exc

    @contextmanager
    def expecting(self, seconds: float) -> Iterator[None]:
        """The exchanges inside the block are expected to take ``seconds`` (a record to
        fill, a block to transfer): the guard's due time is that plus its margin."""
        before, self._expected_s = self._expected_s, float(seconds)
        try:
            yield
        finally:
            self._expected_s = before

    @property
    def stale(self) -> bool:
        """The last exchange did not complete: the next one opens a new connection."""
        return self._stale

    def _exchange(self, command: str, call):
        guard = self.guard
        if guard is None:
            return self._exchange_now(command, call)
        t0 = time.monotonic()
        with guard.armed(self._expected_s):
            result = self._exchange_now(command, call)
        if guard.acted:
            took = time.monotonic() - t0
            raise ReplyOverdue(
                self.instrument,
                f"the {self.instrument} at {self.resource_name} answered {command!r} after "
                f"{took:.2f} s, more than {guard.margin_s:g} s after it was due: the shaker "
                "drive was switched off meanwhile, so that record is not used",
                command=command, late_s=took - self._expected_s - guard.margin_s)
        return result

    def _exchange_now(self, command: str, call):
        if self._resource is None:
            raise self._connection_failed("the link was closed", command)
        reconnected = False
        if self._stale:
            if self._reopen_with is not None:
                self._reconnect(command)
                reconnected = True
            else:  # a resource handed in (a recorded exchange) cannot be reopened: clear it
                with self._mapped(command):
                    self._resource.clear()
                self._stale = False
        self._stale = True
        try:
            with self._mapped(command):
                result = call()
        except ConnectionFailed as exc:
            if reconnected:  # a new connection that fails at once: nobody is there
                raise self._unreachable(command, exc.__cause__ or exc) from exc
            raise
        self._stale = False
        return result

    def write(self, command: str) -> None:
        self._exchange(command, lambda: self._resource.write(command))

    def write_binary(self, command: str, values: np.ndarray, datatype: str,
                     big_endian: bool) -> None:
        """Send ``command`` followed by ``values`` as an IEEE 488.2 definite-length block
        (``#<N><length><bytes>``, pyvisa's ``write_binary_values``) and the termination."""
        self._exchange(command, lambda: self._resource.write_binary_values(
            command, values, datatype=datatype, is_big_endian=big_endian))

    def _ask(self, command: str, query, read):
        """``query()`` on a resource without a socket (a recorded exchange); on a socket the
        write, a wait for the reply's first byte that sees a closed connection at once
        (pyvisa-py's read spins on one until its timeout), then ``read()``."""
        sock = _socket_of(self._resource)
        if sock is None:
            return query()
        self._resource.write(command)
        if not _buffered(self._resource):
            deadline = time.monotonic() + self.timeout_s
            while not select.select([sock], [], [], max(0.0, deadline - time.monotonic()))[0]:
                if time.monotonic() >= deadline:
                    raise self._timed_out(command, self.timeout_s)
            if _peer_closed(self._resource):
                raise self._connection_failed("the instrument closed the connection", command)
        return read()

    def query(self, command: str) -> str:
        reply = self._exchange(command, lambda: self._ask(
            command, lambda: self._resource.query(command), lambda: self._resource.read()))
        self._answered = True
        return reply.strip()

    def query_binary(self, command: str, datatype: str, big_endian: bool) -> np.ndarray:
        """Send ``command`` and read an IEEE 488.2 definite-length block of integers."""
        options = {"datatype": datatype, "is_big_endian": big_endian, "container": np.array}

        def read():
            try:
                return self._ask(
                    command, lambda: self._resource.query_binary_values(command, **options),
                    lambda: self._resource.read_binary_values(**options))
            except (ValueError, pyvisa.errors.InvalidBinaryFormat) as exc:
                raise self._malformed(command, exc, "is not a definite-length block") from exc
        values = self._exchange(command, read)
        self._answered = True
        return values

    def close(self) -> None:
        if self._resource is not None:
            resource, self._resource = self._resource, None
            resource.close()


class SerialTransport(_Link):
    """A pyserial port or URL (``socket://host:port``, ``/dev/ttyUSB0``, ``COM3``).

    Parameters
    ----------
    port : serial.SerialBase or a look-alike
        An open port with ``write``, ``read_until``, ``reset_input_buffer``,
        ``timeout`` (s) and ``close``.
    instrument, resource_name : str
        For error messages.
    write_termination, read_termination : str
        Appended to commands / expected at the end of every reply.
    """

    def __init__(self, port, *, instrument: str, resource_name: str,
                 write_termination: str = "\r", read_termination: str = "\r\n"):
        super().__init__(instrument=instrument, resource_name=resource_name)
        self._port = port
        self._write_end = write_termination.encode("ascii")
        self._read_end = read_termination.encode("ascii")

    @classmethod
    def open(cls, url: str, *, instrument: str, timeout_s: float,
             baudrate: int = 115200) -> SerialTransport:
        """Open ``url`` with ``serial.serial_for_url`` at 8N1.

        Raises
        ------
        ConnectionFailed
            The port does not exist, is busy, or the TCP endpoint refuses.
        """
        link = cls(None, instrument=instrument, resource_name=url)
        try:
            link._port = serial.serial_for_url(
                url, baudrate=baudrate, bytesize=serial.EIGHTBITS,
                parity=serial.PARITY_NONE, stopbits=serial.STOPBITS_ONE, timeout=timeout_s)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise link._connection_failed(exc) from exc
        return link

    @property
    def timeout_s(self) -> float:
        return self._port.timeout

    @timeout_s.setter
    def timeout_s(self, seconds: float) -> None:
        self._port.timeout = seconds

    def write(self, command: str) -> None:
        try:
            self._port.write(command.encode("ascii") + self._write_end)
        except (serial.SerialException, OSError) as exc:
            raise self._connection_failed(exc, command) from exc

    def query(self, command: str) -> str:
        try:
            # A reply left over from an earlier timed-out command must not be taken
            # for the answer to this one.
            self._port.reset_input_buffer()
            self._port.write(command.encode("ascii") + self._write_end)
            raw = self._port.read_until(self._read_end)
        except (serial.SerialException, OSError) as exc:
            raise self._connection_failed(exc, command) from exc
        if not raw.endswith(self._read_end):
            raise self._timed_out(command, self.timeout_s)
        try:
            reply = raw[:-len(self._read_end)].decode("ascii")
        except UnicodeDecodeError as exc:
            raise self._malformed(command, raw, "is not ASCII text") from exc
        self._answered = True
        return reply.strip()

    def close(self) -> None:
        if self._port is not None:
            # pyserial's socket:// close() skips socket.close() when shutdown() fails on
            # a connection the peer already dropped, which would leak the socket.
            sock = getattr(self._port, "_socket", None)
            self._port.close()
            if sock is not None:
                sock.close()
            self._port = None
