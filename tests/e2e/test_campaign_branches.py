"""A campaign with load and unload runs, analysed from its run files (``effmass analyze FOLDER``).

The run files are written through the storage writer with the campaign's load state, from
synthetic spectra of known poles: ``|f*| = 3.27 sigma^0.15`` kHz (sigma in kPa) on the load
branch and ``3.27 sigma^0.25`` on the unload branch. The characteristic fit must see the load runs only, and
the load/unload comparison must be reported in the summary table and in the JSON.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from effmass.app.cli import main
from effmass.app.spectra import spectrum_of
from effmass.app.storage import layout
from effmass.app.storage.builder import RunHeader, write_complete_run
from effmass.app.storage.reader import read_run
from effmass.app.storage.sample import LoadState, Sample
from effmass.common.stress_path import LoadBranch
from tests.analysis.campaign_cases import OMEGA_PRIME, campaign

# Low enough that |f*| stays in the band on both branches (12 kHz at 180 kPa for 0.25).
STRESSES_PA = np.geomspace(44.8e3, 180e3, 3)
UNLOAD_OMEGA_PRIME = 0.25
SAMPLE = Sample(material="tungsten", static_mass_kg=0.1, size_m=150e-6, shape="irregular")


def _write_runs(folder, branch, omega_prime, seed, first_index):
    paths = []
    for k, spectrum in enumerate(campaign(STRESSES_PA, branch=branch, omega_prime=omega_prime, seed=seed)):
        index = first_index + k
        path = folder / f"run_{index:02d}_{spectrum.stress_pa:.0f}Pa.h5"
        header = RunHeader(run_id=f"synthetic-{index}", frequencies_hz=spectrum.f_hz, plan={"source": "synthetic"},
                           settings={}, level_kind="", instruments={}, metadata={}, records=[])
        points = {layout.FREQUENCY.path: spectrum.f_hz, layout.M1.path: spectrum.mass.real,
                  layout.M2.path: spectrum.mass.imag, layout.M_STD.path: spectrum.mass_std}
        write_complete_run(path, header, SAMPLE, LoadState(stress_pa=spectrum.stress_pa, branch=branch), points)
        paths.append(str(path))
    return paths


@pytest.fixture
def campaign_folder(tmp_path):
    folder = tmp_path / "campaign"
    folder.mkdir()
    load = _write_runs(folder, LoadBranch.LOAD, OMEGA_PRIME, seed=0, first_index=1)
    unload = _write_runs(folder, LoadBranch.UNLOAD, UNLOAD_OMEGA_PRIME, seed=10, first_index=4)
    return folder, load, unload


def test_run_files_keep_the_branch(campaign_folder):
    _, load, unload = campaign_folder
    assert read_run(load[0]).sample["direction"] == "load"       # the documented run-file layout
    assert spectrum_of(read_run(unload[0])).branch is LoadBranch.UNLOAD


def test_unload_runs_stay_out_of_omega_prime_and_the_branches_are_compared(campaign_folder, tmp_path, capsys):
    folder, load, unload = campaign_folder
    out = tmp_path / "analysis.json"
    code = main(["analyze", str(folder), "--json", str(out)])
    table, _ = capsys.readouterr()
    assert code == 0
    doc = json.loads(out.read_text())
    assert [run["branch"] for run in doc["runs"]] == ["load"] * 3 + ["unload"] * 3
    scaling = doc["scaling"]
    assert sorted(scaling["runs_used"]) == sorted(load)
    assert abs(scaling["omega_prime"] - OMEGA_PRIME) < 3 * scaling["omega_prime_std"] + 0.005
    rev = scaling["reversibility"]
    assert abs(rev["load"]["omega_prime"] - OMEGA_PRIME) < 3 * rev["load"]["omega_prime_std"] + 0.005
    assert abs(rev["unload"]["omega_prime"] - UNLOAD_OMEGA_PRIME) < 3 * rev["unload"]["omega_prime_std"] + 0.005
    assert rev["difference"] == pytest.approx(UNLOAD_OMEGA_PRIME - OMEGA_PRIME, abs=0.02)
    assert rev["difference_sigmas"] > 3
    assert f"load/unload: Omega' {rev['load']['omega_prime']:.3f}" in table
    rows = [line for line in table.splitlines() if line.startswith(str(folder))]
    assert [row.split(" | ")[2].strip() for row in rows] == ["load"] * 3 + ["unload"] * 3
