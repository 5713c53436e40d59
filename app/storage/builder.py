"""Building a run file: every group, attribute and per-point dataset, before any point arrives.

``create_run_file`` lays out the whole file (``docs/runfile.md``) for a plan: every dataset of
the plan's length, NaN-filled, is created and allocated in memory and written under a
temporary name, then renamed into place, so a full disk fails before the run starts and the
run file's name never points at a half-built file. ``write_complete_run`` writes a finished
run in one go (imports). The writer (``app.storage.runfile``) fills the points in.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path

import h5py
import numpy as np

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.errors import StorageError
from effmass.app.records import CalibrationRecord, utc_now
from effmass.app.storage import layout
from effmass.app.storage.sample import LoadState, Sample

# Groups, attributes, calibration records and HDF5 metadata of one file, with margin.
FIXED_BYTES = 2_000_000


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def fill_value(dtype: str):
    """What an unmeasured point of ``dtype`` holds: NaN (complex NaN), or -1 for integers."""
    kind = np.dtype(dtype).kind
    return {"f": np.nan, "c": complex(np.nan, np.nan)}.get(kind, -1)


@contextlib.contextmanager
def storage_errors(path: Path, what: str, flushed: int | None = None):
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


def as_record(value) -> CalibrationRecord:
    record = value if isinstance(value, CalibrationRecord) else getattr(value, "record", None)
    if not isinstance(record, CalibrationRecord):
        raise StorageError(f"calibration {value!r} carries no CalibrationRecord; pass the "
                           "calibration objects of app.calibration")
    return record


def embed_calibrations(group: h5py.Group, records: Iterable[CalibrationRecord],
                       from_point: int | None = None) -> None:
    """Write calibration records under ``group``, one subgroup per record (named by kind;
    records already there, by id, are skipped). ``from_point``: the first point index the
    records apply to (a resume with another calibration); without it they apply from 0."""
    present = {_text(sub.attrs.get("id", "")) for sub in group.values()}
    for record in records:
        if record.id in present:
            continue
        name = record.kind if record.kind not in group else f"{record.kind}_{record.id[:8]}"
        present.add(record.id)
        _write_record(group, name, record)
        if from_point is not None:
            group[name].attrs[layout.FROM_POINT] = np.int64(from_point)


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


def checked_target(path, overwrite: bool) -> Path:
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


def point_fields() -> tuple[layout.PointField, ...]:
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
    for field in point_fields():
        # Writing the fill allocates the storage now, before SWMR starts.
        dset = f.create_dataset(field.path, data=np.full(n, fill_value(field.dtype), field.dtype))
        dset.attrs.update({"units": field.units, "long_name": field.long_name})

    if header.settings.get("keep_raw_records"):
        _build_raw(f, n)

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


def _build_raw(f: h5py.File, n: int) -> None:
    """The raw-record group: per-point index datasets (allocated now) and one growing,
    compressed dataset of samples per signal role (SWMR lets existing datasets grow)."""
    raw = _collection(f, layout.RAW)
    raw.attrs["roles"] = list(SIGNAL_ROLES)
    for field in layout.RAW_INDEX_FIELDS:
        dset = f.create_dataset(field.path, data=np.full(n, fill_value(field.dtype), field.dtype))
        dset.attrs.update({"units": field.units, "long_name": field.long_name})
    for role in SIGNAL_ROLES:
        dset = f.create_dataset(layout.raw_channel(role), shape=(0,), maxshape=(None,),
                                dtype=layout.RAW_SAMPLE_DTYPE, chunks=(layout.RAW_CHUNK,),
                                fillvalue=np.nan, **layout.RAW_COMPRESSION)
        dset.attrs.update({"units": "V", "long_name": f"raw samples of {role} at the scope"})


def create_run_file(path: Path, header: RunHeader, sample: Sample, load: LoadState,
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
    per_point = sum(np.dtype(p.dtype).itemsize for p in point_fields())
    needed = 2 * n_points * per_point + FIXED_BYTES
    free = shutil.disk_usage(path.parent).free
    if free < needed:
        raise StorageError(f"only {free / 1e6:.1f} MB free under {path.parent}, a run of "
                           f"{n_points} points needs about {needed / 1e6:.1f} MB; free space "
                           "or choose another folder")


def write_complete_run(path, header: RunHeader, sample: Sample, load: LoadState,
                       points: Mapping[str, np.ndarray], status: str = "completed") -> Path:
    """Write a finished run in one go (imports): ``points`` maps per-point dataset paths
    (``layout.M1.path``, ...) to full-length arrays; the others stay NaN. Every point
    counts as measured, or none when ``points`` is empty (a run ``status`` "aborted" before
    it measured any).

    Raises
    ------
    StorageError
        If the file exists, the folder is not writable, or an array has the wrong length.
    """
    path = checked_target(path, overwrite=False)
    known = {p.path for p in point_fields()}
    n = header.frequencies_hz.size
    for key, values in points.items():
        if key not in known or np.shape(values) != (n,):
            raise StorageError(f"cannot store {key!r} with shape {np.shape(values)} in {path}; "
                               f"give one value per frequency ({n}) for a layout dataset")
    with storage_errors(path, "writing"):
        f = create_run_file(path, header, sample, load, swmr=False)
        with f:
            for key, values in points.items():
                f[key][...] = values
            f[layout.COMPLETED_POINTS][()] = n if points else 0
            f[layout.STATUS][()] = np.bytes_(status)
            f[layout.END_TIME][()] = np.bytes_(utc_now())
    return path
