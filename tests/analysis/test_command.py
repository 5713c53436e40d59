"""Campaign analysis: input gathering and analyze() on synthetic campaigns with known truth."""

import dataclasses

import numpy as np
import pytest

from effmass.analysis.command import analyze, load_inputs
from effmass.analysis.errors import AnalysisError, FitError, InputFormatError
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.synthetic import XI_S
from effmass.analysis.textio import read_spectrum_text, write_spectrum_text
from effmass.common.stress_path import LoadBranch

from .campaign_cases import OMEGA_PRIME, campaign

STRESSES = np.geomspace(44.8e3, 6.39e6, 5)


def test_load_inputs_expands_folders_sorted_and_dispatches(tmp_path):
    runs = campaign(STRESSES[:3])
    folder = tmp_path / "campaign"
    folder.mkdir()
    write_spectrum_text(runs[0], folder / "b.csv")
    write_spectrum_text(runs[1], folder / "a.txt")
    (folder / "c.h5").write_bytes(b"")  # content is the reader's business
    (folder / "notes.md").write_text("ignored", encoding="utf-8")
    single = tmp_path / "single.csv"
    write_spectrum_text(runs[2], single)
    asked = []

    def reader(path):
        asked.append(str(path))
        return dataclasses.replace(read_spectrum_text(single), source="run-0007")

    spectra = load_inputs([folder, str(single)], reader_for_h5=reader, overrides={"metadata": {"cup": "A"}})
    assert [s.source for s in spectra] == [str(folder / "a.txt"), str(folder / "b.csv"), str(folder / "c.h5"),
                                           str(single)]
    assert asked == [str(folder / "c.h5")]
    assert spectra[2].metadata["reader_source"] == "run-0007"
    assert spectra[0].stress_pa == runs[1].stress_pa
    assert spectra[0].metadata["cup"] == "A" and spectra[0].branch is LoadBranch.LOAD


def test_load_inputs_overrides_static_mass(tmp_path):
    path = tmp_path / "x.csv"
    write_spectrum_text(campaign(STRESSES[:1])[0], path)
    (s,) = load_inputs([path], overrides={"static_mass_kg": 0.25, "stress_pa": 1e5})
    assert s.static_mass_kg == 0.25 and s.stress_pa == 1e5


def _touch(path):
    path.write_bytes(b"")
    return path


def _folder(path):
    path.mkdir()
    return path


@pytest.mark.parametrize(
    ("make", "word"),
    [
        (lambda d: d / "missing.csv", "no such file"),
        (lambda d: _touch(d / "x.dat"), "unknown extension"),
        (lambda d: _touch(d / "r.h5"), "storage reader"),
        (lambda d: _folder(d / "empty"), "holds no run files"),
    ],
)
def test_load_inputs_errors(tmp_path, make, word):
    with pytest.raises(InputFormatError, match=word):
        load_inputs([make(tmp_path)])


def test_load_inputs_rejects_unknown_override(tmp_path):
    with pytest.raises(AnalysisError, match="unknown override"):
        load_inputs([tmp_path], overrides={"mass": 1.0})


def test_campaign_recovers_exponent_damping_and_delta():
    result = analyze(campaign(STRESSES), press_alpha=1.15, press_alpha_std=0.01, method="reference",
                     fit_options={"draws": 8})
    assert len(result.runs) == 5 and not result.failed
    sc = result.scaling
    ch = sc.characteristic
    assert abs(ch.omega_prime - OMEGA_PRIME) < 4 * ch.omega_prime_std + 1e-3
    assert ch.prefactor_khz == pytest.approx(3.27, rel=0.01)
    assert sc.exponents.delta == pytest.approx(1.15 * ch.omega_prime - 0.075, abs=1e-12)
    for run in result.runs:
        assert run.parabola.xi_s == pytest.approx(XI_S, rel=0.05)
        assert run.quality_factor == pytest.approx(1.0 / (XI_S * run.fit.f_star_hz), rel=0.05)
    # The second mode at 1.5 |f*| leaves the 15 kHz band at the top stresses.
    in_band = [r.second_mode_index is not None for r in result.runs]
    assert in_band[0] and not in_band[-1]
    assert abs(sc.second_mode.omega_prime - OMEGA_PRIME) < 0.01
    assert sc.collapse.ratio < 0.5


def test_second_mode_keeps_its_identity_when_a_stronger_one_leaves_the_band():
    # A mode at 2.2 |f*| with twice the residue of the one at 1.5 |f*| is in the band at the
    # low stresses only: the second mode is the next one up, in every run.
    result = analyze(campaign(STRESSES, upper=((2.2, 3.0),)))
    ratios = [abs(r.fit.poles[r.second_mode_index]) / r.fit.abs_omega_star
              for r in result.runs if r.second_mode_index is not None]
    assert len(ratios) >= 2 and np.allclose(ratios, 1.5, rtol=0.02)
    second = result.scaling.second_mode
    assert abs(second.omega_prime - OMEGA_PRIME) < 3 * second.omega_prime_std + 1e-3


def test_reference_method_campaign_and_reversibility():
    load = campaign(STRESSES[:3], branch=LoadBranch.LOAD)
    unload = campaign(STRESSES[:3][::-1], branch=LoadBranch.UNLOAD, omega_prime=0.25, seed=10)
    result = analyze(load + unload, method="reference", fit_options={"draws": 5})
    sc = result.scaling
    assert sc.runs_used == tuple(s.source for s in load)
    rev = sc.reversibility
    assert rev.load.omega_prime == pytest.approx(0.15, abs=0.01)
    assert rev.unload.omega_prime == pytest.approx(0.25, abs=0.01)
    assert rev.difference_sigmas > 3
    assert all("reference" in r.fit.method for r in result.runs)


def test_failed_run_is_listed_and_single_stress_gives_no_scaling():
    good = campaign(STRESSES[:1])
    f = good[0].f_hz
    rng = np.random.default_rng(1)
    flat = Spectrum(f, 0.07 + 1e-3 * rng.standard_normal(f.size), mass_std=1e-3, static_mass_kg=0.07,
                    stress_pa=2e5, source="flat.csv")
    result = analyze(good + [flat], method="reference", fit_options={"draws": 5})
    assert [src for src, _ in result.failed] == ["flat.csv"]
    assert result.scaling is None
    assert any("distinct stress" in note for note in result.notes)
    with pytest.raises(FitError):
        analyze([flat], method="reference")


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [({"press_alpha": 1.15}, "together"),
     ({"press_alpha": -1.0, "press_alpha_std": 0.1}, "alpha = -1.0 must be a positive")],
)
def test_analyze_rejects_bad_alpha(kwargs, word):
    with pytest.raises(AnalysisError, match=word):
        analyze(campaign(STRESSES[:1]), **kwargs)


def test_analyze_rejects_non_spectra():
    with pytest.raises(AnalysisError, match="no spectra"):
        analyze([])
    with pytest.raises(AnalysisError, match="Spectrum objects"):
        analyze(["run.csv"])


def test_default_method_runs_without_stress_are_analysed_but_not_scaled():
    runs = [dataclasses.replace(s, stress_pa=None) for s in campaign(STRESSES[:2])]
    result = analyze(runs)
    assert len(result.runs) == 2 and result.scaling is None
    assert result.method == "default"
    assert result.runs[0].fit.f_star_hz == pytest.approx(3270.0 * 44.8**0.15, rel=1e-3)
