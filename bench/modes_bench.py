"""Sweep modes side by side on the simulated rig (fast mode, realistic instrument timing):
sweep time against the achieved uncertainty and the true error of omega*.

    python -m bench.modes_bench [--presets tungsten glass steel] [--repeats 2]
    python -m bench.modes_bench --render     # rewrite modes.md from modes_results.json

For each preset and repeat (plant seed), the standard plan runs first; the adaptive plan is
then asked for the standard run's achieved std(|omega*|)/|omega*| (no budget); then one
multisine (defaults of app/multisine_sweep.py) and one combined measurement
(app/combined_sweep.py) on the linear plant, and each on the plant with the amplitude
dependence (``softening`` 0.02); the multisines' distortion per band is listed. Time is
the instrument clock (virtual seconds); the error is against the plant's exact omega*. Writes
docs/bench/modes.md and docs/bench/modes_results.json. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from effmass.analysis.pole_fit import fit_poles
from effmass.app.adaptive_sweep import AdaptiveOptions, AdaptiveSweep
from effmass.app.combined_sweep import measure_combined
from effmass.app.commands.wiring import simulated_session
from effmass.app.multisine_sweep import MultisineOptions, measure_multisine
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.recording import sweep_to_file
from effmass.app.spectra import spectrum_of
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample

OUT = Path(__file__).resolve().parents[1] / "docs" / "bench"


SOFTENING = 0.02


def _measure(preset: str, seed: int, mode: str, folder: Path, target=None,
             softening: float = 0.0) -> dict:
    with simulated_session(folder / f"rig-{mode}-{softening:g}", preset=preset, fast=True,
                           seed=seed, timing="realistic", softening=softening) as (sim, _, rig):
        truth = abs(sim.plant.sample.omega_star(sim.plant.sample_stress_pa))
        sample = Sample(material=preset, static_mass_kg=sim.plant.sample.static_mass_kg)
        cup = sim.plant.cup_mass_kg
        out = folder / f"{mode}-{softening:g}.h5"
        t0, wall = sim.clock.now(), time.perf_counter()
        extra = {}
        if mode == "standard":
            sweep_to_file(rig, RunFileWriter(out, sample, LoadState()), FrequencyPlan(),
                          SweepSettings(), cup_mass=cup)
        elif mode == "combined":
            result = measure_combined(rig, out, FrequencyPlan(), SweepSettings(), sample=sample,
                                      cup_mass=cup)
            extra = {"softening": softening, "stepped_points": result.stepped_points,
                     "multisine_lines": result.multisine_lines,
                     "confirmed": [f"{lo:.0f}-{hi:.0f}" for lo, hi in result.confirmed_bands_hz]}
        elif mode == "multisine":
            result = measure_multisine(rig, out, FrequencyPlan(), SweepSettings(),
                                       MultisineOptions(), sample=sample, cup_mass=cup)
            star_hz = truth / (2 * np.pi)
            edges = result.band_edges_hz
            extra = {"softening": softening, "drive_vpp": result.drive_vpp,
                     "crest_factor": result.crest_factor,
                     "flagged_bands": [f"{lo:.0f}-{hi:.0f}" for lo, hi, bad in
                                       zip(edges[:-1], edges[1:], result.distortion_flagged) if bad],
                     "star_band": next(f"{lo:.0f}-{hi:.0f}" for lo, hi in zip(edges[:-1], edges[1:])
                                       if lo <= star_hz < hi),
                     "distortion_to_noise": [round(float(x), 2) for x in result.distortion_ratio]}
            run = read_run(out)
            line_z = np.abs(run.mass - sim.plant.true_mass(run.f_hz)) / run.mass_std
            extra["median_line_z"] = float(np.median(line_z))
        else:
            result = AdaptiveSweep(rig, out, FrequencyPlan(), SweepSettings(),
                                   AdaptiveOptions(target_rel_std=target), sample=sample,
                                   cup_mass=cup).run()
            extra = {"stages": [(s.role, s.measure_cycles, s.n_points, round(s.sweep_s, 2))
                                for s in result.stages],
                     "reason": result.reason, "check": result.check}
        sweep_s = sim.clock.now() - t0
        wall = time.perf_counter() - wall
    fit = fit_poles(spectrum_of(read_run(out)))
    mode = f"{mode} (softening {softening:g})" if softening else mode
    return {"preset": preset, "seed": seed, "mode": mode, "points": int(fit.f_hz.size),
            "sweep_s": sweep_s, "wall_s": wall, "rel_std": fit.abs_omega_star_std / fit.abs_omega_star,
            "f_star_hz": fit.f_star_hz, "error_hz": (fit.abs_omega_star - truth) / (2 * np.pi),
            "z": (fit.abs_omega_star - truth) / fit.abs_omega_star_std, **extra}


def run(presets, repeats) -> list[dict]:
    rows = []
    for preset in presets:
        for seed in range(repeats):
            with tempfile.TemporaryDirectory() as d:
                std = _measure(preset, seed, "standard", Path(d))
                ada = _measure(preset, seed, "adaptive", Path(d), target=std["rel_std"])
                ms = _measure(preset, seed, "multisine", Path(d))
                soft = _measure(preset, seed, "multisine", Path(d), softening=SOFTENING)
                comb = _measure(preset, seed, "combined", Path(d))
                comb_soft = _measure(preset, seed, "combined", Path(d), softening=SOFTENING)
            rows += [std, ada, ms, soft, comb, comb_soft]
    return rows


def report(rows, command: str) -> str:
    lines = ["# Sweep modes", "",
             f"Written by `{command}` (bench/modes_bench.py); machine: {platform.machine()}, "
             f"CPython {platform.python_version()}, 2 cores shared. Simulated rig in fast mode with "
             "the realistic timing profile; time = instrument clock (virtual s); error against "
             "the plant's exact omega*; the adaptive plan is asked for the standard run's "
             "std(|omega*|)/|omega*| of the same plant and seed.", "",
             "| preset | seed | mode | points | sweep time (s) | time / standard | std(|w*|)/|w*| | "
             "error f* (Hz) | error / std | wall (s) | stages (role, cycles, points, s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    base = {}
    for r in rows:
        key = (r["preset"], r["seed"])
        if r["mode"] == "standard":
            base[key] = r["sweep_s"]
        stages = "; ".join(f"{a} {b:g} {c} {d}" for a, b, c, d in r.get("stages", []))
        if "confirmed" in r:
            stages = (f"{r['multisine_lines']} lines + {r['stepped_points']} stepped in "
                      f"{', '.join(r['confirmed']) or 'no band'}")
        lines.append(f"| {r['preset']} | {r['seed']} | {r['mode']} | {r['points']} | "
                     f"{r['sweep_s']:.1f} | {r['sweep_s'] / base[key]:.2f} | {r['rel_std']:.2e} | "
                     f"{r['error_hz']:+.2f} | {r['z']:+.2f} | {r['wall_s']:.0f} | {stages} |")
    ada = [r for r in rows if r["mode"] == "adaptive"]
    std = [r for r in rows if r["mode"] == "standard"]
    msl = [r for r in rows if r["mode"] == "multisine"]
    cbl = [r for r in rows if r["mode"] == "combined"]
    mss = [r for r in rows if r["mode"].startswith("multisine (")]
    ratio = [r["sweep_s"] / base[(r["preset"], r["seed"])] for r in ada]
    reached = [a["rel_std"] <= s["rel_std"] * 1.0001 for a, s in zip(ada, std)]
    for name, group in (("standard", std), ("adaptive", ada), ("multisine", msl),
                        ("combined", cbl)):
        z = np.abs([r["z"] for r in group])
        lines += ["", f"- {name}: |error| within 1 std in {np.mean(z <= 1):.0%}, within 2 std "
                      f"in {np.mean(z <= 2):.0%} of {len(group)} runs"]
    lines += [f"- adaptive time / standard time: median {np.median(ratio):.2f}, max "
              f"{np.max(ratio):.2f} (target <= 0.33); standard's uncertainty reached in "
              f"{sum(reached)} of {len(reached)} runs"]
    ms_ratio = [r["sweep_s"] / base[(r["preset"], r["seed"])] for r in msl]
    ms_reached = [m["rel_std"] <= s["rel_std"] * 1.0001 for m, s in zip(msl, std)]
    lines += [f"- multisine time / standard time: median {np.median(ms_ratio):.3f}, max "
              f"{np.max(ms_ratio):.3f} (target <= 0.1); standard's uncertainty reached in "
              f"{sum(ms_reached)} of {len(ms_reached)} runs; median |M - M_true| / std per line "
              + ", ".join(f"{r['median_line_z']:.2f}" for r in msl) + " (0.83 for noise alone)"]
    lines += ["", "Distortion per band (D/N at the detection lines, flagged above 1 + 3/sqrt(n)); "
              "omega*'s band:", ""]
    for r in msl + mss:
        lines.append(f"- {r['preset']} seed {r['seed']}, {r['mode']}, {r['drive_vpp']:.2g} Vpp, "
                     f"crest {r['crest_factor']:.2f}: omega* in {r['star_band']} Hz; flagged "
                     f"{', '.join(r['flagged_bands']) or 'none'}; D/N {r['distortion_to_noise']}")
    return "\n".join(lines) + "\n"


NOTES = """
Notes (what the figures say, and what they do not):

- The standard plan's std of omega* is mostly model-order error (analysis.poles._order_spread:
  how far omega* moves across nested models), not noise; the Fisher design predicts only the
  noise part, so app/adaptive_sweep.py scales its prediction to the fit's own std. What buys the
  adaptive plan its time is the coarse pass (every 8th grid point) plus the standard grid across
  omega*'s peak: the design stages are rarely needed at the standard plan's uncertainty. About
  three quarters of the adaptive time is the coarse pass's 188 points, mostly instrument
  overhead of widely spaced points (blocks of 1-3 points) and the low-frequency settles.
- The multisine's time is its level records, settle (5 periods) and 4 averaged periods of 0.2 s;
  its lines (the odd multiples of 5 Hz) are offset by 5 Hz from the standard grid.
- On the linear plant the detection lines show a D/N of 1.2-2.4 in most bands: the emulated
  scope samples in step with the period (dt = T/8000 exactly) and its 8-bit codes repeat in every
  period, so their quantization error is periodic, does not average out and lands on the
  detection lines. It is counted in the lines' std (the best linear approximation's), which keeps
  |M - M_true|/std near 1; a real scope's clock is not locked to the generator's.
- The amplitude-dependent plant (softening 0.02) at the multisine's level (the drive at the
  shaker's 50 % limits, 2 Vpp: far above the stepped sine's 10 m/s^2 per line in total) distorts
  every band, most at omega*'s (D/N up to 1e6), and biases omega* (the best linear approximation
  at that level); the combined mode then measures those bands again by the stepped sine (all
  of them on tungsten: then it costs as much as the standard plan). The "error" on that plant
  is against the small-amplitude pole: at the stepped sine's 10 m/s^2 the resonance has moved
  down already (the amplitude dependence itself, up to 2 % on resonance), so the stepped-sine
  points of the combined runs sit below that truth too; coverage there is not meaningful.
- Combined on the linear plant confirms no band (D/N stays under its threshold of 10), so it is
  the multisine.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["tungsten", "glass", "steel"])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--render", action="store_true",
                        help="rewrite modes.md from modes_results.json")
    args = parser.parse_args()
    command = ("python -m bench.modes_bench --presets " + " ".join(args.presets)
               + f" --repeats {args.repeats}")
    if args.render:
        data = json.loads((OUT / "modes_results.json").read_text())
        rows, command = data["rows"], data["command"]
    else:
        rows = run(args.presets, args.repeats)
        (OUT / "modes_results.json").write_text(json.dumps({"command": command, "rows": rows},
                                                           indent=1))
    (OUT / "modes.md").write_text(report(rows, command) + NOTES)


if __name__ == "__main__":
    main()
