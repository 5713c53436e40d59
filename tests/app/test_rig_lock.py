"""One controller per rig (issue 12, finding 3): the rig lock, without instruments."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from effmass.app.rig_lock import ENV_LOCK_DIR, RigBusy, RigLock, lock_path

RESOURCES = ["TCPIP0::127.0.0.1::5025::SOCKET", "socket://127.0.0.1:4001"]


@pytest.fixture(autouse=True)
def own_lock_dir(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV_LOCK_DIR, str(tmp_path / "locks"))


def test_a_second_holder_is_refused_and_the_holder_named():
    with RigLock(RESOURCES):
        with pytest.raises(RigBusy, match="held by this process") as refused:
            RigLock(RESOURCES[1:]).acquire()
        assert refused.value.holder["pid"] == os.getpid()
    with RigLock(RESOURCES) as again:  # released on exit
        assert again.held


def test_another_process_is_refused_with_its_pid(tmp_path):
    code = ("import sys; from effmass.app.rig_lock import RigLock; "
            f"RigLock({RESOURCES!r}).acquire(); print('held', flush=True); sys.stdin.read()")
    env = {**os.environ, ENV_LOCK_DIR: str(tmp_path / "locks")}
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(RigBusy, match=f"process {holder.pid} .*kill {holder.pid}"):
            RigLock(RESOURCES).acquire()
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
        holder.stdout.close()
    RigLock(RESOURCES).acquire().release()  # the kernel dropped the dead holder's lock


def test_a_stale_lock_file_of_a_dead_process_is_taken_over():
    path = lock_path(RESOURCES[0])
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"pid": 2 ** 22 + 1, "command": "effmass sweep", "since": 0}))
    with RigLock(RESOURCES):
        assert json.loads(path.read_text())["pid"] == os.getpid()


def test_a_partial_acquire_leaves_nothing_taken():
    with RigLock(RESOURCES[1:]):
        with pytest.raises(RigBusy):
            RigLock(RESOURCES).acquire()
    with RigLock(RESOURCES[:1]):
        pass
