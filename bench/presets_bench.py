"""The short demo campaign on each material preset: recovered exponents against the preset's.

    python -m bench.presets_bench        # writes docs/bench/presets.md

``effmass demo --preset P --stresses 5 --step-hz 20`` (`tests/e2e/test_presets.py` checks the
same campaign with 40 Hz steps): simulated instruments, sweeps, run files and the analysis. Reported: the stress
exponent Omega' and the press exponent alpha with their standard errors, next to the
preset's values, and the wall time of each demo.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
import time
from pathlib import Path

from effmass.simulators.plant.sample import SampleModel
from tests.e2e.preset_demo import demo_options, demo_scaling

OUT = Path(__file__).resolve().parent.parent / "docs" / "bench" / "presets.md"
PRESETS = ("tungsten", "glass", "steel")
STEP_HZ = 20.0


def main() -> None:
    lines = ["# Material presets end to end", "",
             f"Written by `python -m bench.presets_bench` (bench/presets_bench.py): `effmass demo --preset P "
             f"{' '.join(demo_options(STEP_HZ))}`, fast simulated rig. Wall times on the shared machine.", "",
             "| preset | Omega' recovered | preset Omega' | alpha recovered | preset alpha | wall (s) |",
             "|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as scratch:
        for preset in PRESETS:
            truth = SampleModel.preset(preset)
            start = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                s = demo_scaling(preset, Path(scratch) / preset, STEP_HZ)
            wall = time.perf_counter() - start
            lines.append(f"| {preset} | {s['omega_prime']:.4f} ± {s['omega_prime_std']:.4f} | {truth.omega_prime} "
                         f"| {s['alpha']:.6f} ± {s['alpha_std']:.6f} | {truth.alpha} | {wall:.0f} |")
    OUT.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
