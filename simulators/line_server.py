"""Threaded TCP server for terminated request lines, shared by the instrument emulators.

`LineServer` accepts TCP connections on localhost (port 0 picks a free port) and hands each
terminated request line to a session callable; one thread per connection, so an emulator
that waits (a real-time `:DIGitize`) blocks only its own client. `stop()` shuts every socket
down and joins every thread. What a line means is the session's business (the SCPI layer in
`simulators.scpi_parser`, the Mark-10 protocol in `simulators.press_emulator`).
"""

from __future__ import annotations

import logging
import select
import socket
import struct
import threading
from collections.abc import Callable

from effmass.simulators.errors import SimulatorError
from effmass.simulators.faults import FaultPlan

log = logging.getLogger(__name__)

Session = Callable[[bytes], bytes | None]
_QUICKACK = getattr(socket, "TCP_QUICKACK", None)   # Linux only


def block_length(data: bytes, mark: int) -> int | None:
    """Bytes from ``data[mark]`` (a ``#``) to the end of the IEEE 488.2 definite-length block
    it begins (``#<N><length><payload>``); 1 when it begins none (``#H1F``, the indefinite
    ``#0``: text); None when the block is not all there yet."""
    if mark + 1 >= len(data):
        return None
    digits = data[mark + 1] - 0x30
    if not 1 <= digits <= 9:
        return 1
    head = mark + 2 + digits
    if head > len(data):
        return None
    length = data[mark + 2:head]
    if not length.isdigit():
        return 1
    total = head - mark + int(length)
    return total if mark + total <= len(data) else None


def split_requests(buffer: bytes, terminator: bytes) -> tuple[list[bytes], bytes]:
    """The complete request lines in ``buffer`` and what is left (a line still arriving).

    A terminator inside a definite-length block (binary data: an arbitrary waveform's
    points) does not end its line: the payload is skipped by its length (`block_length`)."""
    lines: list[bytes] = []
    start = pos = 0
    while True:
        end = buffer.find(terminator, pos)
        mark = buffer.find(b"#", pos, end if end >= 0 else len(buffer))
        if mark >= 0:
            skip = block_length(buffer, mark)
            if skip is None:
                return lines, buffer[start:]
            pos = mark + skip
        elif end >= 0:
            lines.append(buffer[start:end])
            start = pos = end + len(terminator)
        else:
            return lines, buffer[start:]


def _more_coming(conn: socket.socket, later_lines: list[bytes], partial: bytes) -> bool:
    """Has the client sent anything after the request just answered (before reading it)?"""
    if any(line.strip() for line in later_lines) or partial.strip():
        return True
    readable, _, _ = select.select([conn], [], [], 0.0)
    return bool(readable)


class LineServer:
    """A threaded TCP server for terminated request lines.

    Parameters
    ----------
    session_factory : callable
        Called once per connection; returns the callable that maps a request line
        (terminator and surrounding white space removed) to the reply bytes or None.
        A session with an ``interrupted()`` method is asked, when the client sent more
        before the reply went out, whether to drop that reply (SCPI "Query INTERRUPTED").
    host : str
        Interface to bind (localhost by default).
    port : int
        TCP port; 0 picks a free one (see `port` after `start`).
    terminator : bytes
        End of a request line (``b"\\n"`` for SCPI, ``b"\\r"`` for the Mark-10 stand).
    name : str
        Used in thread names and messages.
    faults : FaultPlan, optional
        Injected faults (`simulators.faults`): asked at each accept, request and reply.
    """

    max_line = 1 << 16

    def __init__(self, session_factory: Callable[[], Session], host: str = "127.0.0.1",
                 port: int = 0, terminator: bytes = b"\n", name: str = "line server",
                 faults: FaultPlan | None = None) -> None:
        self._factory = session_factory
        self.faults = faults
        self._requested = (host, int(port))
        self.terminator = terminator
        self.name = name
        self._listener: socket.socket | None = None
        self._threads: list[threading.Thread] = []
        self._connections: set[socket.socket] = set()
        self._guard = threading.Lock()
        self._stopping = threading.Event()

    @property
    def host(self) -> str:
        return self._requested[0]

    @property
    def port(self) -> int:
        """The bound port (after `start`)."""
        if self._listener is None:
            raise SimulatorError(f"{self.name} is not running: call start() first")
        return self._listener.getsockname()[1]

    def start(self) -> LineServer:
        """Bind, listen and start accepting; return self."""
        if self._listener is not None:
            return self
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            listener.bind(self._requested)
        except OSError as exc:
            listener.close()
            raise SimulatorError(
                f"{self.name} cannot listen on {self._requested[0]}:{self._requested[1]}: "
                f"{exc.strerror or exc}. Choose another port or 0 for a free one.") from exc
        listener.listen(8)
        self._listener = listener
        self._stopping.clear()
        self._spawn(self._accept_loop, f"{self.name} accept")
        return self

    def stop(self) -> None:
        """Close the listener and every connection, and join all threads."""
        if self._listener is None:
            return
        self._stopping.set()
        with self._guard:
            sockets = [self._listener, *self._connections]
        for sock in sockets:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass  # already disconnected by the peer
        for thread in list(self._threads):
            thread.join(timeout=10.0)
        self._listener.close()
        self._listener = None
        self._threads.clear()

    def __enter__(self) -> LineServer:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def _spawn(self, target: Callable[..., None], name: str, *args: object) -> None:
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        with self._guard:
            self._threads = [t for t in self._threads if t.is_alive()]
            self._threads.append(thread)
        thread.start()

    def _accept_loop(self) -> None:
        while not self._stopping.is_set():
            try:
                conn, peer = self._listener.accept()
            except OSError:
                break  # listener shut down by stop()
            if self.faults is not None and not self.faults.on_accept():
                # Refused: reset at once (SO_LINGER 0), as a port with no listener would.
                conn.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                conn.close()
                continue
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._guard:
                if self._stopping.is_set():
                    conn.close()
                    break
                self._connections.add(conn)
            self._spawn(self._serve, f"{self.name} {peer[0]}:{peer[1]}", conn)

    def _answer(self, session: Session, line: bytes) -> bytes | None:
        try:
            return session(line)
        except Exception:  # an emulator bug: log it, keep serving the client (no reply)
            log.exception("%s failed on %r", self.name, line)
            return None

    def _serve(self, conn: socket.socket) -> None:
        session = self._factory()
        buffer = b""
        try:
            while not self._stopping.is_set():
                chunk = conn.recv(65536)
                if not chunk:
                    break
                if _QUICKACK is not None:
                    # A client that writes a command and then a query (write; write-read)
                    # holds the query back (Nagle) until this side ACKs the command; the
                    # delayed ACK would cost ~40 ms per exchange. QUICKACK does not stick.
                    conn.setsockopt(socket.IPPROTO_TCP, _QUICKACK, 1)
                buffer += chunk
                lines, buffer = split_requests(buffer, self.terminator)
                if len(buffer) > self.max_line:
                    log.warning("%s: dropping a %d-byte unterminated request",
                                self.name, len(buffer))
                    buffer = b""
                interrupted = getattr(session, "interrupted", None)
                faults = self.faults
                for index, line in enumerate(lines):
                    fault = faults.on_request(line.strip()) if faults is not None else None
                    if faults is not None and faults.drops(fault):
                        return  # the finally closes the connection, unanswered
                    reply = self._answer(session, line.strip())
                    if faults is not None:
                        reply = None if faults.stalled() else faults.on_reply(fault, reply)
                    if not reply:
                        continue
                    if interrupted is not None and _more_coming(conn, lines[index + 1:], buffer) \
                            and interrupted():
                        continue
                    conn.sendall(reply)
        except OSError:
            pass  # peer went away or stop() shut the socket: nothing to answer
        finally:
            with self._guard:
                self._connections.discard(conn)
            conn.close()
