"""Accuracy of F/a through the real drivers against the simulated plant's truth.

    python -m bench.rig_bench            # writes docs/bench/rig.md

For sensor noise floors of 0.1x, 1x and 10x the plant's default, a 60-point log plan over
0.1-15 kHz is swept on the fast simulated rig (real drivers, sockets, sine fits) with a long
settle, so that what remains is the noise the plant put in; the measured M = F/a - M_c is
compared with ``plant.true_mass``. Reported: the rms relative error, and the rms and 95th
percentile of |M - M_true| / mass_std (near 1 when the reported uncertainty is honest). The
cup mass is the plant's own, so the figures isolate the acquisition chain.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from effmass.app.commands.wiring import open_rig
from effmass.app.config import RigConfig
from effmass.app.events import PointMeasured
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.runner import SweepRunner
from effmass.simulators.launcher import SimulatedRig

NOISE_SCALES = (0.1, 1.0, 10.0)
PLAN = FrequencyPlan(start_hz=100.0, stop_hz=15000.0, spacing="log", points_per_decade=28.0)
SETTINGS = SweepSettings(settle_cycles=200.0, settle_min_s=0.05, measure_cycles=20.0,
                         adaptive_settle=False)
OUT = Path(__file__).resolve().parent.parent / "docs" / "bench" / "rig.md"


def measure(noise_scale: float, workdir: Path) -> dict:
    points = []

    def keep(event):
        if isinstance(event, PointMeasured):
            points.append(event)

    with SimulatedRig(preset="tungsten", fast=True, seed=3) as sim:
        sim.plant.sensors = sim.plant.sensors.with_noise(noise_scale)
        sim.plant.cap_turns = 0.05
        config = RigConfig.load(sim.write_config(workdir / f"rig-{noise_scale:g}"))
        with open_rig(config) as rig:
            started = time.perf_counter()
            SweepRunner(rig, PLAN, SETTINGS, cup_mass=sim.plant.cup_mass_kg, clock=rig.clock,
                        subscribers=[keep]).run()
            wall = time.perf_counter() - started
        f = np.array([p.frequency_hz for p in points])
        mass = np.array([p.mass for p in points])
        std = np.array([p.mass_std for p in points])
        truth = sim.plant.true_mass(f)
    z = np.abs(mass - truth) / std
    return {"noise": noise_scale, "n": f.size,
            "rel_rms": float(np.sqrt(np.mean(np.abs((mass - truth) / truth) ** 2))),
            "z_rms": float(np.sqrt(np.mean(z**2))), "z_p95": float(np.percentile(z, 95)),
            "std_median_g": float(np.median(std) * 1e3), "wall_s": wall}


def main() -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as scratch:
        rows = [measure(k, Path(scratch)) for k in NOISE_SCALES]
    lines = [
        "# F/a through the drivers against the simulated plant",
        "",
        "Written by `python -m bench.rig_bench` (bench/rig_bench.py): tungsten preset at "
        "0.05 cap turns, 60-point log plan 0.1-15 kHz, 200 settle + 20 measure cycles, fast "
        "simulated rig, real drivers over localhost sockets. `z = |M - M_true| / mass_std`.",
        "",
        "| noise floor (x default) | points | rms relative error of M | rms z | 95th pct z | "
        "median mass_std (g) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['noise']:g} | {r['n']} | {r['rel_rms']:.2e} | {r['z_rms']:.2f} | "
                     f"{r['z_p95']:.2f} | {r['std_median_g']:.4f} |")
    OUT.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
