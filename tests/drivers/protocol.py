"""Recorded-exchange harness: replay (command, reply) pairs through the real transports.

``expected_protocol(Driver, [(command, reply), ...])`` yields a driver whose transport
talks to a fake pyvisa resource (or a fake pyserial port) instead of a socket. The fake
fails the test on any command that is not the next expected one, on a write where a
query was expected (and vice versa), and -- when the block exits normally -- on any
exchange left over. Replies:

- ``None``: the command is a write (no reply); a command recorded as ``bytes`` is a write
  followed by a binary block (``write_binary_values``: the message and the IEEE 488.2 block
  pyvisa's own ``to_ieee_block`` makes of the values, less the termination);
- a ``str``: the reply line (without termination);
- ``bytes``: a raw binary block, for ``query_binary_values`` (parsed by pyvisa's own
  ``from_ieee_block``, as the real resource would);
- ``SILENT``: the instrument does not answer (pyvisa raises a timeout; pyserial returns
  what arrived, i.e. nothing);
- an exception instance: raised by the fake resource (e.g. ``ConnectionResetError``).

The error mapping of the transports is exercised for real: only the socket is fake.
"""

from __future__ import annotations

from collections import deque
from contextlib import contextmanager

import pyvisa.constants
import pyvisa.errors
import pyvisa.util

from effmass.drivers.transport import SerialTransport, VisaTransport

SILENT = object()
FAKE_RESOURCE = "TCPIP0::192.0.2.1::5025::SOCKET"
FAKE_PORT = "socket://192.0.2.1:5027"


class _Script:
    def __init__(self, exchanges):
        self.pending = deque(exchanges)
        self.closed = False

    def next(self, command: str, wants_reply: bool):
        if not self.pending:
            raise AssertionError(f"unexpected command {command!r}: the protocol is finished")
        expected, reply = self.pending.popleft()
        if expected != command:
            raise AssertionError(f"expected command {expected!r}, got {command!r}")
        if wants_reply and reply is None:
            raise AssertionError(f"{command!r} was sent as a query but is recorded as a write")
        if not wants_reply and reply is not None:
            raise AssertionError(f"{command!r} was sent as a write but is recorded with "
                                 f"reply {reply!r}")
        if isinstance(reply, BaseException):
            raise reply
        return reply

    def assert_done(self) -> None:
        if self.pending:
            raise AssertionError(f"exchanges never sent: {list(self.pending)!r}")

    def close(self) -> None:
        self.closed = True


class FakeVisaResource(_Script):
    """Stands in for a pyvisa MessageBasedResource (timeout in ms, as pyvisa)."""

    def __init__(self, exchanges, timeout_ms: int = 2000):
        super().__init__(exchanges)
        self.timeout = timeout_ms
        self.query_timeouts_ms: list[float] = []
        self.clears = 0

    def clear(self) -> None:
        """viClear: discard pending input (counted, for tests)."""
        self.clears += 1

    def write(self, command: str) -> None:
        self.next(command, wants_reply=False)

    def write_binary_values(self, message: str, values, datatype: str,
                            is_big_endian: bool) -> None:
        self.next(message.encode("ascii")
                  + pyvisa.util.to_ieee_block(values, datatype, is_big_endian), wants_reply=False)

    def _reply(self, command: str):
        self.query_timeouts_ms.append(self.timeout)
        reply = self.next(command, wants_reply=True)
        if reply is SILENT:
            raise pyvisa.errors.VisaIOError(pyvisa.constants.StatusCode.error_timeout)
        return reply

    def query(self, command: str) -> str:
        reply = self._reply(command)
        if not isinstance(reply, str):
            raise AssertionError(f"{command!r} is recorded with a binary reply")
        return reply

    def query_binary_values(self, command: str, datatype: str, is_big_endian: bool,
                            container):
        block = self._reply(command)
        if not isinstance(block, bytes):
            raise AssertionError(f"{command!r} is recorded with a text reply")
        return pyvisa.util.from_ieee_block(block, datatype, is_big_endian, container)


class FakeSerialPort(_Script):
    """Stands in for a pyserial port: CR-terminated commands, CR LF replies."""

    def __init__(self, exchanges, timeout_s: float = 1.0):
        super().__init__(exchanges)
        self.timeout = timeout_s
        self._incoming = b""

    def reset_input_buffer(self) -> None:
        self._incoming = b""

    def write(self, data: bytes) -> int:
        if not data.endswith(b"\r"):
            raise AssertionError(f"{data!r} does not end with CR")
        reply = self.next(data[:-1].decode("ascii"), wants_reply=True)
        self._incoming = b"" if reply is SILENT else reply.encode("ascii") + b"\r\n"
        return len(data)

    def read_until(self, expected: bytes = b"\n") -> bytes:
        data, self._incoming = self._incoming, b""
        return data


@contextmanager
def expected_protocol(driver_cls, exchanges, *, connect: bool = False, **options):
    """Yield ``driver_cls`` wired to a fake link replaying ``exchanges``.

    Parameters
    ----------
    driver_cls : type
        A driver class (its ``NAME`` decides the link: the press uses serial).
    exchanges : list of (command, reply)
        See the module docstring.
    connect : bool
        Go through ``driver_cls.connect`` (identity check, initial configuration)
        instead of the bare constructor.
    **options
        Passed to the driver constructor.
    """
    if driver_cls.NAME == "press":
        fake = FakeSerialPort(exchanges)
        transport = SerialTransport(fake, instrument=driver_cls.NAME, resource_name=FAKE_PORT)
    else:
        fake = FakeVisaResource(exchanges)
        transport = VisaTransport(fake, instrument=driver_cls.NAME,
                                  resource_name=FAKE_RESOURCE)
    if connect:
        driver = driver_cls.connect(transport, **options)
    else:
        driver = driver_cls(transport, **options)
    driver.fake = fake
    yield driver
    fake.assert_done()
