"""The adaptive stepped sine: a coarse pass, a fit, then the points that shrink var(omega*)
fastest per second of sweep, until a target uncertainty or a time budget.

Every stage is a :class:`~app.point_plan.PointPlan` executed by the same runner into its own
run file (``<out>.stages/stage_XX.h5``), so pause, abort, crash safety and resume are those of
any sweep; a crash resumes the stage it hit and then designs on. What each stage measures is
decided from the stages before it (pure functions of the stored points), so a resumed
adaptive sweep takes the decisions it would have taken. When it ends, the points of every
stage go, sorted by frequency, into the run file ``<out>`` (the non-uniform grid as
such, same layout, ``mode`` and the achieved uncertainty in the run metadata), which
``effmass analyze`` reads like any other.

Stages (``metadata["stage"]`` of each stage file):

1. ``coarse``: the minimum point density everywhere (:func:`coarse_frequencies`: every
   ``coarse_every``-th point of the standard grid where that finds the modes, a log spacing
   below; from the top down), so no mode the standard plan would resolve is missed entirely;
2. ``peak``: the standard grid across the main peak of the coarse fit's ``omega*``
   (``|f - Re f*| <= PEAK_WIDTHS |Im f*|``, at most ``PEAK_POINTS`` of it): the model-order
   check of the analysis (``analysis.poles._order_spread``) sees the structure under the
   peak only at that density, and without it the fit's std of ``omega*`` can be too small
   (docs/bench/modes.md);
3. ``design``: :func:`analysis.design.design_stage` on the fit of everything measured
   (the same ``fit_poles`` as ``effmass analyze``), its secondary modes' weights bounded
   against ``omega*``'s (:func:`star_led`), with the per-point cost of
   :func:`point_cost_s` (the instrument timing of ``app.blocks``), until the fit's own
   ``std|omega*| / |omega*|`` reaches the target or the budget is spent;
4. ``fill``: the final check: every measured point must be explained by the fitted model
   within its noise (``|remainder| / sigma`` below :func:`z_limit`); the standard-grid
   points around the ones that are not are measured, and the fit repeated.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from effmass.analysis.design import (
    SECONDARY_WEIGHT,
    Design,
    PoleModel,
    design_stage,
    pole_model,
    predicted_covariance,
    relative_std,
)
from effmass.analysis.errors import AnalysisError
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.spectrum import Spectrum
from effmass.app.blocks import BLOCK_OVERHEAD_S, DWELL_MARGIN, MAX_BLOCK_POINTS, MAX_SPAN, STEP_OVERHEAD_S
from effmass.app.errors import PlanError, StorageError
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.point_plan import PointPlan
from effmass.app.recording import sweep_to_file
from effmass.app.spectra import spectrum_of
from effmass.app.storage import layout
from effmass.app.storage.builder import RunHeader, write_complete_run
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample

MODE = "adaptive"
STAGE_GLOB = "stage_*.h5"
PEAK_WIDTHS = 2.0
"""Half-widths ``|Im f*|`` on each side of ``Re f*`` that the peak stage measures densely."""
PEAK_POINTS = 30
"""Grid points across the peak stage's window at most (every k-th grid point of a broad
peak's window: 15 across its half-power width are as many as the model-order check needs)."""
FALSE_ALARM = 0.01
"""Probability that noise alone fails the final check somewhere in a sweep."""
BROADEST_XI_S = 2.2e-5
"""Damping parameter of the most damped of the paper's materials (tungsten powder), s: a mode
at ``f`` has the half-power width ``xi f^2`` (paper Eq. quadratic) or less."""
SHARPEST_XI_S = 1.2e-5
"""Damping parameter of the least damped of the paper's materials (steel), s."""
COARSE_RATIO = 1.5
"""Frequency ratio of neighbouring coarse points where the coarse stride resolves no mode."""
SECONDARY_SHARE = SECONDARY_WEIGHT
"""Largest share of the design objective the secondary modes together may hold against
``omega*``'s, at the points measured (:func:`star_led`)."""


@dataclass(frozen=True)
class AdaptiveOptions:
    """How an adaptive sweep chooses its points.

    Parameters
    ----------
    target_rel_std : float
        Stop once the fit's ``std|omega*| / |omega*|`` is at or below it (0: the budget
        alone ends the sweep).
    time_budget_s : float or None
        Most sweep time (instrument clock) the designed stages may take, s; None: the
        predicted time of the standard plan on the grid (:func:`point_cost_s`, scaled by
        the coarse pass's clock time over its prediction; then a target is needed). The
        final check's fill-in may go beyond it.
    coarse_every : int
        The coarse pass takes every ``coarse_every``-th standard grid point from 1.9 kHz up
        (80 Hz on the 10 Hz grid by default: a point within the half-power width of every
        mode of the paper's damping laws there), a log spacing below; see
        :func:`coarse_frequencies`.
    coarse_cycles : float or None
        Measure cycles of the coarse pass (None: those of the settings).
    cycle_options : tuple of float
        Measure cycles a designed stage may use.
    max_stages : int
        Designed stages at most (the fill stages come on top).
    stage_share : float
        Largest share of the remaining budget one designed stage may take (the fit after it
        corrects the coarse model before the rest is spent).
    max_fill_rounds : int
        Fill stages of the final check at most.
    fill_neighbours : int
        Grid points on each side of an unexplained point that a fill stage measures.
    """

    target_rel_std: float = 0.0
    time_budget_s: float | None = None
    coarse_every: int = 8
    coarse_cycles: float | None = None
    cycle_options: tuple = (10.0, 20.0, 40.0, 80.0)
    max_stages: int = 6
    stage_share: float = 0.1
    max_fill_rounds: int = 1
    fill_neighbours: int = 1

    def __post_init__(self):
        if not (isinstance(self.target_rel_std, int | float) and 0 <= self.target_rel_std < 1):
            raise PlanError(f"target uncertainty {self.target_rel_std!r} must be a relative "
                            "std of |omega*| between 0 and 1 (e.g. 0.002 for 0.2 %)")
        budget = self.time_budget_s
        if budget is not None and not (isinstance(budget, int | float) and budget > 0
                                       and math.isfinite(budget)):
            raise PlanError(f"time budget {budget!r} s must be a positive number of seconds")
        if self.target_rel_std == 0 and budget is None:
            raise PlanError("an adaptive sweep needs a target uncertainty "
                            "(--target-uncertainty) or a time budget (--time-budget-s)")
        if not (isinstance(self.coarse_every, int) and self.coarse_every >= 1):
            raise PlanError(f"coarse_every = {self.coarse_every!r} must be a whole number >= 1")
        if not self.cycle_options or min(self.cycle_options) <= 0:
            raise PlanError("cycle_options must list positive measure cycles")


@dataclass(frozen=True)
class StageRecord:
    """One stage as stored: its file, role and dwell, and the clock time it took."""

    path: Path
    role: str
    measure_cycles: float
    sweep_s: float
    status: str
    n_points: int


@dataclass(frozen=True)
class AdaptiveResult:
    """How an adaptive sweep ended.

    ``status``: "completed" (run file written), "aborted" (the stages stay for a resume);
    ``reason`` says why it stopped designing (target, budget, no gain, ...);
    ``rel_std``: the final fit's ``std|omega*| / |omega*|`` (NaN without a fit);
    ``sweep_s``: clock time of all stages, s; ``check``: the final check's verdict.
    """

    status: str
    reason: str
    n_points: int
    sweep_s: float
    rel_std: float
    f_star_hz: float
    stages: tuple
    check: str
    path: Path | None


REQUEST_FILE = "adaptive.json"


def save_request(folder: Path, grid: FrequencyPlan, settings: SweepSettings,
                 options: AdaptiveOptions) -> None:
    """Store what an adaptive sweep was asked for beside its stages (for a resume)."""
    folder.mkdir(parents=True, exist_ok=True)
    data = {"mode": MODE, "grid": dataclasses.asdict(grid),
            "settings": dataclasses.asdict(settings), "options": dataclasses.asdict(options)}
    (folder / REQUEST_FILE).write_text(json.dumps(data, indent=1))


def load_request(folder: Path) -> tuple[FrequencyPlan, SweepSettings, AdaptiveOptions]:
    """The grid, settings and options an interrupted adaptive sweep was started with.

    Raises
    ------
    StorageError
        No adaptive sweep was started there.
    """
    path = Path(folder) / REQUEST_FILE
    if not path.is_file():
        raise StorageError(f"{folder} holds no interrupted adaptive sweep ({REQUEST_FILE} is "
                           "missing); start a new one without --resume")
    data = json.loads(path.read_text())
    options = dict(data["options"])
    options["cycle_options"] = tuple(options["cycle_options"])
    return (FrequencyPlan(**data["grid"]), SweepSettings(**data["settings"]),
            AdaptiveOptions(**options))


def stage_folder(out: Path) -> Path:
    """Where an adaptive sweep keeps its stage run files: ``<out>.stages``."""
    out = Path(out)
    return out.with_name(out.name + ".stages")


def coarse_frequencies(grid_hz, every: int, ratio: float = COARSE_RATIO,
                       xi_s: float = BROADEST_XI_S) -> np.ndarray:
    """The minimum-density subset of a grid, ascending.

    From ``f_r = sqrt(every step / xi_s)`` up, every ``every``-th grid point counted down
    from the highest: a point within the half-power width ``xi f^2`` of every mode as
    broad as the most damped material's, or within two of the sharpest's. (A wider stride
    where the modes are broad saves no time: neighbours further apart in gain share fewer
    frequency lists and need the level found again; measured in docs/bench/modes.md.)
    Below ``f_r`` that stride resolves no mode at any damping, and each point there costs a
    record on its own (its neighbours are too far apart in ratio for a frequency list) with
    the level found again: a mode of modal mass ``m`` between two points ``df`` apart shows
    only in how ``M`` moves between them (about ``m f / df``), so the points are spaced by a
    constant ``ratio`` (the first grid point at or beyond it), which leaves the same least
    visible ``m`` at every frequency, down to the lowest grid point.
    """
    f = np.unique(np.asarray(grid_hz, float))
    step = float(np.median(np.diff(f))) if f.size > 1 else 1.0
    split = math.sqrt(every * step / xi_s)
    chosen = [float(x) for x in f[::-1][::every] if x >= split]
    below = f[f < (chosen[-1] if chosen else np.inf)]
    while below.size:
        nxt = below[below <= (chosen[-1] if chosen else np.inf) / ratio]
        chosen.append(float(nxt[-1] if nxt.size else below[0]))
        below = below[below < chosen[-1]]
    return np.array(chosen[::-1], float)


def peak_window(grid_hz, f_star_hz: complex) -> np.ndarray:
    """The grid points across the main peak of a pole ``f_star_hz`` (Hz): within
    ``PEAK_WIDTHS`` half-widths of ``Re f*``, every k-th so that ``PEAK_POINTS`` at most. The
    half-width is ``|Im f*|``, or that of the least damped material's law
    (``SHARPEST_XI_S (Re f*)^2 / 2``) if wider: a fit of distorted lines can put a pole far
    sharper than any mode there."""
    grid = np.sort(np.asarray(grid_hz, float))
    half = max(abs(f_star_hz.imag), 0.5 * SHARPEST_XI_S * f_star_hz.real**2)
    window = grid[np.abs(grid - f_star_hz.real) <= PEAK_WIDTHS * half]
    return window[::max(1, math.ceil(window.size / PEAK_POINTS))]


def point_cost_s(f_hz, measure_cycles: float, settings: SweepSettings, grid_step_hz: float):
    """Predicted sweep time of one point, s: settle and record with the block dwell margin,
    plus its share of the instrument overhead (``app.blocks``): a block's overhead shared by
    the grid points one block can span at ``f`` in block acquisition, a step's own in
    per-step acquisition."""
    f = np.asarray(f_hz, float)
    physics = (np.asarray(settings.settle_s(f), float) + float(measure_cycles) / f) * (1 + DWELL_MARGIN)
    if settings.acquisition == "block":
        shared = np.clip((MAX_SPAN - 1) * f / grid_step_hz, 1, MAX_BLOCK_POINTS)
        return physics + BLOCK_OVERHEAD_S / shared
    return physics + STEP_OVERHEAD_S


def star_led(model: PoleModel, covariance, share: float = SECONDARY_SHARE) -> PoleModel:
    """The design model with the secondary modes' weights scaled down, all by one factor,
    until their weighted relative variances at ``covariance`` sum to at most ``share`` times
    ``omega*``'s.

    The target of the adaptive plan is ``omega*``'s std. A fixed weight per secondary mode
    lets the worst determined of them hold the objective: a broad mode near the band's top,
    or one of the many modes of a packing, known to within 50-180 % against ``omega*``'s
    0.05 % (a packing of 1000 grains, docs/bench/modes.md) outweighs it a hundred thousand
    times, and the design then spends its stage there and predicts 1 % off ``omega*``'s std.
    """
    weights = np.array(model.weights, float)
    star = model.star_index
    var = np.array([relative_std(model, covariance, n) ** 2 if w > 0 else 0.0
                    for n, w in enumerate(weights)])
    others = np.arange(weights.size) != star
    held = float(np.sum(weights[others] * var[others]))
    limit = share * weights[star] * var[star]
    if held > limit:
        weights[others] *= limit / held
    return replace(model, weights=weights)


def z_limit(n_points: int, false_alarm: float = FALSE_ALARM) -> float:
    """``|remainder| / sigma`` that noise alone exceeds at one of ``n_points`` with
    probability ``false_alarm``: for complex Gaussian noise ``P(|z| > t) = exp(-t^2)``, so
    ``t = sqrt(ln(n / false_alarm))``."""
    return float(np.sqrt(np.log(max(n_points, 1) / false_alarm)))


@dataclass(frozen=True)
class Measured:
    """Every point of the stages so far (sorted by frequency) as the analysis takes it."""

    f_hz: np.ndarray
    mass: np.ndarray
    mass_std: np.ndarray
    record_s: np.ndarray
    drive_vpp: np.ndarray
    runs: tuple


def gather(runs, settings_of: Callable) -> Measured:
    """The points of ``runs`` (RunData) merged and sorted by frequency; ``settings_of(run)``
    gives the settings a stage was measured with (its record lengths)."""
    f, mass, std, rec, drive = [], [], [], [], []
    for run in runs:
        s = settings_of(run)
        f.append(run.f_hz)
        mass.append(run.mass)
        std.append(run.mass_std)
        rec.append(np.asarray(s.measure_s(run.f_hz), float))
        drive.append(run.quality["drive_vpp"])
    f = np.concatenate(f)
    order = np.argsort(f, kind="stable")
    return Measured(f[order], np.concatenate(mass)[order], np.concatenate(std)[order],
                    np.concatenate(rec)[order], np.concatenate(drive)[order], tuple(runs))


def fit_measured(measured: Measured, static_mass_kg, source: str):
    """The pole fit of everything measured: ``fit_poles`` of the merged spectrum (the
    analysis ``effmass analyze`` runs); None if it finds no resonance."""
    spectrum = Spectrum(measured.f_hz, measured.mass, mass_std=measured.mass_std,
                        static_mass_kg=static_mass_kg, source=source)
    try:
        return fit_poles(spectrum)
    except AnalysisError:
        return None


def rel_std_of(fit) -> float:
    return float("nan") if fit is None else fit.abs_omega_star_std / fit.abs_omega_star


def unexplained(fit, measured: Measured) -> np.ndarray:
    """Frequencies (Hz) of the points the fit does not explain within their noise.

    The noise is each point's ``mass_std`` times ``sqrt(chi2_reduced)`` when the fit leaves
    more than the stated noise everywhere (the many small modes no finite model holds, the
    transients of the sharp low modes): the check looks for the local misfit an unexpected
    mode leaves, which the standard plan's fit would not show either."""
    if fit is None:
        return measured.f_hz.copy()
    scale = np.sqrt(max(1.0, float(fit.chi2_reduced)))
    z = np.abs(fit.remainder) / (scale * np.interp(fit.f_hz, measured.f_hz, measured.mass_std))
    return np.asarray(fit.f_hz)[z > z_limit(measured.f_hz.size)]


def fill_frequencies(bad_hz, grid_hz, measured_hz, neighbours: int) -> np.ndarray:
    """Standard-grid points within ``neighbours`` grid steps of each unexplained point, not
    yet measured."""
    grid = np.unique(np.asarray(grid_hz, float))
    near = set()
    for f in np.asarray(bad_hz, float):
        k = int(np.argmin(np.abs(grid - f)))
        near.update(range(max(0, k - neighbours), min(grid.size, k + neighbours + 1)))
    fill = grid[sorted(near)]
    return fill[~np.isin(fill, np.asarray(measured_hz, float))]


class AdaptiveSweep:
    """An adaptive stepped sine on an opened rig, into ``out``.

    Parameters
    ----------
    rig : app.rig.Rig
        Its clock times the stages (virtual time on the fast simulated rig).
    out : path-like
        The run file to write at the end (its stages go to :func:`stage_folder`).
    grid : FrequencyPlan
        The standard grid the stages draw from (its band is the sweep's).
    settings : SweepSettings
        Per-step settings; each stage changes only the measure cycles and the first drive.
    options : AdaptiveOptions
    sample, load : Sample, LoadState
        What is in the cup (``sample.static_mass_kg`` is ``M0`` of the fits).
    cup_mass, calibrations, metadata, progress, execute
        As for :func:`app.recording.sweep_to_file`.
    """

    def __init__(self, rig, out, grid: FrequencyPlan, settings: SweepSettings,
                 options: AdaptiveOptions, *, sample: Sample, load: LoadState = LoadState(),
                 cup_mass=0.0, calibrations=(), metadata=None, progress=None, execute=None):
        self.rig = rig
        self.out = Path(out)
        self.folder = stage_folder(self.out)
        self.grid = grid
        self.grid_hz = np.sort(grid.frequencies())
        self.settings = settings
        self.options = options
        self.sample = sample
        self.load = load
        self.cup_mass = cup_mass
        self.calibrations = tuple(calibrations)
        self.metadata = dict(metadata or {})
        self.progress = progress
        self.execute = execute
        self.grid_step_hz = (float(np.median(np.diff(self.grid_hz)))
                             if self.grid_hz.size > 1 else 1.0)
        self.cost_scale = 1.0       # clock time over predicted time (set by the coarse pass)

    # -- stage files ----------------------------------------------------------------------
    def _stage_path(self, k: int) -> Path:
        return self.folder / f"stage_{k:02d}.h5"

    def _settings_of(self, run) -> SweepSettings:
        names = {f.name for f in dataclasses.fields(SweepSettings)}
        return SweepSettings(**{k: v for k, v in run.settings.items() if k in names})

    def _run_stage(self, k: int, frequencies, role: str, cycles: float, stages: list,
                   measured: Measured | None, note: dict) -> str:
        """Measure (or finish) stage ``k``; append its record; its status."""
        path = self._stage_path(k)
        timing = path.with_suffix(".json")
        before = json.loads(timing.read_text())["sweep_s"] if timing.is_file() else 0.0
        t0 = self.rig.clock.now()
        if path.exists():
            stored = read_run(path)
            if stored.status != "completed":
                plan = PointPlan(tuple(np.asarray(stored.plan["frequencies_hz"], float)))
                settings = self._settings_of(stored)
                writer = RunFileWriter.resume(path, plan.frequencies())
                summary = sweep_to_file(self.rig, writer, plan, settings,
                                        cup_mass=self.cup_mass, start_index=writer.resume_index,
                                        calibrations=self.calibrations,
                                        metadata=stored.run["metadata"],
                                        progress=self.progress, execute=self.execute)
                status = summary.status
            else:
                status = "completed"
            stored = read_run(path)
            role = stored.run["metadata"].get("stage", role)
            cycles = self._settings_of(stored).measure_cycles
        else:
            plan = PointPlan(tuple(float(x) for x in frequencies))
            drive = self.settings.initial_drive_vpp
            if measured is not None and measured.f_hz.size:
                near = int(np.argmin(np.abs(measured.f_hz - plan.frequencies_hz[0])))
                if np.isfinite(measured.drive_vpp[near]):
                    drive = float(min(measured.drive_vpp[near], self.settings.max_drive_vpp))
            settings = replace(self.settings, measure_cycles=float(cycles),
                               initial_drive_vpp=drive)
            self.folder.mkdir(parents=True, exist_ok=True)
            writer = RunFileWriter(path, self.sample, self.load, calibrations=self.calibrations)
            meta = {**self.metadata, "mode": MODE, "stage": role, "stage_index": k, **note}
            summary = sweep_to_file(self.rig, writer, plan, settings, cup_mass=self.cup_mass,
                                    calibrations=self.calibrations, metadata=meta,
                                    progress=self.progress, execute=self.execute)
            status = summary.status
            stored = read_run(path)
        sweep_s = before + self.rig.clock.now() - t0
        # The clock time of a stage, for the budget of a resumed sweep (a crash loses the
        # time of the interrupted part since its last call).
        timing.write_text(json.dumps({"sweep_s": sweep_s}))
        stages.append(StageRecord(path, role, float(cycles), sweep_s, status,
                                  stored.completed_points))
        return status

    def _existing(self) -> int:
        return len(sorted(self.folder.glob(STAGE_GLOB))) if self.folder.is_dir() else 0

    def _measured(self, stages) -> Measured:
        return gather([read_run(s.path) for s in stages], self._settings_of)

    # -- the sweep -------------------------------------------------------------------------
    def run(self) -> AdaptiveResult:
        """Measure stage after stage, then write the run file (see the module docstring).

        Returns
        -------
        AdaptiveResult
            "aborted" if a stage was aborted (no run file yet: resume with the same call).

        Raises
        ------
        StorageError
            ``out`` exists already.
        InstrumentError, EffmassError
            From a stage's sweep (its points are on disk; resume with the same call).
        """
        if self.out.exists():
            raise StorageError(f"{self.out} exists already; give a new file name")
        opts = self.options
        existing = self._existing()
        if not existing:
            save_request(self.folder, self.grid, self.settings, self.options)
        stages: list[StageRecord] = []
        m0 = self.sample.static_mass_kg
        source = str(self.out)

        def spent() -> float:
            return sum(s.sweep_s for s in stages)

        def stage(frequencies, role, cycles, measured, note) -> str:
            k = len(stages)
            if k >= existing and len(frequencies) == 0:
                return "empty"
            return self._run_stage(k, frequencies, role, cycles, stages, measured, note)

        # From the top down: the level is found first where a record lasts a millisecond,
        # not a tenth of a second per try at the lowest frequency, and the drive carried down
        # (docs/bench/modes_coarse.md: a second less on tungsten).
        coarse = coarse_frequencies(self.grid_hz, opts.coarse_every)[::-1]
        cycles0 = opts.coarse_cycles or self.settings.measure_cycles
        if stage(coarse, "coarse", cycles0, None, {}) != "completed":
            return self._aborted(stages)
        # The timing model leaves out the level control's and the settle check's records
        # again (a few times the model on the simulated rig's realistic timing): the coarse
        # pass's own clock time scales every later prediction.
        self.cost_scale = max(1.0, stages[0].sweep_s / float(np.sum(
            point_cost_s(coarse, cycles0, self.settings, self.grid_step_hz))))
        if opts.time_budget_s is None:
            budget = self.cost_scale * float(np.sum(point_cost_s(
                self.grid_hz, self.settings.measure_cycles, self.settings, self.grid_step_hz)))
        else:
            budget = float(opts.time_budget_s)
        measured = self._measured(stages)
        fit = fit_measured(measured, m0, source)
        if fit is not None:
            f_star = fit.omega_star / (2 * np.pi)
            window = peak_window(self.grid_hz, f_star)
            peak = window[~np.isin(window, measured.f_hz)]
            if stage(peak, "peak", self.settings.measure_cycles, measured, {}) not in (
                    "completed", "empty"):
                return self._aborted(stages)
            measured = self._measured(stages)
            fit = fit_measured(measured, m0, source)
        reason = "the design found no further gain"
        for _ in range(opts.max_stages):
            rel = rel_std_of(fit)
            if fit is not None and rel <= opts.target_rel_std:
                reason = f"target reached ({rel:.3g} <= {opts.target_rel_std:.3g})"
                break
            left = budget - spent()
            if left <= 0:
                reason = "time budget spent"
                break
            candidates = self.grid_hz[~np.isin(self.grid_hz, measured.f_hz)]
            if fit is None:
                # No resonance seen: the remaining grid fills in (the standard plan's view).
                chosen, cycles, note = candidates, self.settings.measure_cycles, {}
                role = "fill"
            else:
                design = self._design(fit, measured, candidates, left)
                chosen, cycles, role = design.f_hz, design.measure_cycles, "design"
                note = {"predicted_rel_std": design.rel_std_after,
                        "rel_std_before": rel}
            if len(chosen) == 0 and len(stages) >= existing:
                break
            if stage(chosen, role, cycles, measured, note) != "completed":
                return self._aborted(stages)
            measured = self._measured(stages)
            fit = fit_measured(measured, m0, source)
        else:
            reason = f"{opts.max_stages} designed stages done"
        check = "passed"
        for _ in range(opts.max_fill_rounds):
            bad = unexplained(fit, measured)
            if bad.size == 0:
                break
            fill = fill_frequencies(bad, self.grid_hz, measured.f_hz, opts.fill_neighbours)
            check = f"{bad.size} points unexplained; filled in {fill.size} grid points"
            if fill.size == 0 and len(stages) >= existing:
                break
            if stage(fill, "fill", self.settings.measure_cycles, measured,
                     {"unexplained_hz": [float(x) for x in bad]}) != "completed":
                return self._aborted(stages)
            measured = self._measured(stages)
            fit = fit_measured(measured, m0, source)
        else:
            if unexplained(fit, measured).size:
                check = f"{unexplained(fit, measured).size} points still unexplained after filling in"
        while len(stages) < existing:  # stages a resumed sweep had measured beyond
            self._run_stage(len(stages), [], "fill", self.settings.measure_cycles, stages,
                            measured, {})
            measured = self._measured(stages)
            fit = fit_measured(measured, m0, source)
        return self._finish(stages, measured, fit, reason, check)

    def _design(self, fit, measured: Measured, candidates, left_s: float):
        opts = self.options
        share = opts.stage_share * left_s
        sigma0 = (float(np.median(measured.mass_std)) if self.sample.static_mass_kg is not None
                  else None)
        try:
            model = pole_model(fit, (self.grid_hz[0], self.grid_hz[-1]))
            model = star_led(model, predicted_covariance(
                model, 2 * np.pi * measured.f_hz, measured.mass_std, sigma0))
            return design_stage(
                model, measured.f_hz, measured.mass_std, measured.record_s, candidates,
                lambda f, m: self.cost_scale * point_cost_s(f, m, self.settings,
                                                            self.grid_step_hz),
                cycle_options=opts.cycle_options, budget_s=share,
                target_rel_std=opts.target_rel_std, static_mass_sigma=sigma0,
                achieved_rel_std=rel_std_of(fit))
        except AnalysisError:
            # The coarse points do not pin the fitted model: fill in the grid instead.
            return Design(candidates, self.settings.measure_cycles, 0.0, np.nan, np.nan,
                          np.nan, np.nan)

    def _aborted(self, stages) -> AdaptiveResult:
        n = sum(s.n_points for s in stages)
        return AdaptiveResult("aborted", "a stage was aborted; resume to continue", n,
                              sum(s.sweep_s for s in stages), float("nan"), float("nan"),
                              tuple(stages), "not done", None)

    def _finish(self, stages, measured: Measured, fit, reason: str, check: str) -> AdaptiveResult:
        """Write the run file of all the stages' points, sorted by frequency."""
        runs = measured.runs
        f = np.concatenate([r.f_hz for r in runs])
        order = np.argsort(f, kind="stable")
        offsets, t = [], 0.0
        for s in stages:
            offsets.append(t)
            t += s.sweep_s
        points = {}
        for field in (layout.FREQUENCY, layout.M_STD, layout.TIME, layout.FORCE, layout.ACCEL1,
                      layout.ACCEL2, layout.DRIVE):
            attr = {layout.FREQUENCY: "f_hz", layout.M_STD: "mass_std", layout.TIME: "time_s",
                    layout.FORCE: "force", layout.ACCEL1: "accel1", layout.ACCEL2: "accel2",
                    layout.DRIVE: "drive"}[field]
            values = [getattr(r, attr) + (offsets[i] if field is layout.TIME else 0)
                      for i, r in enumerate(runs)]
            points[field.path] = np.concatenate(values)[order]
        mass = np.concatenate([r.mass for r in runs])[order]
        points[layout.M1.path], points[layout.M2.path] = mass.real, mass.imag
        for name in runs[0].quality:
            points[f"{layout.QUALITY}/{name}"] = np.concatenate(
                [r.quality[name] for r in runs])[order]
        rel = rel_std_of(fit)
        sweep_s = sum(s.sweep_s for s in stages)
        design = {
            "mode": MODE, "target_rel_std": self.options.target_rel_std,
            "time_budget_s": self.options.time_budget_s,
            "achieved_rel_std": rel, "sweep_time_s": sweep_s, "stop_reason": reason,
            "final_check": check,
            "stages": [{"file": s.path.name, "role": s.role, "measure_cycles": s.measure_cycles,
                        "points": s.n_points, "sweep_s": s.sweep_s} for s in stages],
        }
        first = runs[0]
        plan = {**dataclasses.asdict(self.grid), "mode": MODE}
        header = RunHeader(
            run_id=str(first.run.get("run_id", "")), frequencies_hz=points[layout.FREQUENCY.path],
            plan=plan, settings=dict(first.settings), level_kind=self.settings.level_kind,
            instruments=dict(first.instruments),
            metadata={**self.metadata, **design}, records=list(self.calibrations))
        write_complete_run(self.out, header, self.sample, self.load, points)
        return AdaptiveResult("completed", reason, int(f.size), sweep_s, rel,
                              float("nan") if fit is None else fit.f_star_hz, tuple(stages),
                              check, self.out)


def analyse_file(path):
    """The fit of an adaptive run file, as ``effmass analyze`` makes it (for reports)."""
    return fit_poles(spectrum_of(read_run(path)))
