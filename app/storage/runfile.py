"""Crash-safe HDF5 run writer: subscribes to the runner's events and stores every point.

At :class:`~app.events.RunStart` the writer builds the whole file (``docs/runfile.md``): every
group, attribute and per-point dataset of the plan's length, NaN-filled, is created and
allocated in memory and written under a temporary name, then SWMR writing starts and the
file is renamed into place. Each :class:`~app.events.PointMeasured` is written and flushed, then the
``completed_points`` counter is raised and flushed, so a reader (live with ``swmr=True``, or
after a ``kill -9``) always finds at least every point before the last flush.
:meth:`RunFileWriter.resume` reopens an interrupted file and says where to continue.

One process writes a file at a time: a ``<file>.lock`` beside it is held with ``flock`` while
the file is open for writing, and the kernel releases it if the writer dies.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import os
import shutil
import time
from collections.abc import Iterable, Mapping
from pathlib import Path

import h5py
import numpy as np

from effmass.app.calibration.records import CalibrationRecord, utc_now
from effmass.app.errors import StorageError
from effmass.app.events import CHANNELS, PointMeasured, RunStart, RunStop
from effmass.app.storage import layout
from effmass.app.storage.sample import LoadState, Sample
from effmass.app.storage.superblock import clear_write_flags, write_flags_set

# Groups, attributes, calibration records and HDF5 metadata of one file, with margin.
FIXED_BYTES = 2_000_000


def _fill(dtype: str):
    kind = np.dtype(dtype).kind
    return {"f": np.nan, "c": complex(np.nan, np.nan)}.get(kind, -1)


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


class _WriteLock:
    """Advisory lock beside the run file: one writer per file at a time."""

    def __init__(self, path: Path):
        self.path = path.with_name(path.name + ".lock")
        self._fd: int | None = None

    def acquire(self, run_path: Path) -> None:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise StorageError(f"cannot create the lock {self.path} for {run_path}: "
                               f"{exc.strerror}; check the folder is writable") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise StorageError(f"{run_path} is being written by another process (it holds "
                               f"{self.path}); wait for that run to end or stop it") from None
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
            os.close(self._fd)
            self._fd = None


@contextlib.contextmanager
def _storage_errors(path: Path, what: str, flushed: int | None = None):
    """Turn an OS/HDF5 error into a StorageError saying what is safe and what to do."""
    try:
        yield
    except (OSError, RuntimeError) as exc:  # h5py reports some HDF5 I/O failures as RuntimeError
        safe = (f"; the {flushed} points flushed before are safe, free space or fix the "
                "folder and resume the run" if flushed is not None else
                "; check free disk space and that the folder is writable")
        raise StorageError(f"{what} {path} failed ({exc}){safe}") from None


def _write_value(group: h5py.Group, name: str, value, units: str) -> None:
    """One scalar or array dataset: text as a string, a number with its ``units``."""
    if isinstance(value, str):
        group.create_dataset(name, data=value)
    else:
        group.create_dataset(name, data=value).attrs["units"] = units


def _write_fields(group: h5py.Group, values: Mapping[str, object], level_kind: str) -> None:
    """Datasets from a flat mapping (None skipped), units from the field names."""
    for name, value in values.items():
        if value is not None:
            units = layout.SAMPLE_UNITS.get(name) or layout.units_for(name, level_kind)
            _write_value(group, name, value, units)


def _write_record(parent: h5py.Group, name: str, record: CalibrationRecord) -> None:
    group = parent.create_group(name)
    group.attrs.update({"NX_class": "NXcollection", "id": record.id, "kind": record.kind,
                        "created_utc": record.created_utc, "source": record.source})
    for key, value in record.values.items():
        _write_value(group, key, value, record.units.get(key, ""))


def _as_record(value) -> CalibrationRecord:
    record = value if isinstance(value, CalibrationRecord) else getattr(value, "record", None)
    if not isinstance(record, CalibrationRecord):
        raise StorageError(f"calibration {value!r} carries no CalibrationRecord; pass the "
                           "calibration objects of app.calibration")
    return record


def embed_calibrations(group: h5py.Group, records: Iterable[CalibrationRecord]) -> None:
    """Write calibration records under ``group``, one subgroup per record (named by kind)."""
    seen: dict[str, CalibrationRecord] = {}
    for record in records:
        if record.id in {r.id for r in seen.values()}:
            continue
        name = record.kind if record.kind not in seen else f"{record.kind}_{record.id[:8]}"
        seen[name] = record
        _write_record(group, name, record)


@dataclasses.dataclass(frozen=True)
class RunHeader:
    """Everything written once when a run file is created (see ``docs/runfile.md``)."""

    run_id: str
    frequencies_hz: np.ndarray
    plan: Mapping[str, object]
    settings: Mapping[str, object]
    level_kind: str
    instruments: Mapping[str, str]
    metadata: Mapping[str, object]
    records: list


def _checked_target(path, overwrite: bool) -> Path:
    """``path`` as a Path, if a new run file may be created there."""
    path = Path(path)
    folder = path.parent
    if not folder.is_dir():
        raise StorageError(f"the folder {folder} for run file {path.name} does not "
                           "exist; create it or choose another folder")
    if not os.access(folder, os.W_OK):
        raise StorageError(f"the folder {folder} is not writable; fix its permissions or "
                           "choose another folder for the run files")
    if path.exists() and not overwrite:
        raise StorageError(f"{path} already exists; resume it with "
                           "RunFileWriter.resume or choose another file name")
    return path


def _point_fields() -> tuple[layout.PointField, ...]:
    return layout.MASS_FIELDS + layout.MEASUREMENT_FIELDS + layout.quality_fields()


def _collection(parent: h5py.Group, name: str, nx_class: str = "NXcollection") -> h5py.Group:
    group = parent.create_group(name)
    group.attrs["NX_class"] = nx_class
    return group


def _build(f: h5py.File, header: RunHeader, sample: Sample, load: LoadState) -> None:
    """Create every group, attribute and NaN-filled per-point dataset of a run."""
    created = utc_now()
    f.attrs.update({"default": layout.ENTRY, "creator": "effmass", "file_time": created,
                    "layout_version": layout.LAYOUT_VERSION})
    entry = _collection(f, layout.ENTRY, "NXentry")
    entry.attrs.update({"default": "mass", "start_time": created, "run_id": header.run_id})
    mass = _collection(f, layout.MASS, "NXdata")
    mass.attrs.update({"signal": layout.SIGNAL, "axes": ["f"], "f_indices": 0,
                       "auxiliary_signals": list(layout.AUXILIARY_SIGNALS)})
    _collection(f, layout.MEASUREMENT)
    _collection(f, layout.QUALITY)
    n = header.frequencies_hz.size
    for field in _point_fields():
        # Writing the fill allocates the storage now, before SWMR starts.
        dset = f.create_dataset(field.path, data=np.full(n, _fill(field.dtype), field.dtype))
        dset.attrs.update({"units": field.units, "long_name": field.long_name})

    _write_fields(_collection(f, layout.SAMPLE, "NXsample"),
                  {**sample.to_dict(), **load.to_dict()}, "")
    instrument = _collection(f, layout.INSTRUMENT, "NXinstrument")
    for name, identity in header.instruments.items():
        _collection(instrument, name).create_dataset("identity", data=str(identity))
    plan = _collection(instrument, "plan")
    plan.create_dataset("frequency_hz", data=header.frequencies_hz).attrs["units"] = "Hz"
    _write_fields(plan, header.plan, "")
    _write_fields(_collection(instrument, "settings"), header.settings, header.level_kind)
    embed_calibrations(_collection(f, layout.CALIBRATION), header.records)

    run = _collection(f, layout.RUN)
    run.attrs.update({"layout_version": layout.LAYOUT_VERSION,
                      "metadata_json": json.dumps(dict(header.metadata), default=str)})
    f.create_dataset(layout.COMPLETED_POINTS, data=np.int64(0)).attrs["units"] = "1"
    f.create_dataset(layout.RESUME_COUNT, data=np.int32(0)).attrs["units"] = "1"
    f.create_dataset(layout.STATUS, data=np.bytes_("running"), dtype=layout.STATUS_DTYPE)
    f.create_dataset(layout.END_TIME, data=np.bytes_(""), dtype=layout.TIME_DTYPE)


def _create_run_file(path: Path, header: RunHeader, sample: Sample, load: LoadState,
                     swmr: bool) -> h5py.File:
    """Create the run file and return it open (in SWMR-write mode if ``swmr``).

    The file is built in memory and its image written with plain file I/O under a temporary
    name, then renamed into place: a full disk fails cleanly (HDF5 itself cannot close a file
    it failed to write) and ``path`` never names a half-built file.
    """
    check_free_space(path, header.frequencies_hz.size)
    with h5py.File(path.name, "w", libver="latest", driver="core", backing_store=False) as mem:
        _build(mem, header, sample, load)
        mem.flush()
        image = mem.id.get_file_image()
    partial = path.with_name(path.name + ".partial")
    try:
        with open(partial, "wb") as out:
            out.write(image)
            out.flush()
            os.fsync(out.fileno())
    except OSError:
        with contextlib.suppress(FileNotFoundError):
            partial.unlink()
        raise
    f = h5py.File(partial, "r+", libver="latest")
    try:
        if swmr:
            f.swmr_mode = True
        os.replace(partial, path)
    except BaseException:
        f.close()
        raise
    return f


def check_free_space(path: Path, n_points: int) -> None:
    """Refuse to start a run the disk cannot hold. All point storage is allocated when the
    file is created, so a run that starts cannot run out of space for its points later."""
    per_point = sum(np.dtype(p.dtype).itemsize for p in _point_fields())
    needed = 2 * n_points * per_point + FIXED_BYTES
    free = shutil.disk_usage(path.parent).free
    if free < needed:
        raise StorageError(f"only {free / 1e6:.1f} MB free under {path.parent}, a run of "
                           f"{n_points} points needs about {needed / 1e6:.1f} MB; free space "
                           "or choose another folder")


def write_complete_run(path, header: RunHeader, sample: Sample, load: LoadState,
                       points: Mapping[str, np.ndarray]) -> Path:
    """Write a finished run in one go (imports): ``points`` maps per-point dataset paths
    (``layout.M1.path``, ...) to full-length arrays; the others stay NaN.

    Raises
    ------
    StorageError
        If the file exists, the folder is not writable, or an array has the wrong length.
    """
    path = _checked_target(path, overwrite=False)
    known = {p.path for p in _point_fields()}
    n = header.frequencies_hz.size
    for key, values in points.items():
        if key not in known or np.shape(values) != (n,):
            raise StorageError(f"cannot store {key!r} with shape {np.shape(values)} in {path}; "
                               f"give one value per frequency ({n}) for a layout dataset")
    with _storage_errors(path, "writing"):
        f = _create_run_file(path, header, sample, load, swmr=False)
        with f:
            for key, values in points.items():
                f[key][...] = values
            f[layout.COMPLETED_POINTS][()] = n
            f[layout.STATUS][()] = np.bytes_("completed")
            f[layout.END_TIME][()] = np.bytes_(utc_now())
    return path


MAX_PENDING_S = 0.05
"""Longest time a received point waits to be written when events keep arriving (s)."""
MIN_WRITE_INTERVAL_S = 0.02
"""Shortest time between two writes when the event bus runs idle (s): a fast simulated sweep
delivers a point every few ms, and one write per point would cost more than the sweep."""


class RunFileWriter:
    """Event subscriber writing one run file.

    Parameters
    ----------
    path : path-like
        The run file to create (its folder must exist and be writable).
    sample : Sample
        The sample in the cup.
    load : LoadState
        Stress, branch and cap turns of this run.
    calibrations : iterable
        Calibration records (or calibration objects with a ``record``) to embed, in addition
        to those the runner's :class:`~app.events.RunStart` carries.
    overwrite : bool
        Replace an existing file instead of refusing.

    Raises
    ------
    StorageError
        If the folder is missing or read-only, or the file exists and ``overwrite`` is false.
    """

    def __init__(self, path, sample: Sample, load: LoadState = LoadState(),
                 calibrations: Iterable = (), overwrite: bool = False):
        self._setup(_checked_target(path, overwrite), sample, load,
                    [_as_record(c) for c in calibrations])

    def _setup(self, path: Path, sample: Sample | None, load: LoadState | None,
               records: list[CalibrationRecord]) -> None:
        self.path = path
        self.sample = sample
        self.load = load
        self._calibrations = records
        self._lock = _WriteLock(path)
        self._file: h5py.File | None = None
        self._datasets: dict[str, h5py.Dataset] = {}
        self._n = 0
        self._pending: dict[int, dict[str, object]] = {}
        self._pending_since = 0.0
        self._written_at = -float("inf")
        self.completed_points = 0
        self.resume_index = 0
        self.status = "created"

    # -- resuming -------------------------------------------------------------------------
    @classmethod
    def resume(cls, path, frequencies_hz) -> RunFileWriter:
        """Reopen an interrupted run file to continue it.

        Parameters
        ----------
        path : path-like
            A run file this writer created whose status is not "completed".
        frequencies_hz : array_like
            The plan's frequencies in Hz; they must equal the file's plan.

        Returns
        -------
        RunFileWriter
            Open for writing, with ``resume_index`` (= completed points) where the runner
            should start; give that index to the runner so its ``RunStart`` matches.

        Raises
        ------
        StorageError
            If another process writes the file, it is not a run file, the plan differs or the
            run has completed already.
        """
        path = Path(path)
        if not path.is_file():
            raise StorageError(f"cannot resume {path}: no such file; start a new run instead")
        writer = cls.__new__(cls)
        writer._setup(path, None, None, [])  # sample, load and records are in the file
        writer._lock.acquire(path)
        try:
            writer._reopen(np.asarray(frequencies_hz, dtype=float))
        except BaseException:
            writer._close_file()
            writer._lock.release()
            raise
        return writer

    def _reopen(self, frequencies_hz: np.ndarray) -> None:
        with _storage_errors(self.path, "reopening"):
            if write_flags_set(self.path):
                clear_write_flags(self.path)  # left by a killed writer; we hold the lock
            try:
                self._file = h5py.File(self.path, "r+", libver="latest")
            except OSError as exc:
                raise StorageError(f"{self.path} cannot be opened as HDF5 ({exc}); it is not "
                                   "a run file or is damaged: start the run again") from None
        f = self._file
        version = _text(f.attrs.get("layout_version", ""))
        if version != layout.LAYOUT_VERSION or layout.COMPLETED_POINTS not in f:
            raise StorageError(f"{self.path} is not a run file of layout "
                               f"{layout.LAYOUT_VERSION} (found {version!r}); start a new run")
        planned = self._check_plan(frequencies_hz)
        status = _text(f[layout.STATUS][()])
        if status == "completed":
            raise StorageError(f"{self.path} is complete already; nothing to resume")
        self._n = planned.size
        self._datasets = {p.path: f[p.path] for p in _point_fields()}
        self.completed_points = self.resume_index = int(f[layout.COMPLETED_POINTS][()])
        f[layout.RESUME_COUNT][()] = f[layout.RESUME_COUNT][()] + 1
        f[layout.STATUS][()] = np.bytes_("running")
        f.swmr_mode = True
        f.flush()
        self.status = "running"

    def _check_plan(self, frequencies_hz: np.ndarray) -> np.ndarray:
        """The file's planned frequencies, if they equal ``frequencies_hz``."""
        planned = self._file[layout.PLAN_FREQUENCIES][()]
        if planned.shape != frequencies_hz.shape or not np.allclose(planned, frequencies_hz):
            raise StorageError(f"{self.path} was measured with another plan ({planned.size} "
                               f"points, {planned[0]:g}..{planned[-1]:g} Hz); resume it with its "
                               "own plan or start a new run")
        return planned

    # -- events ---------------------------------------------------------------------------
    def __call__(self, event) -> None:
        if isinstance(event, RunStart):
            self._start(event)
        elif isinstance(event, PointMeasured):
            self._point(event)
        elif isinstance(event, RunStop):
            self.close(event.status)
        else:
            self.flush()  # a pause or a message: no point waits through it

    def _start(self, event: RunStart) -> None:
        frequencies = event.plan.frequencies()
        if self._file is not None:
            self._check_plan(frequencies)
            if event.resume_index > self.completed_points:
                raise StorageError(f"the runner resumes at point {event.resume_index} but "
                                   f"{self.path} holds {self.completed_points}; resume at "
                                   f"index {self.completed_points}")
            return
        header = RunHeader(
            run_id=event.run_id, frequencies_hz=frequencies,
            plan=dataclasses.asdict(event.plan), settings=dataclasses.asdict(event.settings),
            level_kind=event.settings.level_kind, instruments=dict(event.instruments),
            metadata=dict(event.metadata),
            records=self._calibrations + [_as_record(c) for c in event.calibrations.values()])
        self._lock.acquire(self.path)
        try:
            with _storage_errors(self.path, "creating"):
                self._file = _create_run_file(self.path, header, self.sample, self.load,
                                              swmr=True)
        except BaseException:
            self._lock.release()
            raise
        self._datasets = {p.path: self._file[p.path] for p in _point_fields()}
        self._n = header.frequencies_hz.size
        self.status = "running"

    def _point(self, event: PointMeasured) -> None:
        if self._file is None:
            raise StorageError(f"a point arrived before the run started for {self.path}; "
                               "subscribe the writer before the runner starts")
        i = int(event.index)
        received = max(self.completed_points, max(self._pending, default=-1) + 1)
        if not 0 <= i < self._n or i > received:
            raise StorageError(f"point index {i} does not follow the {received} "
                               f"points stored in {self.path} (plan of {self._n}); "
                               "resume the runner at the stored count")
        values = {layout.M1.path: event.mass.real, layout.M2.path: event.mass.imag}
        for attribute, field in layout.EVENT_FIELDS.items():
            values[field.path] = getattr(event, attribute)
        q = event.quality
        for name in layout.QUALITY_PER_CHANNEL:
            per_channel = getattr(q, name)
            for channel in CHANNELS:
                values[f"{layout.QUALITY}/{name}_{channel}"] = per_channel.get(channel)
        for name in layout.QUALITY_SCALARS:
            values[f"{layout.QUALITY}/{name}"] = getattr(q, name)
        if not self._pending:
            self._pending_since = time.monotonic()
        self._pending[i] = values
        if time.monotonic() - self._pending_since >= MAX_PENDING_S:
            self.flush()

    def idle(self) -> None:
        """Write and flush the points received so far, unless the last write was less than
        ``MIN_WRITE_INTERVAL_S`` ago. The event bus calls this whenever it has no further
        event queued: at real-time pace every point is flushed on its own; points that come
        faster go in blocks."""
        if time.monotonic() - self._written_at >= MIN_WRITE_INTERVAL_S:
            self.flush()

    def flush(self) -> None:
        """Write and flush every point received and not yet stored."""
        if not self._pending or self._file is None:
            return
        indices = sorted(self._pending)
        first, last = indices[0], indices[-1]
        with _storage_errors(self.path, f"writing points {first}..{last} to",
                             self.completed_points):
            contiguous = last - first + 1 == len(indices)
            for path, dset in self._datasets.items():
                fill = _fill(dset.dtype)
                block = [fill if (v := self._pending[k].get(path)) is None else v
                         for k in indices]
                if contiguous:
                    dset[first:last + 1] = np.asarray(block, dtype=dset.dtype)
                else:
                    for k, value in zip(indices, block):
                        dset[k] = value
            self._file.flush()
            # The counter moves only after the points themselves are on disk.
            completed = max(self.completed_points, last + 1)
            self._file[layout.COMPLETED_POINTS][()] = completed
            self._file.flush()
        self.completed_points = completed
        self._pending.clear()
        self._written_at = time.monotonic()

    # -- the end --------------------------------------------------------------------------
    def close(self, status: str | None = None) -> None:
        """Store the final ``status`` (if given) and close; without it the file stays
        "running", which readers treat as interrupted and :meth:`resume` continues."""
        if self._file is None:
            return
        try:
            self.flush()
            if status is not None:
                final = status if status in layout.STATUSES else "failed"
                with _storage_errors(self.path, "closing", self.completed_points):
                    self._file[layout.STATUS][()] = np.bytes_(final)
                    self._file[layout.END_TIME][()] = np.bytes_(utc_now())
                    self._file.flush()
                self.status = final
        finally:
            self._close_file()
            self._lock.release()

    def _close_file(self) -> None:
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
            self._file = None
            self._datasets = {}

    def __enter__(self) -> RunFileWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
