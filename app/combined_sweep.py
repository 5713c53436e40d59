"""The combined mode: a multisine first, the stepped sine only where the multisine cannot be
trusted.

1. One multisine over the band (``app.multisine_sweep``) into ``<out>.stages/multisine.h5``.
2. The bands where its detection lines show nonlinear distortion well above the noise
   (``D/N > CONFIRM_RATIO``: there the best linear approximation of a drive spread over
   every line differs from the response to one line at the standard level) are measured
   again by the stepped sine on the standard grid (a :class:`~app.point_plan.PointPlan`
   run by the same runner into ``<out>.stages/stepped.h5``, resumable as any sweep).
3. The run file ``<out>``: the multisine's lines outside those bands and the stepped-sine
   points inside them, sorted by frequency (``mode`` = ``combined``, both parts and the
   bands in the run metadata); ``effmass analyze`` reads it like any run.

A weaker distortion (flagged, ``D/N`` under ``CONFIRM_RATIO``) is already in the lines' std
(``analysis.multisine``: the std of the best linear approximation) and is left to it.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from effmass.app.errors import StorageError
from effmass.app.multisine_sweep import MultisineOptions, measure_multisine
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.point_plan import PointPlan
from effmass.app.recording import sweep_to_file
from effmass.app.storage import layout
from effmass.app.storage.builder import RunHeader, write_complete_run
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample

MODE = "combined"
CONFIRM_RATIO = 10.0
"""Distortion-to-noise ratio at the detection lines above which a band is measured again by
the stepped sine."""


@dataclass(frozen=True)
class CombinedResult:
    """How a combined measurement ended: ``status`` "completed" (run file written) or that
    of its stepped-sine part ("aborted": resume with the same call)."""

    status: str
    path: Path | None
    sweep_s: float
    multisine_lines: int
    stepped_points: int
    confirmed_bands_hz: tuple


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
    if not ms_path.exists():
        t0 = rig.clock.now()
        measure_multisine(rig, ms_path, grid, settings, options or MultisineOptions(),
                          sample=sample, load=load,
                          cup_mass=cup_mass, calibrations=calibrations, metadata=metadata)
        spent["multisine_s"] = rig.clock.now() - t0
        timing.write_text(json.dumps(spent))
    ms = read_run(ms_path)
    meta = ms.run["metadata"]
    bands = confirm_bands(meta["distortion_band_edges_hz"], meta["distortion_to_noise"])
    grid_hz = np.sort(grid.frequencies())
    stepped_f = grid_hz[in_bands(grid_hz, bands)]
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
            summary = sweep_to_file(rig, writer, plan, settings, cup_mass=cup_mass,
                                    start_index=start, calibrations=calibrations,
                                    metadata={**dict(metadata or {}), "mode": MODE,
                                              "stage": "stepped"},
                                    progress=progress, execute=execute)
            spent["stepped_s"] = spent.get("stepped_s", 0.0) + rig.clock.now() - t0
            timing.write_text(json.dumps(spent))
            if summary.status != "completed":
                return CombinedResult(summary.status, None, sum(spent.values()), ms.completed_points,
                                      summary.n_points, tuple(bands))
        else:
            writer.close("completed")
        stepped = read_run(st_path)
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
              "confirm_ratio": CONFIRM_RATIO, "multisine_lines": int(np.count_nonzero(keep)),
              "stepped_points": 0 if stepped is None else stepped.completed_points,
              "multisine": {k: meta[k] for k in ("distortion_band_edges_hz", "distortion_to_noise",
                                                 "distortion_flagged", "drive_vpp", "crest_factor",
                                                 "periods", "settle_periods")}}
    header = RunHeader(
        run_id=str(ms.run.get("run_id", "")), frequencies_hz=points[layout.FREQUENCY.path],
        plan={**dataclasses.asdict(grid), "mode": MODE}, settings=dict(ms.settings),
        level_kind=settings.level_kind, instruments=dict(ms.instruments),
        metadata={**dict(metadata or {}), **design}, records=list(ms.calibrations))
    write_complete_run(out, header, sample, load, points)
    return CombinedResult("completed", out, sweep_s, int(np.count_nonzero(keep)),
                          design["stepped_points"], tuple(bands))
