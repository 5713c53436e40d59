"""Localhost peers that misbehave on purpose, for the transport tests and ``bench.latency_bench``."""

import contextlib
import socket
import threading


def free_port() -> int:
    """A localhost port nothing listens on (bound once, then released)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def serving(handle):
    """Run ``handle(conn)`` on one accepted connection in a thread; yield the port."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()

    def accept_one():
        conn = server.accept()[0]
        with conn:
            handle(conn)

    thread = threading.Thread(target=accept_one, daemon=True)
    thread.start()
    try:
        yield server.getsockname()[1]
    finally:
        thread.join(timeout=5)
        server.close()


@contextlib.contextmanager
def silent_listener():
    """A TCP server that accepts connections and never answers; yields (port, accepted sockets)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    accepted = []
    stop = threading.Event()

    def accept():
        server.settimeout(0.05)
        while not stop.is_set():
            try:
                accepted.append(server.accept()[0])
            except TimeoutError:
                continue

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        yield server.getsockname()[1], accepted
    finally:
        stop.set()
        thread.join()
        for conn in accepted:
            conn.close()
        server.close()
