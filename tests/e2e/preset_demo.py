"""The short demo campaign on one material preset, shared by its test and ``bench.presets_bench``."""

import json

from effmass.app.cli import main

STRESSES = 5


def demo_options(step_hz: float) -> list[str]:
    return ["--stresses", str(STRESSES), "--step-hz", f"{step_hz:g}"]


def demo_scaling(preset: str, out, step_hz: float) -> dict:
    """Run ``effmass demo --preset PRESET`` (5 stresses, ``step_hz`` steps) into ``out``; the
    analysis' ``scaling`` entry."""
    code = main(["demo", "--out", str(out), "--preset", preset, *demo_options(step_hz)])
    if code != 0:
        raise RuntimeError(f"effmass demo --preset {preset} exited with {code}")
    return json.loads((out / "analysis.json").read_text())["scaling"]
