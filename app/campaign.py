"""A measurement campaign: one sample in one cup with one set of calibrations, in a folder.

The folder holds ``campaign.json`` (sample, calibration ids, plan, settings, the runs with
their cap turns, stress, branch, sweep mode and status), the calibration records as JSON under
``calibrations/`` and one run file ``run_XX_<stress>Pa.h5`` per cap setting. The operator
turns the cap, enters the turn count, sees the stress it maps to (:meth:`Campaign.load_for_turns`)
and starts the sweep (:meth:`Campaign.run_turn`). Turning back after turning forward moves
onto the unload branch of the press map. A campaign interrupted mid-sweep continues with
:meth:`Campaign.resume_incomplete`, from the run file's completed points (an adaptive run
from its stages, a combined run from its finished multisine and stepped-sine points; a
multisine, one record, is measured again).

``campaign.json`` is rewritten atomically (temporary file + rename) before and after every
sweep, so it always lists the run being measured.
"""

from __future__ import annotations

import dataclasses
import math
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from effmass.analysis.command import analyze
from effmass.app.adaptive_sweep import AdaptiveOptions, AdaptiveSweep, load_request, stage_folder
from effmass.app.calibration.cap import DEFAULT_PITCH_M, CapCalibration
from effmass.app.calibration.cup_mass import CupMassCalibration
from effmass.app.calibration.press import PressCalibration
from effmass.app.combined_sweep import measure_combined
from effmass.app.errors import CalibrationError, StorageError
from effmass.app.events import LogMessage
from effmass.app.multisine_sweep import MultisineOptions, measure_multisine
from effmass.app.plan import MODES, FrequencyPlan, SweepSettings
from effmass.app.recording import sweep_to_file
from effmass.app.records import CalibrationRecord, read_json, utc_now, write_json
from effmass.app.spectra import spectrum_of
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample, read_branch, stored_branch
from effmass.common.stress_path import LoadBranch

CAMPAIGN_FILE = "campaign.json"


def inside(folder: Path, name: str, what: str) -> Path:
    """``folder / name`` if it lies inside ``folder`` (symbolic links followed).

    Raises
    ------
    StorageError
        For an absolute name or one that leads out of ``folder`` (``..``, a link).
    """
    path = Path(folder) / str(name)
    base = Path(folder).resolve()
    if not path.resolve().is_relative_to(base):
        raise StorageError(f"{what} {name!r} in {Path(folder) / CAMPAIGN_FILE} lies outside the "
                           f"campaign folder {folder}; a campaign's files must be inside it: "
                           "restore campaign.json from a copy")
    return path
FORMAT = "effmass-campaign"
FORMAT_VERSION = 1
_FINISHED = ("completed",)


@dataclass(frozen=True)
class RunEntry:
    """One sweep of the campaign (stress in Pa, turns from first contact).

    ``campaign.json`` stores ``branch`` as ``direction`` (``"load"``/``"unload"``).
    """

    index: int
    file: str
    turns: float
    stress_pa: float
    branch: LoadBranch
    status: str
    completed_points: int
    started_utc: str = ""
    mode: str = "standard"
    multisine: dict | None = None
    """The ``MultisineOptions`` a multisine or combined run was asked with (None: the
    defaults), so that measuring it again after a crash asks the same."""

    def to_json(self) -> dict:
        """The entry as ``campaign.json`` lists it."""
        fields = dataclasses.asdict(self)
        fields["direction"] = stored_branch(fields.pop("branch"))
        return fields

    @classmethod
    def from_json(cls, fields: dict, where: str) -> RunEntry:
        """An entry of ``campaign.json`` at ``where`` (StorageError if its branch is unknown)."""
        fields = dict(fields)
        branch = read_branch(fields.pop("direction"), where)
        if branch is None:
            raise StorageError(f"{where}: run {fields.get('index')} has no stress-path branch; "
                               "restore the campaign file from a copy")
        return cls(branch=branch, **fields)


class Campaign:
    """One sample, one cup, one set of calibrations; sweeps per cap setting.

    Build with :meth:`create` or :meth:`open`, not directly.
    """

    def __init__(self, folder: Path, sample: Sample, cup_mass: CupMassCalibration,
                 cap: CapCalibration, plan: FrequencyPlan, settings: SweepSettings,
                 runs: list[RunEntry], extra_records: tuple[CalibrationRecord, ...] = (),
                 campaign_id: str = ""):
        self.folder = folder
        self.id = campaign_id
        self.sample = sample
        self.cup_mass = cup_mass
        self.cap = cap
        self.plan = plan
        self.settings = settings
        self.runs = runs
        self.extra_records = extra_records

    # -- creation and persistence -------------------------------------------------------------
    @classmethod
    def create(cls, folder, sample: Sample, calibrations, plan: FrequencyPlan,
               settings: SweepSettings, pitch_m: float = DEFAULT_PITCH_M) -> Campaign:
        """Start a campaign in ``folder`` (created; it must not hold a campaign already).

        Parameters
        ----------
        folder : path-like
        sample : Sample
            Material, size, shape, coating and weighed static mass M0.
        calibrations : iterable
            A :class:`CupMassCalibration`, a :class:`PressCalibration` and optionally more
            records (e.g. a known-mass check), as calibration objects or records.
        plan, settings
            The sweep every run uses.
        pitch_m : float
            Cap thread pitch, m per turn.
        """
        folder = Path(folder)
        if sample.static_mass_kg is None:
            raise CalibrationError("the sample has no static mass; weigh it and give "
                                   "static_mass_kg (kg) before starting the campaign")
        if (folder / CAMPAIGN_FILE).exists():
            raise StorageError(f"{folder} already holds a campaign; open it with "
                               "Campaign.open or choose a new folder")
        records = [c if isinstance(c, CalibrationRecord) else getattr(c, "record", None)
                   for c in calibrations]
        if any(r is None for r in records):
            raise CalibrationError("every calibration must be a calibration object of "
                                   "app.calibration or a CalibrationRecord")
        by_kind = {r.kind: r for r in records}
        for kind in ("cup_mass", "press"):
            if kind not in by_kind:
                raise CalibrationError(f"a campaign needs a {kind} calibration; run it first")
        campaign = cls(folder, sample, CupMassCalibration.from_record(by_kind["cup_mass"]),
                       CapCalibration(PressCalibration.from_record(by_kind["press"]), pitch_m),
                       plan, settings, [],
                       tuple(r for r in records if r.kind not in ("cup_mass", "press")),
                       uuid.uuid4().hex)
        try:
            (folder / "calibrations").mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StorageError(f"cannot create the campaign folder {folder}: {exc.strerror}; "
                               "choose a writable location") from None
        for record in records:
            record.save(folder / "calibrations" / f"{record.kind}_{record.id}.json")
        campaign.save()
        return campaign

    @property
    def records(self) -> tuple[CalibrationRecord, ...]:
        """Every calibration record of the campaign (embedded in each run file)."""
        return (self.cup_mass.record, self.cap.press.record) + self.extra_records

    def save(self) -> None:
        """Rewrite ``campaign.json`` (atomically)."""
        data = {
            "format": FORMAT, "version": FORMAT_VERSION, "id": self.id,
            "sample": self.sample.to_dict(),
            "cap": {"pitch_m": self.cap.pitch_m},
            "calibrations": [{"kind": r.kind, "id": r.id,
                              "file": f"calibrations/{r.kind}_{r.id}.json"} for r in self.records],
            "plan": dataclasses.asdict(self.plan),
            "settings": dataclasses.asdict(self.settings),
            "runs": [r.to_json() for r in self.runs],
        }
        write_json(self.folder / CAMPAIGN_FILE, data, "campaign file", StorageError)

    @classmethod
    def open(cls, folder) -> Campaign:
        """Open the campaign in ``folder``."""
        folder = Path(folder)
        path = folder / CAMPAIGN_FILE
        data = read_json(path, "campaign file", StorageError)
        if data.get("format") != FORMAT:
            raise StorageError(f"{path} is not an effmass campaign file; check the folder")
        try:
            records = [CalibrationRecord.load(inside(folder, c["file"], "calibration file"))
                       for c in data["calibrations"]]
            for r in data["runs"]:
                inside(folder, r["file"], f"run {r.get('index')}'s file")
            by_kind = {r.kind: r for r in records}
            return cls(folder, Sample(**data["sample"]),
                       CupMassCalibration.from_record(by_kind["cup_mass"]),
                       CapCalibration(PressCalibration.from_record(by_kind["press"]),
                                      data["cap"]["pitch_m"]),
                       FrequencyPlan(**data["plan"]), SweepSettings(**data["settings"]),
                       [RunEntry.from_json(r, str(path)) for r in data["runs"]],
                       tuple(r for r in records if r.kind not in ("cup_mass", "press")),
                       str(data.get("id", "")))
        except (KeyError, TypeError) as exc:
            raise StorageError(f"{path} lacks or misnames an entry ({exc!r}); restore it from "
                               "a copy") from None

    # -- the stress path ----------------------------------------------------------------------
    def branch_for(self, turns: float) -> LoadBranch:
        """Branch a new run at ``turns`` is on: load while turning forward, unload after
        turning back (equal turns keep the previous branch)."""
        if not self.runs:
            return LoadBranch.LOAD
        last = self.runs[-1]
        if turns > last.turns:
            return LoadBranch.LOAD
        if turns < last.turns:
            return LoadBranch.UNLOAD
        return last.branch

    def load_for_turns(self, turns: float) -> LoadState:
        """Stress, branch and turns a run at ``turns`` would have (shown before the sweep).

        Raises
        ------
        CalibrationError
            If ``turns`` is outside the press calibration's range.
        """
        branch = self.branch_for(turns)
        return LoadState(stress_pa=self.cap.stress_for_turns(turns, branch),
                         branch=branch, cap_turns=float(turns))

    def stress_for_turns(self, turns: float) -> float:
        """Stress in Pa a run at ``turns`` would have (see :meth:`load_for_turns`)."""
        return float(self.load_for_turns(turns).stress_pa)

    # -- sweeps -------------------------------------------------------------------------------
    def incomplete_run(self) -> RunEntry | None:
        """The run that did not complete, if any (only the last run can be)."""
        if self.runs and self.runs[-1].status not in _FINISHED:
            return self.runs[-1]
        return None

    def run_turn(self, rig, turns: float, progress: Callable | None = None,
                 execute: Callable | None = None, mode: str = "standard",
                 options: AdaptiveOptions | MultisineOptions | None = None) -> RunEntry:
        """Measure one sweep at ``turns`` cap rotations and store ``run_XX_<stress>Pa.h5``.

        Parameters
        ----------
        rig : app.rig.Rig
            The opened rig (its ``clock`` times the sweep).
        turns : float
            Cap turns from first contact, as the operator counted them.
        progress : callable, optional
            Extra event subscriber (progress bar, live view).
        execute : callable, optional
            How the sweep runs (see :func:`app.recording.sweep_to_file`).
        mode : {"standard", "adaptive", "multisine", "combined"}, optional
            How the run is measured: the standard plan (default); "adaptive" the adaptive
            plan (``app.adaptive_sweep``) on the campaign's plan as its grid; "multisine" one
            multisine over the plan's band (``app.multisine_sweep``); "combined" the multisine
            and the stepped sine in its distorted bands (``app.combined_sweep``).
            ``campaign.json`` records it with the run.
        options : AdaptiveOptions or MultisineOptions, optional
            The mode's options (``app.mode_options.mode_options``): required by the adaptive
            mode; the multisine's (a target uncertainty) in the multisine and combined modes,
            recorded with the run in ``campaign.json``; none for the standard plan.

        Returns
        -------
        RunEntry
            The run as recorded in ``campaign.json``.
        """
        if self.incomplete_run() is not None:
            run = self.incomplete_run()
            raise StorageError(f"run {run.index} ({run.file}) is {run.status}; continue it with "
                               "resume_incomplete before measuring a new cap setting")
        takes = {"standard": type(None), "adaptive": AdaptiveOptions,
                 "multisine": MultisineOptions | None, "combined": MultisineOptions | None}
        if mode not in MODES or not isinstance(options, takes[mode]):
            raise ValueError(f"mode {mode!r} with options {options!r}: the adaptive mode takes "
                             "AdaptiveOptions, the multisine and combined modes MultisineOptions "
                             "or none, the standard mode none")
        multisine = options if mode in ("multisine", "combined") else None
        load = self.load_for_turns(turns)
        index = len(self.runs) + 1
        entry = RunEntry(index=index, file=f"run_{index:02d}_{load.stress_pa:.0f}Pa.h5",
                         turns=float(turns), stress_pa=load.stress_pa, branch=load.branch,
                         status="running", completed_points=0, started_utc=utc_now(),
                         mode=mode,
                         multisine=None if multisine is None else dataclasses.asdict(multisine))
        writer = (RunFileWriter(self.folder / entry.file, self.sample, load, self.records)
                  if mode == "standard" else None)
        self.runs.append(entry)
        self.save()
        if progress is not None:
            progress(LogMessage("info", f"cap at {turns:g} turns: {load.stress_pa / 1e3:.1f} kPa "
                                        f"on the {load.branch.value} branch -> {entry.file}"))
        if mode == "adaptive":
            return self._adaptive(rig, entry, load, options, progress, execute)
        if mode != "standard":
            return self._multisine(rig, entry, load, progress, execute)
        return self._sweep(rig, entry, writer, 0, progress, execute)

    def _metadata(self, entry: RunEntry) -> dict:
        return {"campaign": str(self.folder), "campaign_id": self.id, "run_index": entry.index,
                "cap_turns": entry.turns, "direction": stored_branch(entry.branch)}

    def _adaptive(self, rig, entry: RunEntry, load: LoadState, options: AdaptiveOptions,
                  progress: Callable | None, execute: Callable | None) -> RunEntry:
        """Measure ``entry`` with the adaptive plan (or finish its stages)."""
        path = self.folder / entry.file
        try:
            AdaptiveSweep(rig, path, self.plan, self.settings, options, sample=self.sample,
                          load=load, cup_mass=self.cup_mass.mass_at, calibrations=self.records,
                          metadata=self._metadata(entry), progress=progress,
                          execute=execute).run()
        finally:
            if path.exists():
                self._record(entry, path)
        return self.runs[entry.index - 1]

    def _multisine(self, rig, entry: RunEntry, load: LoadState, progress: Callable | None,
                   execute: Callable | None) -> RunEntry:
        """Measure ``entry`` as a multisine, or combined (its stages reused: see
        ``app.combined_sweep``)."""
        path = self.folder / entry.file
        options = MultisineOptions(**(entry.multisine or {}))
        try:
            if entry.mode == "multisine":
                measure_multisine(rig, path, self.plan, self.settings, options,
                                  sample=self.sample, load=load, cup_mass=self.cup_mass.mass_at,
                                  calibrations=self.records, metadata=self._metadata(entry),
                                  progress=progress, execute=execute)
            else:
                measure_combined(rig, path, self.plan, self.settings, sample=self.sample,
                                 load=load, cup_mass=self.cup_mass.mass_at,
                                 calibrations=self.records, metadata=self._metadata(entry),
                                 options=options, progress=progress, execute=execute)
        finally:
            if path.exists():
                self._record(entry, path)
            elif entry.mode == "multisine":
                # Nothing was stored (a multisine is written whole at its end): forget it.
                del self.runs[entry.index - 1]
                self.save()
        return self.runs[entry.index - 1]

    def resume_incomplete(self, rig, progress: Callable | None = None,
                          execute: Callable | None = None) -> RunEntry | None:
        """Continue the run that did not complete from its stored points; None if none."""
        entry = self.incomplete_run()
        if entry is None:
            return None
        path = self.folder / entry.file
        self.check_run_file(entry)
        load = LoadState(entry.stress_pa, entry.branch, entry.turns)
        if entry.mode in ("multisine", "combined"):
            if path.exists():
                if read_run(path).status == "completed":
                    # Written whole at the end: a completed file is the finished run.
                    return self._record(entry, path)
                # Cut off while it was written: kept aside, not mistaken for the run.
                path.rename(path.with_name(path.stem + ".interrupted.h5"))
            # A multisine is one record: measured again; combined keeps its finished stages.
            return self._multisine(rig, entry, load, progress, execute)
        if not path.exists() and stage_folder(path).is_dir():
            _, _, options = load_request(stage_folder(path))
            return self._adaptive(rig, entry, load, options, progress, execute)
        if not path.exists():
            # The sweep died before its file was created: measure it from the start.
            writer = RunFileWriter(path, self.sample, load, self.records)
            return self._sweep(rig, entry, writer, 0, progress, execute)
        writer = RunFileWriter.resume(path, self.plan.frequencies())
        if writer.resume_index >= self.plan.n_points:
            writer.close("completed")
            return self._record(entry, path)
        return self._sweep(rig, entry, writer, writer.resume_index, progress, execute)

    def check_run_file(self, entry: RunEntry) -> None:
        """Refuse to continue ``entry``'s file unless it is this campaign's run: inside the
        folder, with this campaign's id and run index, stress, sample and cup mass (checked
        before any instrument is opened; a missing file is fine, the run starts over).

        Raises
        ------
        StorageError
            Naming what does not match.
        """
        path = inside(self.folder, entry.file, f"run {entry.index}'s file")
        if not path.exists():
            return
        stored = read_run(path)
        meta = stored.run.get("metadata", {})
        problems = []
        if self.id and meta.get("campaign_id") != self.id:
            problems.append(f"campaign id {meta.get('campaign_id') or 'none'} (this campaign: {self.id})")
        if meta.get("run_index") != entry.index:
            problems.append(f"run index {meta.get('run_index')} (expected {entry.index})")
        stress = stored.sample.get("stress_pa")
        if stress is None or not math.isclose(float(stress), entry.stress_pa, rel_tol=1e-9):
            problems.append(f"stress {stress} Pa (expected {entry.stress_pa:g} Pa)")
        for key, value in self.sample.to_dict().items():
            if value not in (None, "") and stored.sample.get(key) != value:
                problems.append(f"sample {key} {stored.sample.get(key)!r} (expected {value!r})")
        cup = stored.calibration_in_force("cup_mass")
        if cup is None or cup.id != self.cup_mass.record.id:
            problems.append(f"cup mass {cup.id if cup else 'none'} (expected {self.cup_mass.record.id})")
        if problems:
            raise StorageError(f"{path} is not run {entry.index} of the campaign in {self.folder}: "
                               f"{'; '.join(problems)}; restore the run file or campaign.json from "
                               "a copy (nothing was appended)")

    def _sweep(self, rig, entry: RunEntry, writer: RunFileWriter, start: int,
               progress: Callable | None, execute: Callable | None = None) -> RunEntry:
        try:
            sweep_to_file(rig, writer, self.plan, self.settings, cup_mass=self.cup_mass.mass_at,
                          start_index=start, calibrations=self.records,
                          metadata=self._metadata(entry), progress=progress, execute=execute,
                          sample_mass_kg=self.sample.static_mass_kg)
        finally:
            if (self.folder / entry.file).exists():
                self._record(entry, self.folder / entry.file)
            else:
                # Nothing was stored (e.g. the plan failed the rig's dry check): forget it.
                del self.runs[entry.index - 1]
                self.save()
        return self.runs[entry.index - 1]

    def _record(self, entry: RunEntry, path: Path) -> RunEntry:
        """Copy the run file's status and point count into ``campaign.json``."""
        run = read_run(path)
        updated = dataclasses.replace(entry, status=run.status,
                                      completed_points=run.completed_points)
        self.runs[entry.index - 1] = updated
        self.save()
        return updated

    def analysis(self, fit_options=None):
        """The analysis of the completed runs as ``effmass analyze`` makes it, with the press
        calibration's alpha for Omega and delta (``analysis.command.CampaignAnalysis``);
        ``fit_options`` as ``analysis.command.analyze`` takes them.

        Raises
        ------
        StorageError
            No run has completed yet.
        """
        spectra = self.spectra()
        if not spectra:
            raise StorageError(f"{self.folder} has no completed run yet; measure one first")
        press = self.cap.press
        return analyze(spectra, press_alpha=press.alpha, press_alpha_std=press.alpha_std,
                       fit_options=fit_options)

    def spectra(self):
        """The completed runs as ``analysis.spectrum.Spectrum`` objects, in run order."""
        return [spectrum_of(read_run(self.folder / r.file)) for r in self.runs
                if r.status in _FINISHED]

