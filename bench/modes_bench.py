"""Sweep modes side by side on the simulated rig (fast mode, realistic instrument timing):
sweep time against the achieved uncertainty and the true error of omega*.

    python -m bench.modes_bench [--plants tungsten glass steel packing:tungsten:100] [--repeats 5]
    python -m bench.modes_bench --render     # rewrite modes.md from modes_results.json

For each plant and repeat (plant seed: the noise, and the sample's remainder modes or the
packing itself), the standard plan runs first; the adaptive plan is then asked for the
standard run's achieved std(|omega*|)/|omega*| (no budget); then one multisine (defaults of
app/multisine_sweep.py) and one combined measurement (app/combined_sweep.py) on the linear
plant, and each on the plant with the amplitude dependence (``softening`` 0.02, the first
``--softening-repeats`` seeds); the multisines' distortion per band is listed. A plant is a
preset or a simulated packing (``packing:<material>:<grains>``, as ``effmass demo
--sample``). Time is the instrument clock
(virtual seconds); the error is against the plant's exact omega*; coverage is the fraction of
the repeats whose error is within 1, 2 and 3 of the reported std. ``--modes`` runs a subset
(the standard always runs: the others are measured against it); ``--out`` writes elsewhere
than docs/bench (trials). Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from effmass.analysis.errors import AnalysisError
from effmass.analysis.pole_fit import fit_poles
from effmass.app.adaptive_sweep import AdaptiveOptions, AdaptiveSweep, coarse_frequencies
from effmass.app.combined_sweep import measure_combined
from effmass.app.commands.wiring import simulated_session
from effmass.app.multisine_sweep import MultisineOptions, measure_multisine
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.point_plan import PointPlan
from effmass.app.recording import sweep_to_file
from effmass.app.spectra import spectrum_of
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample
from effmass.drivers.errors import InstrumentError

OUT = Path(__file__).resolve().parents[1] / "docs" / "bench"


SOFTENING = 0.02


def _measure(plant: str, seed: int, mode: str, folder: Path, target=None,
             softening: float = 0.0) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    with simulated_session(folder / f"rig-{mode}-{softening:g}", preset=plant, fast=True,
                           seed=seed, timing="realistic", softening=softening) as (sim, _, rig):
        truth = abs(sim.plant.sample.omega_star(sim.plant.sample_stress_pa))
        sample = Sample(material=plant, static_mass_kg=sim.plant.sample.static_mass_kg)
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
                     "confirmed": [f"{lo:.0f}-{hi:.0f}" for lo, hi in result.confirmed_bands_hz],
                     "decision": result.decision.get("rule", "")}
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
    mode = f"{mode} (softening {softening:g})" if softening else mode
    row = {"plant": plant, "seed": seed, "mode": mode, "sweep_s": sweep_s, "wall_s": wall, **extra}
    try:
        fit = fit_poles(spectrum_of(read_run(out)))
    except AnalysisError as exc:     # a run whose fit vouches for no resonance: a miss
        nan = float("nan")
        return {**row, "points": int(read_run(out).completed_points), "rel_std": nan,
                "f_star_hz": nan, "error_hz": nan, "z": nan, "fit_error": str(exc)}
    return {**row, "points": int(fit.f_hz.size),
            "rel_std": fit.abs_omega_star_std / fit.abs_omega_star, "f_star_hz": fit.f_star_hz,
            "error_hz": (fit.abs_omega_star - truth) / (2 * np.pi),
            "z": (fit.abs_omega_star - truth) / fit.abs_omega_star_std}


MODES = ("adaptive", "multisine", "combined")


def _retried(progress, plant, seed, mode, folder: Path, **options) -> dict:
    """:func:`_measure`, once more in a fresh folder if an emulated instrument timed out (the
    emulated scope synthesises a multisine record in the bench's interpreter: on a loaded
    machine it can miss its reply deadline); the row counts its attempts."""
    for attempt in (1, 2):
        try:
            return {**_measure(plant, seed, mode, folder / f"try{attempt}", **options),
                    "attempts": attempt}
        except InstrumentError as exc:
            if attempt == 2:
                raise
            progress(f"{plant} seed {seed} {mode}: measured again ({exc})", flush=True)


def run(plants, repeats, modes=MODES, softening_repeats=2, progress=print,
        stored=lambda rows: None) -> list[dict]:
    """Every measurement (see the module docstring); ``stored(rows)`` after each plant and
    seed (a bench cut off keeps what it measured)."""
    rows = []
    for plant in plants:
        for seed in range(repeats):
            with tempfile.TemporaryDirectory() as d:
                std = _retried(progress, plant, seed, "standard", Path(d))
                done = [std]
                for mode in modes:
                    target = std["rel_std"] if mode == "adaptive" else None
                    if mode == "adaptive" and not np.isfinite(target):
                        progress(f"{plant} seed {seed}: no adaptive run (the standard run's fit "
                                 "vouched for no resonance: no uncertainty to reach)")
                        continue
                    done.append(_retried(progress, plant, seed, mode, Path(d), target=target))
                    if seed < softening_repeats and mode != "adaptive":
                        done.append(_retried(progress, plant, seed, mode, Path(d),
                                             softening=SOFTENING))
            for r in done:
                progress(f"{plant} seed {seed} {r['mode']}: {r['sweep_s']:.1f} s "
                         f"({r['sweep_s'] / std['sweep_s']:.2f} of standard), rel std "
                         f"{r['rel_std']:.2e}, error/std {r['z']:+.2f}, wall {r['wall_s']:.0f} s",
                         flush=True)
            rows += done
            stored(rows)
    return rows


COARSE_VARIANTS = {
    # name: (frequencies of the grid, sweep order descending?, settings)
    "every 8th, ascending (before)": (lambda g: np.unique(np.append(g[::8], g[-1])), False, {}),
    "log 1.5 below 1.9 kHz, ascending": (lambda g: coarse_frequencies(g, 8), False, {}),
    "log 1.5, descending (now)": (lambda g: coarse_frequencies(g, 8), True, {}),
    "log 1.5, ascending, 6 ms settle floor": (lambda g: coarse_frequencies(g, 8), False,
                                              {"settle_min_s": 0.006}),
    "log 1.5, descending, 6 ms settle floor": (lambda g: coarse_frequencies(g, 8), True,
                                               {"settle_min_s": 0.006}),
}


def coarse_trial(plant: str, seed: int, name: str, folder: Path) -> dict:
    """The coarse pass alone, one variant: its clock time, per band, and records again."""
    pick, descending, extra = COARSE_VARIANTS[name]
    f = pick(np.sort(FrequencyPlan().frequencies()))
    f = f[::-1] if descending else f
    with simulated_session(folder / "rig", preset=plant, fast=True, seed=seed,
                           timing="realistic") as (sim, _, rig):
        out = folder / "coarse.h5"
        sample = Sample(material=plant, static_mass_kg=sim.plant.sample.static_mass_kg)
        t0 = sim.clock.now()
        sweep_to_file(rig, RunFileWriter(out, sample, LoadState()),
                      PointPlan(tuple(float(x) for x in f)), SweepSettings(**extra),
                      cup_mass=sim.plant.cup_mass_kg)
        total = sim.clock.now() - t0
    run = read_run(out)
    return {"plant": plant, "seed": seed, "variant": name, "points": int(f.size),
            "sweep_s": total, "retries": int(np.sum(run.quality["retries"]))}


def coarse_report(rows, command: str, date: str) -> str:
    lines = ["# Adaptive plan: the coarse pass alone", "",
             f"Reading of {date}. Written by `{command}` (bench/modes_bench.py); simulated rig, "
             "fast mode, realistic timing; clock time of the coarse pass alone (virtual s) and "
             "its records taken again (settle check, level alarm).", "",
             "| plant | seed | variant | points | sweep time (s) | records again |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['plant']} | {r['seed']} | {r['variant']} | {r['points']} | "
              f"{r['sweep_s']:.2f} | {r['retries']} |" for r in rows]
    lines += ["", "| variant | median time over the runs (s) | median records again |", "|---|---|---|"]
    for name in COARSE_VARIANTS:
        group = [r for r in rows if r["variant"] == name]
        lines.append(f"| {name} | {np.median([r['sweep_s'] for r in group]):.2f} | "
                     f"{np.median([r['retries'] for r in group]):.0f} |")
    return "\n".join(lines) + "\n"


def _within(group, k: float) -> str:
    return f"{np.mean(np.abs([r['z'] for r in group]) <= k):.0%}"


def report(rows, command: str, date: str) -> str:
    lines = ["# Sweep modes", "",
             f"Reading of {date}. Written by `{command}` (bench/modes_bench.py); machine: "
             f"{platform.machine()}, CPython {platform.python_version()}, 2 cores shared. "
             "Simulated rig in fast mode with the realistic timing profile; time = instrument "
             "clock (virtual s); error against the plant's exact omega*; the adaptive plan is "
             "asked for the standard run's std(|omega*|)/|omega*| of the same plant and seed.", ""]
    base = {(r["plant"], r["seed"]): r for r in rows if r["mode"] == "standard"}
    modes = list(dict.fromkeys(r["mode"] for r in rows))
    lines += ["## Coverage and time per plant and mode", "",
              "Fraction of the repeats whose |error of |omega*|| is within 1/2/3 reported std "
              "(a Gaussian error: 68/95/99.7 %); time and std relative to the standard run of the "
              "same plant and seed (median, max).", "",
              "| plant | mode | runs | within 1 std | within 2 std | within 3 std | time / standard "
              "(median, max) | std / standard's (median, max) | standard's std reached |",
              "|---|---|---|---|---|---|---|---|---|"]
    for plant in dict.fromkeys(r["plant"] for r in rows):
        for mode in modes:
            group = [r for r in rows if r["plant"] == plant and r["mode"] == mode]
            if not group:
                continue
            t = [r["sweep_s"] / base[(plant, r["seed"])]["sweep_s"] for r in group]
            u = [r["rel_std"] / base[(plant, r["seed"])]["rel_std"] for r in group]
            lines.append(f"| {plant} | {mode} | {len(group)} | {_within(group, 1)} | "
                         f"{_within(group, 2)} | {_within(group, 3)} | {np.median(t):.3f}, "
                         f"{np.max(t):.3f} | {np.median(u):.2f}, {np.max(u):.2f} | "
                         f"{sum(x <= 1.0001 for x in u)} of {len(u)} |")
    for mode, target in (("adaptive", 1 / 3), ("multisine", 0.1)):
        t = [r["sweep_s"] / base[(r["plant"], r["seed"])]["sweep_s"] for r in rows
             if r["mode"] == mode]
        if t:
            lines += ["", f"- {mode} time / standard time over all plants: median "
                          f"{np.median(t):.3f}, max {np.max(t):.3f} (target <= {target:.3g})"]
    lines += ["", "## Every run", "",
              "| plant | seed | mode | points | sweep time (s) | time / standard | std(|w*|)/|w*| | "
              "error f* (Hz) | error / std | wall (s) | stages (role, cycles, points, s) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        stages = "; ".join(f"{a} {b:g} {c} {d}" for a, b, c, d in r.get("stages", []))
        if "confirmed" in r:
            stages = (f"{r['multisine_lines']} lines + {r['stepped_points']} stepped in "
                      f"{', '.join(r['confirmed']) or 'no band'}")
            if r.get("decision"):
                stages += f"; {r['decision']}"
        ref = base[(r["plant"], r["seed"])]["sweep_s"]
        lines.append(f"| {r['plant']} | {r['seed']} | {r['mode']} | {r['points']} | "
                     f"{r['sweep_s']:.1f} | {r['sweep_s'] / ref:.2f} | {r['rel_std']:.2e} | "
                     f"{r['error_hz']:+.2f} | {r['z']:+.2f} | {r['wall_s']:.0f} | {stages} |")
    lines += [f"- {r['plant']} seed {r['seed']} {r['mode']}: no fit ({r['fit_error']})"
              for r in rows if "fit_error" in r]
    ms = [r for r in rows if r["mode"].startswith("multisine")]
    if ms:
        lines += ["", "## Multisine distortion per band", "",
                  "D/N at the detection lines, flagged above 1 + 3/sqrt(n); median |M - M_true| / "
                  "std per line (0.83 for noise alone); omega*'s band.", ""]
        for r in ms:
            lines.append(f"- {r['plant']} seed {r['seed']}, {r['mode']}, {r['drive_vpp']:.2g} Vpp, "
                         f"crest {r['crest_factor']:.2f}, line z {r['median_line_z']:.2f}: omega* "
                         f"in {r['star_band']} Hz; flagged {', '.join(r['flagged_bands']) or 'none'}; "
                         f"D/N {r['distortion_to_noise']}")
    return "\n".join(lines) + "\n"


NOTES = """
## Notes (what the figures say, and what they do not)

- Adaptive: its time is mostly the coarse pass, and the coarse pass's time is set by how many
  frequency lists and lone records it takes, not by its points: the runner ends a list where
  the rig's gain would drift by more than 2 dB across it (app.blocks.LEVEL_DRIFT_DB), which
  near the resonances is every one or two coarse points, a list or a lone record costs
  0.1-0.13 s beyond its dwell, and each level alarm or failed settle check a record again.
  Widening the stride where M(omega) is smooth (a stride growing with f^2 above 3.7 kHz: 71
  points instead of 175) took the same 8 s on tungsten (trial, not kept). What did save time
  (docs/bench/modes_coarse.md, `python -m bench.modes_bench --coarse`): the log spacing below
  1.9 kHz (1.5 between points; there the 80 Hz stride resolves no mode of any of the paper's
  damping laws, and every point was a lone record): median 9.7 -> 7.7 s; and sweeping it from
  the top down (the level found first where a record lasts a millisecond): 6.7 s. (One glass
  adaptive run of a trial that also had a 6 ms settle floor ended with a run file whose fit
  vouched for no resonance; four more top-down glass and steel runs did not.) The
  earlier try's split at sqrt(2 stride / xi) = 2.7 kHz (log spacing below) missed glass's
  omega* at 2.37 kHz (half-width 39 Hz): error 800 std; the split is now 1.9 kHz.
- Adaptive: the standard plan's std of omega* is mostly model-order error
  (analysis.poles._order_spread), which moves by factors between runs of one plant (the
  target the adaptive plan is given varies with it) and does not fall monotonically as
  points are added: after a design stage the fit's std can rise again. On the presets the
  coarse and peak stages mostly reach the standard's std without a design stage (0.17-0.27 of
  its time); where one is needed it costs 4-8 s (tungsten seed 3: 76 points of 80 cycles,
  7.3 s: 0.52). On the packing the standard's std of one seed can be 100x that of another
  (2e-4 to 1e-1); where it is small the design stages (Fisher information scaled to the fit's
  std) spend up to the budget (the standard plan's predicted time) without reaching it: the
  adaptive plan then takes longer than the standard (1.18 median, 1.38 max), a target missed.
  Predicted costs are scaled by the coarse pass's clock time over its prediction (3-5x: the
  timing model leaves out the level control).
- Adaptive coverage: its std of omega* is often several times below the standard plan's
  (fewer points off the peak: the model-order spread sees less structure). In this reading
  every preset run is within 2 std; in the reading just before it (02:49 UTC, the same
  adaptive code, modes_results.json of that run not kept) two of five glass runs were not
  (errors 0.55 and 0.90 Hz at 2371 Hz against stated 0.19 and 0.23 Hz), and a packing run was
  6 std off: five repeats do not pin the coverage down.
- The packing (100 tungsten grains, a physical packing from simulators/plant/packing): its
  standard plan is shorter (about 20 s: a flatter response, long frequency lists) and its
  std of omega* erratic (2e-4 to 0.12 relative across seeds: the many modes of so few grains,
  the model-order spread), so the same coarse pass is a larger share of it; where the coarse and peak fit
  finds no resonance it vouches for, the adaptive plan fills in the whole grid (the standard
  plan's view), then more than the standard's time.
- Combined: the multisine, then an information criterion (app/combined_sweep.py,
  analysis/design.py): the Fisher-predicted std of |omega*| of the pole model fitted to every
  line, with each distorted band's lines (D/N > 10) counted at the noise sigma sqrt(D/N),
  against the larger of the same with every line at its noise and the standard plan's
  predicted one (the stepped noise predicted from the lines' at the stepped level); within
  25 % the multisine is the result. Otherwise design_stage picks the standard-grid points and
  measure cycles inside the distorted bands that restore it at the least predicted time, and
  the stepped sine measures them, with the grid across omega*'s peak (where the lines show no
  resonance to weigh: the whole standard grid of those bands). On the linear plant no band is
  distorted, so combined is the multisine. On the amplitude-dependent plant it takes 0.11-0.50
  of the standard's time (before: every grid point of every distorted band, 0.67-1.21 in this
  file's previous reading). The distorted bands' lines are left out of the run file, and the
  adaptive plan's minimum density (its coarse pass) measured there: without it (the reading
  of 02:49 UTC), where every band was distorted (tungsten, the packing) the fit of the
  designed and peak points alone took another mode for omega* (tungsten seed 1: -1330 Hz,
  steel seed 0: +2120 Hz).
- The amplitude-dependent plant (softening 0.02) at the multisine's level (the drive at the
  shaker's 50 % limits: far above the stepped sine's 10 m/s^2 per line) distorts omega*'s band
  most and biases the multisine's omega* (the best linear approximation at that level). Its
  "error" is against the small-amplitude pole, while at the stepped sine's 10 m/s^2 the
  resonance has moved down already (the amplitude dependence itself), so the stepped points
  of the combined runs sit below that truth too; coverage there is not meaningful.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", nargs="+",
                        default=["tungsten", "glass", "steel", "packing:tungsten:100"])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES))
    parser.add_argument("--softening-repeats", type=int, default=2,
                        help="repeats (the first seeds) also measured on the amplitude-"
                             "dependent plant (multisine, combined)")
    parser.add_argument("--out", type=Path, default=OUT, help="folder of the .md and .json")
    parser.add_argument("--render", action="store_true",
                        help="rewrite modes.md from modes_results.json")
    parser.add_argument("--coarse", action="store_true",
                        help="the adaptive plan's coarse pass alone, in its variants "
                             "(modes_coarse.md)")
    args = parser.parse_args()
    if args.coarse:
        command = ("python -m bench.modes_bench --coarse --plants " + " ".join(args.plants)
                   + f" --repeats {args.repeats}")
        rows = []
        for plant in args.plants:
            for seed in range(args.repeats):
                for name in COARSE_VARIANTS:
                    with tempfile.TemporaryDirectory() as d:
                        rows.append(coarse_trial(plant, seed, name, Path(d)))
                    print(rows[-1], flush=True)
        date = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "modes_coarse.md").write_text(coarse_report(rows, command, date))
        return
    command = ("python -m bench.modes_bench --plants " + " ".join(args.plants)
               + f" --repeats {args.repeats}"
               + ("" if list(args.modes) == list(MODES) else " --modes " + " ".join(args.modes))
               + f" --softening-repeats {args.softening_repeats}")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.render:
        data = json.loads((args.out / "modes_results.json").read_text())
        rows, command, date = data["rows"], data["command"], data["date"]
    else:
        date = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        def stored(rows):
            (args.out / "modes_results.json").write_text(
                json.dumps({"command": command, "date": date, "rows": rows}, indent=1))

        rows = run(args.plants, args.repeats, args.modes, args.softening_repeats, stored=stored)
    (args.out / "modes.md").write_text(report(rows, command, date) + NOTES)


if __name__ == "__main__":
    main()
