"""A writer killed with SIGKILL loses at most the point in flight; a live reader follows."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from effmass.app.storage.reader import LiveRun, read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.superblock import write_flags_set
from tests.storage.synthetic_run import mass_at, plan, write_run

ROOT = Path(__file__).resolve().parents[2]
N_POINTS = 40


@pytest.fixture
def writer_process():
    """Start ``python -m tests.storage.synthetic_run ...``; always reaped at the end."""
    started = []

    def start(*args):
        proc = subprocess.Popen([sys.executable, "-m", "tests.storage.synthetic_run", *map(str, args)],
                                cwd=ROOT, stdout=subprocess.PIPE, text=True)
        started.append(proc)
        assert proc.stdout.readline().strip() == "started"
        return proc

    yield start
    for proc in started:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
        proc.stdout.close()


def _kill_after_point(writer_process, path, index):
    """Run a 40-point writer and SIGKILL it once it reports point ``index`` stored."""
    proc = writer_process(path, N_POINTS, 0.02)
    for line in proc.stdout:
        if line.strip() == f"point {index}":
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
            return
    raise AssertionError(f"writer ended before point {index}")


def test_sigkill_mid_sweep_keeps_flushed_points_then_resumes(tmp_path, writer_process):
    path = tmp_path / "run_03_120kPa.h5"
    _kill_after_point(writer_process, path, 9)
    assert write_flags_set(path)
    run = read_run(path)
    # Point 9 was reported after its flush; the next may or may not have been flushed.
    assert 10 <= run.completed_points < N_POINTS
    assert run.status == "running"
    np.testing.assert_allclose(run.mass, [mass_at(f) for f in run.f_hz])
    assert np.all(np.isfinite(run.mass))

    writer = RunFileWriter.resume(path, plan(N_POINTS).frequencies())
    assert writer.resume_index == run.completed_points
    write_run(writer, N_POINTS, start=writer.resume_index)
    done = read_run(path)
    assert done.status == "completed" and done.completed_points == N_POINTS
    assert done.run["resume_count"] == 1
    np.testing.assert_allclose(done.f_hz, plan(N_POINTS).frequencies())
    np.testing.assert_allclose(done.mass, [mass_at(f) for f in done.f_hz])


def test_resume_in_a_new_process_after_a_kill(tmp_path, writer_process):
    path = tmp_path / "run.h5"
    _kill_after_point(writer_process, path, 3)
    second = writer_process(path, N_POINTS, 0.0, "resume")
    assert second.wait(timeout=30) == 0
    assert read_run(path).completed_points == N_POINTS


def test_live_reader_sees_points_while_they_are_written(tmp_path, writer_process):
    path = tmp_path / "live.h5"
    proc = writer_process(path, N_POINTS, 0.03)
    seen = []
    with LiveRun(path) as live:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            n = live.refresh()
            seen.append(n)
            data = live.read()
            assert data.completed_points == n
            np.testing.assert_allclose(data.mass, [mass_at(f) for f in data.f_hz])
            if data.status == "completed":
                break
            time.sleep(0.05)
    assert proc.wait(timeout=10) == 0
    assert seen[-1] == N_POINTS
    assert any(0 < n < N_POINTS for n in seen), seen
    assert seen == sorted(seen)
