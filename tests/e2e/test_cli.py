"""The ``effmass`` command line end to end against the simulated rig (real drivers, sockets)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from effmass.app.cli import EXIT_OPERATOR_ERROR
from effmass.app.storage.reader import read_run
from effmass.app.storage.truth import read_truth
from effmass.simulators.plant.packing.sample import PackingSample
from tests.e2e.cli import effmass

COARSE = ["--step-hz", "200"]


def test_operator_workflow_calibrations_campaign_and_analysis(simulated_rig, simulated_rig_config,
                                                              tmp_path, capsys):
    rig, cal, camp = simulated_rig_config, tmp_path / "cal", tmp_path / "camp"
    assert effmass(capsys, "calibrate-cup", "--rig", rig, "--out", cal / "cup.json", *COARSE)[0] == 0
    code, out, _ = effmass(capsys, "calibrate-press", "--rig", rig, "--out", cal / "press.json",
                           "--max-force-n", 3500)
    assert code == 0 and "alpha = 1.15" in out
    code, out, _ = effmass(capsys, "check-mass", "--rig", rig, "--cup-mass", cal / "cup.json",
                           "--mass-kg", 0.1, "--out", cal / "known.h5", *COARSE)
    assert code == 0 and "passed" in out
    assert effmass(capsys, "campaign", "new", camp, "--material", "tungsten",
                   "--static-mass-kg", 0.1019, "--cup-mass", cal / "cup.json",
                   "--press", cal / "press.json", *COARSE)[0] == 0
    for turns in (0.3, 1.2):
        code, out, _ = effmass(capsys, "campaign", "turn", camp, "--rig", rig, "--turns", turns)
        assert code == 0 and "completed" in out
        # The simulated operator turned the simulated cap to what was entered.
        assert simulated_rig.plant.cap_turns == pytest.approx(turns)
    code, out, _ = effmass(capsys, "campaign", "status", camp)
    assert out.count("completed") == 2 and "load" in out

    code, out, _ = effmass(capsys, "analyze", camp, "--json", tmp_path / "a.json",
                           "--press", cal / "press.json")
    assert code == 0 and "Omega'" in out
    doc = json.loads((tmp_path / "a.json").read_text())
    assert set(doc) >= {"runs", "scaling"}
    assert len(doc["runs"]) == 2
    for run in doc["runs"]:
        assert run["source"].startswith(str(camp))
        assert run["stress_pa"] > 0 and run["static_mass_kg"] == pytest.approx(0.1019)
        assert set(run["omega_star"]) >= {"re", "im", "re_std", "im_std"}
        assert run["omega_star"]["im"] < 0
        truth = simulated_rig.plant.sample.omega_star(run["stress_pa"])
        assert abs(run["omega_star"]["re"] - truth.real) < 0.01 * abs(truth)
        assert all({"residue_re", "residue_im"} <= set(p) for p in run["poles"])
    assert set(doc["scaling"]) >= {"omega_prime", "omega_prime_std", "r2"}


def test_sweep_runfile_has_units_and_resume_refuses_a_completed_run(simulated_rig_config, cup,
                                                                     tmp_path, capsys):
    rig = simulated_rig_config
    run = tmp_path / "run.h5"
    code, out, _ = effmass(capsys, "sweep", "--rig", rig, "--cup-mass", cup, "--out", run,
                           "--stress-pa", 1e5, "--static-mass-kg", 0.1, *COARSE)
    assert code == 0
    with h5py.File(run, "r") as f:
        data = f["entry/mass"]
        assert data["f"].shape == (75,) and data["f"].attrs["units"] == "Hz"
        assert data["M1"].attrs["units"] == "kg" and np.all(np.isfinite(data["M2"][:]))
    code, _, err = effmass(capsys, "sweep", "--rig", rig, "--cup-mass", cup, "--out", run,
                           "--resume")
    assert code == EXIT_OPERATOR_ERROR and "complete already" in err


@pytest.mark.parametrize("argv, words", [
    (["sweep", "--rig", "{rig}", "--cup-mass", "{cup}", "--out", "{tmp}/r.h5", "--start-hz", "0"],
     "start_hz"),
    (["sweep", "--rig", "{rig}", "--cup-mass", "{cup}", "--out", "{tmp}/r.h5",
      "--stop-hz", "50000"], "Hz"),
    (["sweep", "--rig", "{rig}", "--cup-mass", "{cup}", "--out", "{tmp}/r.h5",
      "--step-hz", "-10"], "step"),
    (["sweep", "--rig", "{rig}", "--cup-mass", "{tmp}/missing.json", "--out", "{tmp}/r.h5"],
     "missing.json"),
    (["sweep", "--rig", "{tmp}/none.toml", "--cup-mass", "{cup}", "--out", "{tmp}/r.h5"],
     "none.toml"),
    (["analyze", "{tmp}/nothing.csv"], "nothing.csv"),
])
def test_operator_mistakes_give_a_clear_message_and_exit_2(simulated_rig_config, cup, tmp_path,
                                                           capsys, argv, words):
    argv = [a.format(rig=simulated_rig_config, cup=cup, tmp=tmp_path) for a in argv]
    code, _, err = effmass(capsys, *argv)
    assert code == EXIT_OPERATOR_ERROR
    assert err.startswith(f"effmass {argv[0]}: error: ") and words in err
    assert "Traceback" not in err
    assert not (tmp_path / "r.h5").exists()


def test_unreachable_instrument_is_named_and_nothing_is_written(simulated_rig, simulated_rig_config,
                                                               cup, tmp_path, capsys):
    simulated_rig.servers["digitizer"].stop()
    code, _, err = effmass(capsys, "sweep", "--rig", simulated_rig_config, "--cup-mass", cup,
                           "--out", tmp_path / "r.h5")
    assert code == EXIT_OPERATOR_ERROR and "digitizer" in err and "Traceback" not in err
    assert not (tmp_path / "r.h5").exists()
    assert not simulated_rig.generator.output_on


def test_text_spectrum_analysis_writes_the_json_contract(tmp_path, capsys):
    from effmass.analysis.model import oscillator_pole, pole_expansion

    f = np.arange(100.0, 15000.0, 10.0)
    pole, residue = oscillator_pole(0.08, 5800.0, 8.0)
    mass = pole_expansion(2 * np.pi * f, [pole], [residue]) + 0.02
    rng = np.random.default_rng(0)
    mass = mass + 1e-4 * (rng.normal(size=f.size) + 1j * rng.normal(size=f.size))
    lines = ["# stress_pa: 44800", "# static_mass_kg: 0.1", "f_hz,M1_kg,M2_kg"]
    lines += [f"{a},{float(m.real)!r},{float(m.imag)!r}" for a, m in zip(f, mass)]
    (tmp_path / "s.csv").write_text("\n".join(lines) + "\n")
    code, _, _ = effmass(capsys, "analyze", tmp_path / "s.csv", "--json", tmp_path / "o.json")
    assert code == 0
    run = json.loads((tmp_path / "o.json").read_text())["runs"][0]
    assert run["stress_pa"] == 44800 and run["static_mass_kg"] == 0.1
    star = complex(run["omega_star"]["re"], run["omega_star"]["im"])
    assert abs(star - pole) < 5 * np.hypot(run["omega_star"]["re_std"], run["omega_star"]["im_std"])


def test_demo_writes_calibrations_runs_and_analysis(tmp_path, capsys):
    out = tmp_path / "demo"
    code, stdout, _ = effmass(capsys, "demo", "--out", out, "--stresses", 3, "--step-hz", 100)
    assert code == 0 and "Omega'" in stdout
    for name in ("cup_mass.json", "press.json", "known_mass.json", "cup_empty.h5"):
        assert (out / "calibrations" / name).is_file()
    runs = sorted((out / "campaign").glob("run_*.h5"))
    assert len(runs) == 3
    with h5py.File(runs[0], "r") as f:
        assert f["entry/mass/f"].shape == (149,)  # 100 to 14900 Hz
        assert f["entry/run/status"][()].decode() == "completed"
    doc = json.loads((out / "analysis.json").read_text())
    assert len(doc["runs"]) == 3 and doc["scaling"]["omega_prime"] == pytest.approx(0.15, abs=0.02)
    code, _, err = effmass(capsys, "demo", "--out", out)
    assert code == EXIT_OPERATOR_ERROR and "already" in err


def test_replay_measures_a_recording_again_with_fresh_noise(simulated_rig_config, cup, tmp_path,
                                                            capsys):
    recorded = tmp_path / "recorded.h5"
    assert effmass(capsys, "sweep", "--rig", simulated_rig_config, "--cup-mass", cup,
                   "--out", recorded, "--stress-pa", 2e5, "--static-mass-kg", 0.1019,
                   *COARSE)[0] == 0
    again = tmp_path / "again.h5"
    code, out, _ = effmass(capsys, "replay", recorded, "--out", again, "--seed", 7)
    assert code == 0 and "replayed" in out
    first, second = read_run(recorded), read_run(again)
    np.testing.assert_allclose(second.f_hz, first.f_hz)
    assert second.sample["stress_pa"] == pytest.approx(2e5)
    # The same M within a few of its standard errors, but not the same noise.
    z = np.abs(second.mass - first.mass) / np.hypot(first.mass_std, second.mass_std)
    assert np.median(z) < 3 and np.any(second.mass != first.mass)


def test_demo_on_a_packing_stores_the_exact_poles_beside_each_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("EFFMASS_PACKING_CACHE", str(tmp_path / "packings"))
    out = tmp_path / "demo"
    code, stdout, _ = effmass(capsys, "demo", "--out", out, "--sample", "packing:tungsten:20",
                              "--stresses", 2, "--step-hz", 200)
    assert code == 0 and "simulated packing, N = 20" in stdout
    runs = sorted((out / "campaign").glob("run_*.h5"))
    truths = [read_truth(run) for run in runs]
    assert len(runs) == 2 and all(t is not None for t in truths)
    assert all(t["omega_star"].imag < 0 < t["omega_star"].real for t in truths)
    assert truths[1]["stress_pa"] > 100 * truths[0]["stress_pa"]
    sample = PackingSample.preset("tungsten", n_grains=20)          # the same packing, from the cache
    assert truths[0]["omega_star"] == pytest.approx(sample.omega_star(truths[0]["stress_pa"]), rel=1e-12)
    poles, _ = sample.exact_poles_residues(truths[0]["stress_pa"])
    np.testing.assert_allclose(truths[0]["poles"], poles, rtol=1e-12)


def test_an_unknown_sample_is_refused_with_the_names_to_use(tmp_path, capsys):
    code, _, err = effmass(capsys, "demo", "--out", tmp_path / "demo", "--sample", "packing:gold")
    assert code == EXIT_OPERATOR_ERROR and "packing:<material>" in err and "tungsten" in err
