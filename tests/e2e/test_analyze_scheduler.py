"""``effmass analyze --scheduler``: the runs fitted as Dask tasks give the serial JSON exactly."""

from __future__ import annotations

import dataclasses
import json
import socket

import numpy as np
import pytest

from effmass.analysis.spectrum import Spectrum
from effmass.analysis.textio import write_spectrum_text
from effmass.app.cli import EXIT_OPERATOR_ERROR, main
from tests.analysis.campaign_cases import GRID_HZ, campaign

distributed = pytest.importorskip("dask.distributed")


@pytest.fixture(scope="module", autouse=True)
def process_wide_helpers():
    """Start the process-wide helpers before the leak guard's snapshot: distributed's offload
    thread (``distributed.utils.offload``) and multiprocessing's resource tracker (a process
    the worker processes' start method needs). Both live as long as the interpreter, owned by
    no client or cluster; everything a test starts must still end with it."""
    from multiprocessing import resource_tracker

    from distributed.utils import _offload_executor

    _offload_executor.submit(int).result(timeout=10)
    resource_tracker.ensure_running()


def _analyze(capsys, *argv):
    code = main(["analyze", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def campaign_folder(tmp_path):
    """Three runs of a synthetic campaign and one of pure noise (a fit that fails)."""
    folder = tmp_path / "camp"
    folder.mkdir()
    for k, spectrum in enumerate(campaign([44.8e3, 400e3, 3.2e6])):
        write_spectrum_text(spectrum, folder / f"run{k}.csv")
    rng = np.random.default_rng(0)
    noise = 1e-3 * (rng.standard_normal(GRID_HZ.size) + 1j * rng.standard_normal(GRID_HZ.size))
    flat = Spectrum(GRID_HZ, 0.1 + noise, stress_pa=1e6, static_mass_kg=0.1, source="noise.csv")
    write_spectrum_text(dataclasses.replace(flat, mass_std=np.full(GRID_HZ.size, 1e-3)), folder / "run9.csv")
    return folder


def test_runs_fitted_on_a_dask_cluster_give_the_serial_json(campaign_folder, tmp_path, capsys):
    code, serial_out, _ = _analyze(capsys, campaign_folder, "--json", tmp_path / "serial.json")
    assert code == 0
    serial = json.loads((tmp_path / "serial.json").read_text())
    assert len(serial["runs"]) == 3 and len(serial["failed"]) == 1
    # A cluster in this process (threads, real TCP on 127.0.0.1), reached by its address.
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0",
                                  protocol="tcp", host="127.0.0.1") as cluster:
        code, out, _ = _analyze(capsys, campaign_folder, "--json", tmp_path / "dask.json",
                                "--scheduler", cluster.scheduler_address)
    assert code == 0
    assert json.loads((tmp_path / "dask.json").read_text()) == serial
    assert out.replace("dask.json", "serial.json") == serial_out


def test_a_local_cluster_is_started_and_closed_for_the_command(campaign_folder, tmp_path, capsys):
    _analyze(capsys, campaign_folder, "--json", tmp_path / "serial.json")
    code, _, _ = _analyze(capsys, campaign_folder, "--json", tmp_path / "local.json", "--scheduler", "local")
    assert code == 0
    assert (tmp_path / "local.json").read_text() == (tmp_path / "serial.json").read_text()


def test_no_scheduler_at_the_address_is_an_operator_error(campaign_folder, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code, _, err = _analyze(capsys, campaign_folder, "--scheduler", f"tcp://127.0.0.1:{port}")
    assert code == EXIT_OPERATOR_ERROR
    assert err.startswith("effmass analyze: error: no Dask scheduler answers at tcp://127.0.0.1:")
    assert "Traceback" not in err
