"""The shared flock: one holder at a time, in this process or another, and no two holders
when a holder removes its lock file as it lets go."""

import os
import subprocess
import sys

import pytest

from effmass.common import file_lock
from effmass.common.file_lock import release, try_lock


def test_one_holder_at_a_time_and_free_again_after_release(tmp_path):
    path = tmp_path / "x.lock"
    fd = try_lock(path)
    assert fd is not None and try_lock(path) is None   # a second descriptor, same process
    release(fd)
    again = try_lock(path)
    assert again is not None
    release(again, remove=path)
    assert not path.exists()


def test_a_dead_holders_lock_is_free(tmp_path):
    path = tmp_path / "x.lock"
    code = ("import sys; from effmass.common.file_lock import try_lock; "
            "fd = try_lock(sys.argv[1]); print('held' if fd is not None else 'busy', flush=True); "
            "sys.stdin.read()")
    holder = subprocess.Popen([sys.executable, "-c", code, str(path)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert try_lock(path) is None
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
        holder.stdout.close()
    fd = try_lock(path)
    assert fd is not None
    release(fd)


def test_a_file_removed_by_its_holder_meanwhile_is_not_a_lock(tmp_path, monkeypatch):
    """The holder removes the file and lets go between this process's open and its flock:
    the lock taken is on the file now at the path, so a third process is refused."""
    path = tmp_path / "x.lock"
    holder = try_lock(path)
    real_flock, calls = file_lock.fcntl.flock, []

    def holder_lets_go_first(fd, operation):
        if not calls:
            release(holder, remove=path)
        calls.append(fd)
        return real_flock(fd, operation)

    monkeypatch.setattr(file_lock.fcntl, "flock", holder_lets_go_first)
    fd = try_lock(path)
    monkeypatch.undo()
    assert len(calls) == 2   # the first lock was on the removed file: opened again
    assert os.path.samestat(os.fstat(fd), os.stat(path)) and try_lock(path) is None
    release(fd, remove=path)


def test_a_folder_that_cannot_hold_the_file_is_an_os_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        try_lock(tmp_path / "missing" / "x.lock")
