"""The combined mode: a multisine first, the stepped sine only where the multisine's
information about ``omega*`` is lost to nonlinear distortion.

1. One multisine over the band (``app.multisine_sweep``) into ``<out>.stages/multisine.h5``.
2. The bands where its detection lines show nonlinear distortion well above the noise
   (``D/N > CONFIRM_RATIO``: there the best linear approximation of a drive spread over
   every line differs from the response to one line at the standard level) are not trusted.
   What that costs is an information criterion (``analysis.design``, the Fisher information
   of the pole model fitted to every line): the predicted ``std|omega*| / |omega*|`` of the
   trusted lines against that of all of them (as if the plant were linear). Within
   ``1 + INFORMATION_LOSS`` of it, the multisine is the result (the distorted bands hold
   little about ``omega*``). Otherwise :func:`analysis.design.design_stage` chooses the
   standard-grid points inside the distorted bands, and their measure cycles, that restore
   that uncertainty at the least predicted sweep time (the noise of a stepped point predicted
   from the lines' noise at the stepped sine's level, :func:`stepped_noise`), with the grid
   across ``omega*``'s peak where that is distorted (``app.adaptive_sweep.peak_window``) and
   the adaptive plan's minimum density in the distorted bands (their lines are left out),
   measured by the
   stepped sine (a :class:`~app.point_plan.PointPlan` run by the same runner into
   ``<out>.stages/stepped.h5``, resumable as any sweep). Without a fit of the lines (no
   resonance found) the distorted bands are measured on the whole standard grid.
3. The run file ``<out>``: the multisine's lines outside the distorted bands (all of them when
   no stepped sine was needed) and the stepped-sine points, sorted by frequency (``mode`` =
   ``combined``, both parts, the bands and the criterion's figures in the run metadata);
   ``effmass analyze`` reads it like any run.

A weaker distortion (flagged, ``D/N`` under ``CONFIRM_RATIO``) is already in the lines' std
(``analysis.multisine``: the std of the best linear approximation) and is left to it.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from effmass.analysis.design import (
    design_stage,
    noise_at,
    noise_density,
    pole_model,
    predicted_covariance,
    relative_std,
)
from effmass.analysis.errors import AnalysisError
from effmass.analysis.pole_fit import fit_poles
from effmass.app.adaptive_sweep import AdaptiveOptions, coarse_frequencies, peak_window, point_cost_s
from effmass.app.errors import StorageError
from effmass.app.multisine_sweep import MultisineOptions, measure_multisine
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.point_plan import PointPlan
from effmass.app.recording import sweep_to_file
from effmass.app.spectra import spectrum_of
from effmass.app.storage import layout
from effmass.app.storage.builder import RunHeader, write_complete_run
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample

MODE = "combined"
CONFIRM_RATIO = 10.0
"""Distortion-to-noise ratio at the detection lines above which a band is measured again by
the stepped sine."""
INFORMATION_LOSS = 0.25
"""Relative rise of the predicted std of ``|omega*|`` that the distorted bands' lines may cost
before the stepped sine measures there."""
COARSE_EVERY = AdaptiveOptions.coarse_every
"""Stride of the minimum density in the distorted bands (the adaptive plan's coarse pass)."""
PRIOR_REL = 1.0
"""Vague prior of the information criterion (``analysis.design.predicted_covariance``): every
pole and residue known to within its own size, so a band whose lines cannot be used leaves the
prediction finite (and large) instead of singular."""
DESIGN_CYCLES = (10.0, 20.0, 40.0)
"""Measure cycles the stepped-sine design may choose from."""


@dataclass(frozen=True)
class CombinedResult:
    """How a combined measurement ended: ``status`` "completed" (run file written) or that
    of its multisine or stepped-sine part ("aborted": resume with the same call)."""

    status: str
    path: Path | None
    sweep_s: float
    multisine_lines: int
    stepped_points: int
    confirmed_bands_hz: tuple
    decision: dict


def confirm_bands(edges_hz, ratio, threshold: float = CONFIRM_RATIO) -> list[tuple[float, float]]:
    """The bands ``(lo, hi)`` whose distortion-to-noise ratio exceeds ``threshold``."""
    return [(float(lo), float(hi)) for lo, hi, r in zip(edges_hz[:-1], edges_hz[1:], ratio)
            if r is not None and np.isfinite(r) and r > threshold]


def in_bands(f_hz, bands) -> np.ndarray:
    f = np.asarray(f_hz, float)
    inside = np.zeros(f.shape, bool)
    for lo, hi in bands:
        inside |= (f >= lo) & (f < hi)
    return inside


def stepped_noise(lines, settings: SweepSettings):
    """The noise std (kg) a stepped-sine point would have at each multisine line, for a
    record as long as the multisine's: the lines' noise std times the ratio of their
    acceleration to the stepped sine's level (sensor noise of a fixed density; the stepped
    sine's scope range, fitted to one line, only lowers it further)."""
    w = 2 * np.pi * lines.f_hz
    level = (settings.level_value if settings.level_kind == "acceleration"
             else settings.level_value * w**2)
    return lines.mass_std * np.abs(0.5 * (lines.accel1 + lines.accel2)) / level


def line_sigma(lines, bands, ratio) -> np.ndarray:
    """The lines' std (kg) as information about the small-amplitude M: inside a distorted
    band the distortion counts as noise of its level, ``sigma sqrt(D/N)``."""
    sigma = np.array(lines.mass_std, float)
    edges = lines.run["metadata"]["distortion_band_edges_hz"]
    for lo, hi, r in zip(edges[:-1], edges[1:], ratio):
        if (float(lo), float(hi)) in bands:
            sigma[in_bands(lines.f_hz, [(lo, hi)])] *= np.sqrt(r)
    return sigma


def choose_stepped(lines, bands, grid_hz, settings: SweepSettings,
                   record_s: float) -> tuple[np.ndarray, float, dict]:
    """Where (Hz) and with how many measure cycles the stepped sine measures after the
    multisine ``lines`` (RunData), and the figures of that decision (module docstring)."""
    inside = grid_hz[in_bands(grid_hz, bands)]
    if not bands:
        return inside, settings.measure_cycles, {"rule": "no band distorted"}
    # A fit of every line (the same fit_poles as effmass analyze) gives the model whose
    # information is weighed; its error from the distortion moves the design, not the rule.
    try:
        fit = fit_poles(spectrum_of(lines))
    except AnalysisError:
        return inside, settings.measure_cycles, {
            "rule": "no resonance in the lines: the distorted bands on the standard grid"}
    model = pole_model(fit, (grid_hz[0], grid_hz[-1]))
    w, sigma = 2 * np.pi * lines.f_hz, lines.mass_std
    trusted = line_sigma(lines, bands, lines.run["metadata"]["distortion_to_noise"])
    sigma0 = float(np.median(sigma)) if lines.sample.get("static_mass_kg") else None
    star = model.star_index
    linear = relative_std(model, predicted_covariance(model, w, sigma, sigma0, PRIOR_REL), star)
    kept = relative_std(model, predicted_covariance(model, w, trusted, sigma0, PRIOR_REL), star)
    record = np.full(lines.f_hz.size, record_s)
    noise = (lines.f_hz, stepped_noise(lines, settings), record)
    nu_f, nu = noise_density(*noise)
    grid_sigma = np.sqrt(noise_at(grid_hz, nu_f, nu) * grid_hz / settings.measure_cycles)
    standard = relative_std(model, predicted_covariance(model, 2 * np.pi * grid_hz, grid_sigma,
                                                        sigma0, PRIOR_REL), star)
    # The multisine's own uncertainty, or the standard plan's where the stepped sine could
    # not reach the multisine's in the standard plan's time.
    target = (1 + INFORMATION_LOSS) * max(linear, standard)
    figures = {"predicted_rel_std_all_lines": linear, "predicted_rel_std_trusted": kept,
               "predicted_rel_std_standard_plan": standard, "target_rel_std": target}
    if kept <= target:
        return inside[:0], settings.measure_cycles, {
            **figures, "rule": "the distorted bands hold little about omega*: the multisine"}
    step = float(np.median(np.diff(grid_hz))) if grid_hz.size > 1 else 1.0
    # At most what the standard grid of the distorted bands would cost.
    budget = float(np.sum(point_cost_s(inside, settings.measure_cycles, settings, step)))
    design = design_stage(
        model, lines.f_hz, trusted, record, inside,
        lambda f, m: point_cost_s(f, m, settings, step), cycle_options=DESIGN_CYCLES,
        budget_s=budget, target_rel_std=target, static_mass_sigma=sigma0, noise=noise,
        prior_rel=PRIOR_REL)
    # The grid across omega*'s peak where it lies in a distorted band, as the adaptive plan's
    # peak stage: a few points of high information alone let the model-order check miss
    # the structure under the peak (a std of omega* far too small).
    peak = np.intersect1d(peak_window(grid_hz, fit.omega_star / (2 * np.pi)), inside)
    # The distorted bands' lines are left out of the run file: the adaptive plan's minimum
    # density takes their place there, so no mode in them is missed entirely (a fit of the
    # designed points alone took another mode for omega* where every band was distorted).
    floor = np.intersect1d(coarse_frequencies(grid_hz, COARSE_EVERY), inside)
    return np.union1d(np.union1d(design.f_hz, peak), floor), design.measure_cycles, {
        **figures, "predicted_rel_std_after": design.rel_std_after,
        "predicted_stepped_s": design.cost_s, "designed_points": int(design.f_hz.size),
        "peak_points": int(peak.size), "minimum_density_points": int(floor.size),
        "rule": "stepped sine where the information about omega* is lost"}


def measure_combined(rig, out, grid: FrequencyPlan, settings: SweepSettings, *,
                     sample: Sample, load: LoadState = LoadState(), cup_mass=0.0,
                     calibrations=(), metadata=None, options: MultisineOptions | None = None,
                     progress=None, execute=None) -> CombinedResult:
    """Multisine, then the stepped sine in the distorted bands (module docstring).

    Raises
    ------
    StorageError
        ``out`` exists already.
    """
    out = Path(out)
    if out.exists():
        raise StorageError(f"{out} exists already; give a new file name")
    folder = out.with_name(out.name + ".stages")
    folder.mkdir(parents=True, exist_ok=True)
    ms_path, st_path, timing = folder / "multisine.h5", folder / "stepped.h5", folder / "time.json"
    spent = json.loads(timing.read_text()) if timing.is_file() else {}
    ms = read_run(ms_path) if ms_path.exists() else None
    if ms is not None and ms.status != "completed":
        # An aborted multisine is kept aside, not taken for the stage: measured again.
        ms_path.replace(folder / "multisine.aborted.h5")
        ms = None
    if ms is None:
        t0 = rig.clock.now()
        result = measure_multisine(rig, ms_path, grid, settings, options or MultisineOptions(),
                                   sample=sample, load=load, cup_mass=cup_mass,
                                   calibrations=calibrations,
                                   metadata={**dict(metadata or {}), "stage": "multisine"},
                                   progress=progress, execute=execute)
        if result.status != "completed":
            return CombinedResult(result.status, None, rig.clock.now() - t0, result.n_lines, 0,
                                  (), {})
        spent["multisine_s"] = rig.clock.now() - t0
        timing.write_text(json.dumps(spent))
        ms = read_run(ms_path)
    meta = ms.run["metadata"]
    bands = confirm_bands(meta["distortion_band_edges_hz"], meta["distortion_to_noise"])
    grid_hz = np.sort(grid.frequencies())
    record_s = meta["periods"] / meta["f0_hz"]
    if st_path.exists():          # a resumed run: the stepped sine it had chosen
        stored = read_run(st_path)
        stepped_f = np.asarray(stored.plan["frequencies_hz"], float)
        cycles = float(stored.settings["measure_cycles"])
        decision = stored.run["metadata"]["decision"]
    else:
        stepped_f, cycles, decision = choose_stepped(ms, bands, grid_hz, settings, record_s)
    stepped = None
    if stepped_f.size:
        t0 = rig.clock.now()
        plan = PointPlan(tuple(float(x) for x in stepped_f))
        if st_path.exists():
            writer = RunFileWriter.resume(st_path, plan.frequencies())
            start = writer.resume_index
        else:
            writer = RunFileWriter(st_path, sample, load, calibrations=calibrations)
            start = 0
        if start < plan.n_points:
            summary = sweep_to_file(rig, writer, plan, replace(settings, measure_cycles=cycles),
                                    cup_mass=cup_mass, start_index=start,
                                    calibrations=calibrations,
                                    metadata={**dict(metadata or {}), "mode": MODE,
                                              "stage": "stepped", "decision": decision},
                                    progress=progress, execute=execute)
            spent["stepped_s"] = spent.get("stepped_s", 0.0) + rig.clock.now() - t0
            timing.write_text(json.dumps(spent))
            if summary.status != "completed":
                return CombinedResult(summary.status, None, sum(spent.values()), ms.completed_points,
                                      summary.n_points, tuple(bands), decision)
        else:
            writer.close("completed")
        stepped = read_run(st_path)
    else:
        bands = []                # the multisine is the result: every line kept
    keep = ~in_bands(ms.f_hz, bands)
    parts = [(ms, keep)] + ([(stepped, np.ones(stepped.completed_points, bool))]
                            if stepped is not None else [])
    f = np.concatenate([run.f_hz[sel] for run, sel in parts])
    order = np.argsort(f, kind="stable")
    points = {}
    for field, attr in ((layout.FREQUENCY, "f_hz"), (layout.M_STD, "mass_std"),
                        (layout.TIME, "time_s"), (layout.FORCE, "force"),
                        (layout.ACCEL1, "accel1"), (layout.ACCEL2, "accel2"),
                        (layout.DRIVE, "drive")):
        points[field.path] = np.concatenate([getattr(run, attr)[sel] for run, sel in parts])[order]
    mass = np.concatenate([run.mass[sel] for run, sel in parts])[order]
    points[layout.M1.path], points[layout.M2.path] = mass.real, mass.imag
    for name in ms.quality:
        points[f"{layout.QUALITY}/{name}"] = np.concatenate(
            [run.quality[name][sel] for run, sel in parts])[order]
    sweep_s = float(sum(spent.values()))
    design = {"mode": MODE, "sweep_time_s": sweep_s, "confirmed_bands_hz": bands,
              "decision": decision, "stepped_measure_cycles": cycles,
              "confirm_ratio": CONFIRM_RATIO, "multisine_lines": int(np.count_nonzero(keep)),
              "stepped_points": 0 if stepped is None else stepped.completed_points,
              "multisine": {k: meta.get(k) for k in (
                  "distortion_band_edges_hz", "distortion_to_noise", "distortion_flagged",
                  "drive_vpp", "crest_factor", "periods", "settle_periods", "target_rel_std",
                  "achieved_rel_std", "target_stop")}}
    header = RunHeader(
        run_id=str(ms.run.get("run_id", "")), frequencies_hz=points[layout.FREQUENCY.path],
        plan={**dataclasses.asdict(grid), "mode": MODE}, settings=dict(ms.settings),
        level_kind=settings.level_kind, instruments=dict(ms.instruments),
        metadata={**dict(metadata or {}), **design}, records=list(ms.calibrations))
    write_complete_run(out, header, sample, load, points)
    return CombinedResult("completed", out, sweep_s, int(np.count_nonzero(keep)),
                          design["stepped_points"], tuple(bands), decision)
