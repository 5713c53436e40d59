"""End to end on the three material presets: simulated instruments, sweeps, run files and
the analysis recover the preset's stress exponent Omega' and the press exponent alpha."""

from __future__ import annotations

import pytest

from effmass.simulators.plant.sample import SampleModel
from tests.e2e.preset_demo import demo_scaling


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["tungsten", "glass", "steel"])
def test_demo_recovers_the_preset_exponents(preset, tmp_path):
    # 40 Hz steps: half the benchmark's points per sweep, still enough for the exponents' fits.
    scaling = demo_scaling(preset, tmp_path / preset, step_hz=40.0)
    truth = SampleModel.preset(preset)
    assert abs(scaling["omega_prime"] - truth.omega_prime) < 3 * scaling["omega_prime_std"]
    assert scaling["omega_prime_std"] < 0.02
    assert abs(scaling["alpha"] - truth.alpha) < max(3 * scaling["alpha_std"], 1e-3)
