"""Sweep modes side by side on the simulated rig (fast mode, realistic instrument timing):
sweep time against the achieved uncertainty and the true error of omega*.

    python -m bench.modes_bench [--plants tungsten glass steel packing:tungsten:1000 ...] [--repeats 5]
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
the repeats whose error is within 1, 2 and 3 of the reported std. Beside each run's stated
std, its noise part (:func:`noise_rel_std`, the Fisher-predicted std at its own fit's model,
points and noise) and the same at the standard run's model (:func:`noise_rel_std_at`): a plan
is asked to reach the standard's stated std, and is also scored on both noise parts (in the
time of its target). ``--modes`` runs a subset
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

from effmass.analysis.design import PoleModel, pole_model, predicted_covariance, relative_std
from effmass.analysis.errors import AnalysisError
from effmass.analysis.pole_fit import fit_poles
from effmass.app.adaptive_sweep import AdaptiveOptions, AdaptiveSweep, coarse_frequencies
from effmass.app.combined_sweep import PRIOR_REL, measure_combined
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


def noise_rel_std(fit, spectrum) -> float:
    """The noise part of a run's std(|omega*|)/|omega*|: the Fisher-predicted one of the fit's
    pole model at the run's own frequencies and per-point noise (``mass_std``), with
    ``M(0) = M0`` at the median noise when M0 is known, as app/adaptive_sweep.py designs with.
    The fit's stated std adds the model-order term (analysis.poles) and the excess of the
    residual over the noise; this part is what a plan's points and records control. NaN where
    the points do not determine the model."""
    return noise_rel_std_at(pole_model(fit, (float(np.min(fit.f_hz)), float(np.max(fit.f_hz)))),
                            spectrum)


def noise_rel_std_at(model: PoleModel, spectrum, prior_rel=None) -> float:
    """:func:`noise_rel_std` for a given pole model: with one model for every run of a plant
    and seed (the standard run's fit) the figure says what the runs' points and noise give,
    whatever model each run's own fit settled on. ``prior_rel``: the vague prior of
    ``analysis.design.predicted_covariance`` (a plan's points need not pin every small mode of
    another run's model)."""
    if spectrum.mass_std is None:
        return float("nan")
    ok = np.isfinite(spectrum.mass) & np.isfinite(spectrum.mass_std)
    f, sigma = spectrum.f_hz[ok], spectrum.mass_std[ok]
    sigma0 = float(np.median(sigma)) if spectrum.static_mass_kg is not None else None
    try:
        covariance = predicted_covariance(model, 2 * np.pi * f, sigma, sigma0, prior_rel)
    except AnalysisError:
        return float("nan")
    return relative_std(model, covariance, model.star_index)


def stored_model(fit) -> dict:
    """The fit's poles and residues (modes, then background) as a results row keeps them."""
    model = pole_model(fit, (float(np.min(fit.f_hz)), float(np.max(fit.f_hz))))
    return {"poles": [[p.real, p.imag] for p in model.poles],
            "residues": [[a.real, a.imag] for a in model.residues],
            "star_index": model.star_index}


def model_of(stored: dict) -> PoleModel:
    """:func:`stored_model` back as a design model (only omega*'s std is read from it)."""
    poles = np.array([complex(*p) for p in stored["poles"]])
    weights = np.zeros(poles.size)
    weights[stored["star_index"]] = 1.0
    return PoleModel(poles, np.array([complex(*a) for a in stored["residues"]]), weights,
                     int(stored["star_index"]))


def _measure(plant: str, seed: int, mode: str, folder: Path, target=None,
             softening: float = 0.0, reference=None) -> dict:
    """One run and its fit; ``reference`` (a :func:`stored_model`, the standard run's of the
    linear plant) is the model its ``noise_rel_std_ref`` is computed at (the standard run's:
    its own fit's; none on the amplitude-dependent plant, whose model differs)."""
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
                                       MultisineOptions(target_rel_std=target or 0.0),
                                       sample=sample, cup_mass=cup)
            star_hz = truth / (2 * np.pi)
            edges = result.band_edges_hz
            extra = {"softening": softening, "drive_vpp": result.drive_vpp,
                     "crest_factor": result.crest_factor,
                     "flagged_bands": [f"{lo:.0f}-{hi:.0f}" for lo, hi, bad in
                                       zip(edges[:-1], edges[1:], result.distortion_flagged) if bad],
                     "star_band": next(f"{lo:.0f}-{hi:.0f}" for lo, hi in zip(edges[:-1], edges[1:])
                                       if lo <= star_hz < hi),
                     "distortion_to_noise": [round(float(x), 2) for x in result.distortion_ratio],
                     "clock_error_true": sim.digitizer.frontend.clock_error}
        else:
            result = AdaptiveSweep(rig, out, FrequencyPlan(), SweepSettings(),
                                   AdaptiveOptions(target_rel_std=target), sample=sample,
                                   cup_mass=cup).run()
            extra = {"stages": [(s.role, s.measure_cycles, s.n_points, round(s.sweep_s, 2))
                                for s in result.stages],
                     "reason": result.reason, "check": result.check}
        sweep_s = sim.clock.now() - t0
        wall = time.perf_counter() - wall
    run = read_run(out)
    if mode == "multisine":
        line_z = np.abs(run.mass - sim.plant.true_mass(run.f_hz)) / run.mass_std
        meta = run.run["metadata"]
        extra.update({key: meta[key] for key in ("periods", "late_replies", "clock_error",
                                                 "clock_error_std")},
                     median_line_z=float(np.median(line_z)))
    mode = f"{mode} (softening {softening:g})" if softening else mode
    row = {"plant": plant, "seed": seed, "mode": mode, "sweep_s": sweep_s, "wall_s": wall, **extra}
    spectrum = spectrum_of(run)
    if reference is not None:
        row["noise_rel_std_ref"] = noise_rel_std_at(model_of(reference), spectrum, PRIOR_REL)
    try:
        fit = fit_poles(spectrum)
    except AnalysisError as exc:     # a run whose fit vouches for no resonance: a miss
        nan = float("nan")
        return {**row, "points": int(run.completed_points), "rel_std": nan,
                "noise_rel_std": nan, "f_star_hz": nan, "error_hz": nan, "z": nan,
                "fit_error": str(exc)}
    if mode == "standard":
        row["model"] = stored_model(fit)
        row["noise_rel_std_ref"] = noise_rel_std_at(model_of(row["model"]), spectrum, PRIOR_REL)
    return {**row, "points": int(fit.f_hz.size),
            "rel_std": fit.abs_omega_star_std / fit.abs_omega_star,
            "noise_rel_std": noise_rel_std(fit, spectrum), "f_star_hz": fit.f_star_hz,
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
                    ref = std.get("model")
                    done.append(_retried(progress, plant, seed, mode, Path(d), target=target,
                                         reference=ref))
                    if seed < softening_repeats and mode != "adaptive":
                        done.append(_retried(progress, plant, seed, mode, Path(d),
                                             softening=SOFTENING))
            for r in done:
                progress(f"{plant} seed {seed} {r['mode']}: {r['sweep_s']:.1f} s "
                         f"({r['sweep_s'] / std['sweep_s']:.2f} of standard), rel std "
                         f"{r['rel_std']:.2e} (noise part {r['noise_rel_std']:.2e}, at the "
                         f"standard's model {r.get('noise_rel_std_ref', np.nan):.2e}), error/std "
                         f"{r['z']:+.2f}, wall {r['wall_s']:.0f} s",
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


def _noise_ratio(row, base, key="noise_rel_std") -> float:
    """The run's noise std (``key``) over the standard run's of its plant and seed (NaN if
    either is missing: results stored before it was measured, or no fit)."""
    ref = base[(row["plant"], row["seed"])].get(key, np.nan)
    return row.get(key, np.nan) / ref


def _median_max(values) -> str:
    """Median and max of the finite values (a run without a fit has none), or n/a."""
    finite = [x for x in values if np.isfinite(x)]
    return f"{np.median(finite):.2f}, {np.max(finite):.2f}" if finite else "n/a"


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
              "same plant and seed (median, max). The noise std is the noise part of the std: the "
              "Fisher-predicted std(|omega*|)/|omega*| of the run's fitted pole model at its own "
              "frequencies and per-point noise (bench.modes_bench.noise_rel_std), without the "
              "analysis' model-order term. At the standard's model: the same at the pole model "
              "of the standard run's fit (of the same plant and seed) for every run, so that the "
              "ratio compares the runs' points and noise alone, not the models their fits chose "
              "(with the vague prior of app.combined_sweep.PRIOR_REL: the points of one plan need "
              "not pin every small mode of another's model; not computed on the amplitude-"
              "dependent plant).",
              "",
              "| plant | mode | runs | within 1 std | within 2 std | within 3 std | time / standard "
              "(median, max) | std / standard's (median, max) | standard's std reached | noise std "
              "/ standard's noise std (median, max) | standard's noise std reached | the same at "
              "the standard's model (median, max) | reached there |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for plant in dict.fromkeys(r["plant"] for r in rows):
        for mode in modes:
            group = [r for r in rows if r["plant"] == plant and r["mode"] == mode]
            if not group:
                continue
            t = [r["sweep_s"] / base[(plant, r["seed"])]["sweep_s"] for r in group]
            u = [r["rel_std"] / base[(plant, r["seed"])]["rel_std"] for r in group]
            v = [_noise_ratio(r, base) for r in group]
            w = [_noise_ratio(r, base, "noise_rel_std_ref") for r in group]
            lines.append(f"| {plant} | {mode} | {len(group)} | {_within(group, 1)} | "
                         f"{_within(group, 2)} | {_within(group, 3)} | {np.median(t):.3f}, "
                         f"{np.max(t):.3f} | {np.median(u):.2f}, {np.max(u):.2f} | "
                         f"{sum(x <= 1.0001 for x in u)} of {len(u)} | {_median_max(v)} | "
                         f"{sum(x <= 1.0001 for x in v)} of {len(v)} | {_median_max(w)} | "
                         f"{sum(x <= 1.0001 for x in w)} of {len(w)} |")
    for mode, target in (("adaptive", 1 / 3), ("multisine", 0.1)):
        t = [r["sweep_s"] / base[(r["plant"], r["seed"])]["sweep_s"] for r in rows
             if r["mode"] == mode]
        if t:
            lines += ["", f"- {mode} time / standard time over all plants: median "
                          f"{np.median(t):.3f}, max {np.max(t):.3f} (target <= {target:.3g})"]
    for mode, target in (("adaptive", 1 / 3), ("multisine", 0.1)):
        group = [r for r in rows if r["mode"] == mode]
        if group:
            t = np.array([r["sweep_s"] / base[(r["plant"], r["seed"])]["sweep_s"] for r in group])
            u = np.array([r["rel_std"] / base[(r["plant"], r["seed"])]["rel_std"] for r in group])
            v = np.array([_noise_ratio(r, base) for r in group])
            w = np.array([_noise_ratio(r, base, "noise_rel_std_ref") for r in group])
            fast = t <= target
            lines += ["", f"- {mode} runs within {target:.3g} of the standard's time that reach "
                          f"the standard's noise std, over all plants: {np.sum(fast & (v <= 1.0001))} "
                          f"of {len(group)} ({np.mean(fast & (v <= 1.0001)):.0%}); that reach its "
                          f"stated std: {np.sum(fast & (u <= 1.0001))} of {len(group)} "
                          f"({np.mean(fast & (u <= 1.0001)):.0%}); that reach its noise std at "
                          f"the standard's model: {np.sum(fast & (w <= 1.0001))} of {len(group)} "
                          f"({np.mean(fast & (w <= 1.0001)):.0%})"]
    lines += ["", "## Every run", "",
              "| plant | seed | mode | points | sweep time (s) | time / standard | std(|w*|)/|w*| | "
              "error f* (Hz) | error / std | wall (s) | stages (role, cycles, points, s) | noise "
              "std(|w*|)/|w*| | the same at the standard's model |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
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
                     f"{r['error_hz']:+.2f} | {r['z']:+.2f} | {r['wall_s']:.0f} | {stages} | "
                     f"{r.get('noise_rel_std', np.nan):.2e} | "
                     f"{r.get('noise_rel_std_ref', np.nan):.2e} |")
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
  vouched for no resonance; four more top-down glass and steel runs did not.) The earlier
  try's split at sqrt(2 stride / xi) = 2.7 kHz (log spacing below) missed glass's omega* at
  2.37 kHz (half-width 39 Hz): error 800 std; the split is now 1.9 kHz.
- Adaptive, its design: the objective weighs each secondary in-band mode's relative variance
  at 0.05 of omega*'s (analysis.design.SECONDARY_WEIGHT). On the 1000-grain packing the fit
  holds ten modes, the broad ones near the band's top known to within 50-180 % against
  omega*'s 0.05 %: they held the objective 1e5 times omega*'s, and a design stage (123 points
  of 80 cycles at 6.3-15 kHz, 5.3 s) was predicted to move omega*'s std by 1 % (4.85e-4 ->
  4.80e-4). The secondary modes together now hold at most 0.05 of omega*'s term at the points
  measured (app.adaptive_sweep.star_led); the same state then gets 11 points of 40 cycles,
  predicted to reach the target. The reading before that change (03:03 UTC, 5 repeats):
  packing:tungsten:100 adaptive 1.18 median, 1.38 max, standard's std reached 2 of 5; now
  0.33, 1.16, 9 of 10.
- Adaptive, its time: the standard plan's std of omega* is mostly model-order error
  (analysis.poles._order_spread), which moves by factors between runs of one plant (the target
  the adaptive plan is given varies with it: 4.6e-4 to 2.0e-3 on the presets, 2e-5 to 4e-3 on
  the 1000-grain packing, 2e-3 to 0.3 on the 100-grain one) and does not fall as the Fisher
  information says: after coarse and peak on the 1000-grain packing (a trial, seeds 6 and 8 in
  sessions of their own), 70 further grid points across the peak took the fit's std from
  7.9e-4 to 6.4e-4 at 10 cycles and to 8.3e-4 at 40 cycles; the designed 59 points of 80
  cycles to 4.5e-4 (predicted 3.1e-4); on seed 8 the same variants gave 6.0e-5, 1.2e-4 and
  1.5e-5 from 5.8e-5. The coarse and peak stages take 0.16-0.29 of the standard's time on the
  presets (7.5-11 s) and 0.29-0.35 on the packings (5.7-6.7 s: their standard plan is short,
  19-20 s), and mostly reach the standard's std without a design stage; where one is needed
  the plan passes a third of the standard's time (tungsten seed 6: 0.49; glass seed 5: 6
  stages, 0.69, not reached; packing:tungsten:100: 0.47, 0.78, 1.16; packing:tungsten:1000:
  2-6 design stages of 1.7-4.2 s in 4 of 10 runs, 0.63, 0.64, 1.23, 1.23, seed 8 not reached
  after 6; 4 of 10 runs there within 1/3, two more at 0.337 and 0.338). A designed point
  stands apart from its neighbours (a list or a lone record each, 70 ms for 80 cycles at 5-15
  kHz) where the grid across the peak shares lists (22 ms at 40 cycles); the per-point cost of
  the design cannot see that. The budget when none is given (the standard plan's predicted
  time) is scaled by the coarse pass's clock over its prediction (3.9-4.7x): that scale fits
  the designed stages (their clock over prediction 2.3-6x) but overstates the standard plan
  (1.5-2.3x), so the budget is 2-2.6x the standard's clock time; no run of this reading
  stopped on it (the 6 designed stages did).
- Adaptive coverage: its std of omega* is often several times below the standard plan's (fewer
  points off the peak: the model-order spread sees less structure); in this reading 70-80 % of
  the preset runs are within 1 std, 90-100 % within 2, all within 3; on the 1000-grain packing
  80/90/100 %. On the 100-grain packing two runs are off: seed 8 at 16.7 std (3 design stages;
  error -17 Hz against a stated 2.4e-4, 1 Hz, where the standard's std was 1.8e-2), seed 2 at
  3.0.
- The packings (simulators/plant/packing): 1000 tungsten grains have a main mode the fits
  agree on (on the linear plant every run of every mode within 3 std of it); 100 grains hold
  8-45 exact modes under the main peak, and which of them is omega* is decided by a few
  percent of residue (errors of up to 150 Hz there are within the stated std of 3-30 %). Both
  have a flatter response than the presets, so their standard plan is short (19-20 s: long
  frequency lists) and the multisine's fixed 1.8-2.4 s (a probe record of 1 settle and 1
  period of 0.2 s, the measurement of 1 settle and 4 periods, each waiting for the period's
  sync, the level and the transfers) is 0.096 median and 0.106 max of it: the multisine's
  target (1/10, linear plant) is missed on the packings by up to 6 %; on the presets it takes
  0.035-0.066. Fewer periods would raise its std, which reaches the standard's in only 3-7 of
  10 preset runs and 4-6 of 10 on the packings as it is.
- Combined: the multisine, then an information criterion (app/combined_sweep.py,
  analysis/design.py): the Fisher-predicted std of |omega*| of the pole model fitted to every
  line, with each distorted band's lines (D/N > 10) counted at the noise sigma sqrt(D/N),
  against the larger of the same with every line at its noise and the standard plan's
  predicted one (the stepped noise predicted from the lines' at the stepped level); within 25
  % the multisine is the result. Otherwise design_stage picks the standard-grid points and
  measure cycles inside the distorted bands that restore it at the least predicted time, and
  the stepped sine measures them, with the grid across omega*'s peak (where the lines show no
  resonance to weigh: the whole standard grid of those bands). On the linear plant no band is
  distorted, so combined is the multisine. On the amplitude-dependent plant it takes 0.13-0.50
  of the standard's time on the presets and the 100-grain packing, 0.77-0.84 on the 1000-grain
  one (before this design: every grid point of every distorted band, 0.67-1.21). The distorted
  bands' lines are left out of the run file, and the adaptive plan's minimum density (its
  coarse pass) measured there: without it (the reading of 02:49 UTC), where every band was
  distorted (tungsten, the packing) the fit of the designed and peak points alone took another
  mode for omega* (tungsten seed 1: -1330 Hz, steel seed 0: +2120 Hz).
- The amplitude-dependent plant (softening 0.02) at the multisine's level (the drive at the
  shaker's 50 % limits: far above the stepped sine's 10 m/s^2 per line) distorts omega*'s band
  most and biases the multisine's omega* (the best linear approximation at that level). Its
  "error" is against the small-amplitude pole, while at the stepped sine's 10 m/s^2 the
  resonance has moved down already (the amplitude dependence itself), so the stepped points of
  the combined runs sit below that truth too; coverage there is not meaningful.
- The noise part (reading of 05:24 UTC; the notes above quote the 04:31 one, and the
  sessions are not bit-reproducible: stated-std figures move between readings, e.g. glass's
  adaptive coverage 70/90/100 % then, 50/60/80 % at 05:09, 80/80/100 % now). The standard
  plan's own noise part is a small share of its stated std: median 0.6-2.1 % on the presets
  and 3.9 % on the 100-grain packing, 14 % on the 1000-grain one (there up to all of it). At
  each run's own fit it still moves 3-96x between the seeds of one plant, because it is the
  noise given the fitted model: where the fit puts a second mode under omega*'s peak the two
  trade off (tungsten, a separate session: a mode at 3695-135i Hz beside omega* at 3630-146i
  gave 2.8e-4, fits with no mode within 400 Hz of omega* 0.9-1.1e-5). That ratio thus still
  compares models: adaptive 2.2-2.9 median on the presets, up to 74 (100-grain packing);
  multisine 0.87-1.23.
  At the standard run's model (every run of a plant and seed scored on one model: what the
  points and their noise give) the spread is gone: the multisine is 1.05-1.13 times the
  standard's (median per plant; 0.92-1.24 over all 50 runs), about sqrt(1490/1117) = 1.15,
  the standard's points against the multisine's excited lines at about the same noise each;
  the adaptive plan 1.59-1.74 (0.47-2.16). So within their time targets the standard's noise
  std is reached by the multisine in 3 of 50 runs (6 %) and by the adaptive plan in none (the
  six adaptive runs that reach it took 0.35-1.45 of the standard's time, each with 1-6 design
  stages); at each run's own model, in 17 and 5 of 50 (34 %, 10 %). Neither target is
  met under this reading. Per second the plans do gather more: the multisine 12.6 times the
  standard's information about omega* (median, 7.3-26.6), the adaptive plan 1.6 times
  (0.7-5.5), i.e. the multisine needs about 1.2-1.3 times its periods (and the adaptive plan about
  2.7 times its information, at 0.19-0.31 of the time now) to reach the standard's noise std.
  The adaptive plan is not asked for it: its target is the standard's stated std, it stops
  when its fit's stated std gets there, and its noise part is then a median 4 % of that
  target (0.1 %-14x; three runs stopped after 6 design stages). Asking it for the noise part
  would need the plan to stop on the predicted noise std instead of the fit's (its design
  calibrates the prediction up to the fit's std: analysis.design.design_stage, kappa): not
  measured here. The vague prior (every pole and residue known to within its size) lowers the
  standard's own figure by up to 46 % (100-grain packing; 0-27 % on the presets) where small
  modes near omega* are poorly pinned; it is the same for every run of a plant and seed.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", nargs="+",
                        default=["tungsten", "glass", "steel", "packing:tungsten:1000",
                                 "packing:tungsten:100"])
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
