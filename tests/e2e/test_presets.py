"""End to end on the three material presets: simulated instruments, sweeps, run files and
the analysis recover the preset's stress exponent Omega' and the press exponent alpha."""

from __future__ import annotations

import json

import pytest

from effmass.app.cli import main
from effmass.simulators.plant.sample import SampleModel


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["tungsten", "glass", "steel"])
def test_demo_recovers_the_preset_exponents(preset, tmp_path, capsys):
    out = tmp_path / preset
    assert main(["demo", "--out", str(out), "--preset", preset, "--stresses", "5",
                 "--step-hz", "20"]) == 0
    capsys.readouterr()
    truth = SampleModel.preset(preset)
    scaling = json.loads((out / "analysis.json").read_text())["scaling"]
    print(f"{preset}: Omega' = {scaling['omega_prime']:.4f} +- {scaling['omega_prime_std']:.4f} "
          f"(preset {truth.omega_prime}), alpha = {scaling['alpha']:.4f} +- "
          f"{scaling['alpha_std']:.4f} (preset {truth.alpha})")
    assert abs(scaling["omega_prime"] - truth.omega_prime) < 3 * scaling["omega_prime_std"]
    assert scaling["omega_prime_std"] < 0.02
    assert abs(scaling["alpha"] - truth.alpha) < max(3 * scaling["alpha_std"], 1e-3)
