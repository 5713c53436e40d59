"""JSON report contract and the Table-shaped summary."""

import dataclasses
import json

import numpy as np
import pytest

from effmass.analysis.command import analyze
from effmass.analysis.report import summary_table, to_json
from effmass.analysis.spectrum import Spectrum

from .campaign_cases import campaign

STRESSES = np.geomspace(44.8e3, 6.39e6, 4)


@pytest.fixture(scope="module")
def result():
    runs = campaign(STRESSES)
    runs[0] = dataclasses.replace(runs[0], metadata={**runs[0].metadata, "odd": float("nan"), "arr": np.arange(2)})
    f = runs[0].f_hz
    flat = Spectrum(f, np.full(f.size, 0.07 + 0j), mass_std=1e-3, static_mass_kg=0.07, stress_pa=1e5,
                    source="flat.csv")
    return analyze(runs + [flat], press_alpha=1.15, press_alpha_std=0.01, method="reference",
                   fit_options={"draws": 6})


def test_json_contract(result):
    report = to_json(result)
    text = json.dumps(report, allow_nan=False)
    assert json.loads(text) == report
    assert report["format"] == "effmass-analysis" and report["version"] == 2
    assert len(report["runs"]) == 4
    for run, fit in zip(report["runs"], result.runs):
        assert set(run) >= {"source", "stress_pa", "static_mass_kg", "omega_star", "poles"}
        assert run["source"] == fit.spectrum.source
        star = run["omega_star"]
        assert set(star) == {"re", "im", "re_std", "im_std"}
        assert star["im"] < 0
        assert star["re"] == fit.fit.omega_star.real
        for pole in run["poles"]:
            assert set(pole) >= {"re", "im", "re_std", "im_std", "residue_re", "residue_im",
                                 "residue_re_std", "residue_im_std"}
        assert run["f_star_hz"] == pytest.approx(np.hypot(star["re"], star["im"]) / (2 * np.pi))
    sc = report["scaling"]
    assert set(sc) >= {"omega_prime", "omega_prime_std", "r2", "delta", "delta_std", "omega", "alpha"}
    assert sc["omega_prime"] == result.scaling.characteristic.omega_prime
    assert report["failed"][0]["source"] == "flat.csv"


def test_non_finite_values_become_null(result):
    meta = to_json(result)["runs"][0]["metadata"]
    assert meta["odd"] is None
    assert meta["arr"] == [0, 1]


def test_scaling_is_null_with_one_stress():
    report = to_json(analyze(campaign(STRESSES[:1]), method="reference", fit_options={"draws": 5}))
    assert report["scaling"] is None
    assert len(report["runs"]) == 1


def test_summary_table_has_the_paper_columns_and_per_run_lines(result):
    text = summary_table(result)
    lines = text.splitlines()
    for word in ("Material", "Size", "Shape", "Damping", "Omega'", "alpha", "delta"):
        assert word in lines[0]
    assert lines[2].startswith("tungsten powder")
    assert "Theory linear spring" in text and "Theory Hertz" in text
    assert "1.150 +- 0.010" in lines[2]
    for run in result.runs:
        row = next(line for line in lines if line.startswith(run.spectrum.source))
        assert f"{run.spectrum.stress_pa / 1e3:.4g}" in row
        assert f"{run.fit.f_star_hz:.1f}" in row
        assert f"{run.quality_factor:.2f}" in row
    assert any(line.startswith("flat.csv") and "failed" in line for line in lines)
