"""The short demo campaign on one material preset, shared by its test and ``bench.presets_bench``."""

import json

from effmass.app.cli import main

# 5 stresses and 20 Hz steps: enough runs for the exponents' fits, short enough for CI.
DEMO_OPTIONS = ("--stresses", "5", "--step-hz", "20")


def demo_scaling(preset: str, out) -> dict:
    """Run ``effmass demo --preset PRESET`` into ``out``; the analysis' ``scaling`` entry."""
    code = main(["demo", "--out", str(out), "--preset", preset, *DEMO_OPTIONS])
    if code != 0:
        raise RuntimeError(f"effmass demo --preset {preset} exited with {code}")
    return json.loads((out / "analysis.json").read_text())["scaling"]
