"""The leak guard's own check: it names a thread still running and a socket still open."""

import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from tests.leaks import leaks_since, snapshot


def test_a_running_thread_is_named_until_it_ends():
    before = snapshot()
    release = threading.Event()
    worker = threading.Thread(target=release.wait, name="left-running", daemon=True)
    worker.start()
    try:
        leaked = leaks_since(before)
        assert len(leaked) == 1 and leaked[0].startswith("thread 'left-running' (daemon, target Event.wait) at ")
    finally:
        release.set()
        worker.join(timeout=10)
    assert leaks_since(before) == []


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="sockets are found through Linux' /proc")
def test_an_open_socket_is_named_with_its_address_until_it_is_closed():
    before = snapshot()
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        leaked = leaks_since(before)
        assert len(leaked) == 1
        assert leaked[0].startswith(f"socket fd {server.fileno()} socket:[")
        assert leaked[0].endswith(f"tcp 127.0.0.1:{port} -> 0.0.0.0:0 LISTEN")
    assert leaks_since(before) == []


def test_a_thread_or_socket_that_was_there_before_is_not_a_leak():
    release = threading.Event()
    worker = threading.Thread(target=release.wait, name="long-lived", daemon=True)
    worker.start()
    try:
        with socket.socket():
            before = snapshot()
            assert leaks_since(before) == []
    finally:
        release.set()
        worker.join(timeout=10)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="children are found through Linux' /proc")
def test_a_child_process_is_named_until_it_is_waited_for():
    before = snapshot()
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        leaked = leaks_since(before)
        assert len(leaked) == 1 and leaked[0].startswith(f"child process {child.pid} ")
    finally:
        child.communicate(timeout=30)
    assert leaks_since(before) == []


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="children are found through Linux' /proc")
def test_a_child_that_exited_but_was_never_waited_for_is_named_so():
    before = snapshot()
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    try:
        os.waitid(os.P_PID, child.pid, os.WEXITED | os.WNOWAIT)     # ended, left unreaped
        assert leaks_since(before) == [f"child process {child.pid} (exited, never waited for)"]
    finally:
        child.wait(timeout=30)
    assert leaks_since(before) == []
