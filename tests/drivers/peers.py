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
    """Run ``handle(conn)`` on each accepted connection in a thread; yield the port.

    More than one connection: a link reconnects after a timeout.
    """
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    threads = []

    def serve(conn):
        with conn:
            try:
                handle(conn)
            except OSError:
                pass  # the client went away first

    def accept_all():
        while True:
            try:
                conn = server.accept()[0]
            except OSError:
                return  # the listener was shut down
            thread = threading.Thread(target=serve, args=(conn,), daemon=True)
            threads.append(thread)
            thread.start()

    acceptor = threading.Thread(target=accept_all, daemon=True)
    acceptor.start()
    try:
        yield server.getsockname()[1]
    finally:
        server.shutdown(socket.SHUT_RDWR)
        server.close()
        acceptor.join(timeout=5)
        for thread in threads:
            thread.join(timeout=5)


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
