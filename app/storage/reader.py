"""Read run files: whole runs as :class:`RunData`, or a run being written, live (SWMR).

Only the completed points (the ``completed_points`` counter) are returned, so a file left by
a killed writer reads as the points flushed before the kill.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from effmass.app.errors import CalibrationError, StorageError
from effmass.app.records import CalibrationRecord
from effmass.app.storage import layout
from effmass.app.storage.sample import read_branch
from effmass.common.stress_path import LoadBranch

_OPEN_FOR_WRITE = "already open for write"


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _value(dset: h5py.Dataset):
    """A stored scalar or array as Python: text as str, numbers as float/int, arrays as ndarray."""
    data = dset[()]
    if isinstance(data, bytes | str):
        return _text(data)
    if np.ndim(data) == 0:
        return data.item()
    return np.asarray(data)


def _group_values(group: h5py.Group) -> dict:
    return {name: _value(item) for name, item in group.items() if isinstance(item, h5py.Dataset)}


def read_calibrations(group: h5py.Group) -> tuple[CalibrationRecord, ...]:
    """The calibration records embedded under ``group`` (see ``builder.embed_calibrations``)."""
    records = []
    for sub in group.values():
        values = {k: (float(v) if isinstance(v, int | float) else v)
                  for k, v in _group_values(sub).items()}
        units = {k: _text(sub[k].attrs["units"]) for k in values if "units" in sub[k].attrs}
        attrs = {k: _text(sub.attrs[k]) for k in ("kind", "id", "created_utc", "source")}
        records.append(CalibrationRecord(values=values, units=units, **attrs))
    return tuple(records)


@dataclass(frozen=True)
class RunData:
    """The completed points of one run file and its description (SI units).

    ``f_hz`` in Hz; ``mass`` complex kg (``M1 + i M2``), ``mass_std`` kg; ``time_s`` s;
    ``force`` N, ``accel1``/``accel2`` m/s^2, ``drive`` V (complex phasors); ``quality`` maps
    each quality dataset name to its array; ``sample``, ``plan``, ``settings`` and
    ``instruments`` are the stored fields; ``run`` holds run_id, status, completed_points,
    planned_points, layout_version, start_time, end_time, resume_count and metadata;
    ``calibration_from`` maps each embedded record's id to the first point it applies to (0
    unless a resume changed the calibration).
    """

    path: str
    f_hz: np.ndarray
    mass: np.ndarray
    mass_std: np.ndarray
    time_s: np.ndarray
    force: np.ndarray
    accel1: np.ndarray
    accel2: np.ndarray
    drive: np.ndarray
    quality: Mapping[str, np.ndarray] = field(default_factory=dict)
    sample: Mapping[str, object] = field(default_factory=dict)
    plan: Mapping[str, object] = field(default_factory=dict)
    settings: Mapping[str, object] = field(default_factory=dict)
    instruments: Mapping[str, str] = field(default_factory=dict)
    calibrations: tuple[CalibrationRecord, ...] = ()
    calibration_from: Mapping[str, int] = field(default_factory=dict)
    run: Mapping[str, object] = field(default_factory=dict)

    def calibration_in_force(self, kind: str) -> CalibrationRecord | None:
        """The record of ``kind`` that applies to the last points (the one a resume changed
        to, if any; see ``calibration_from``)."""
        records = [r for r in self.calibrations if r.kind == kind]
        return max(records, key=lambda r: self.calibration_from.get(r.id, 0), default=None)

    def __post_init__(self):
        arrays = [self.f_hz, self.mass, self.mass_std, self.time_s, self.force, self.accel1,
                  self.accel2, self.drive, *self.quality.values()]
        for arr in arrays:
            arr.setflags(write=False)

    @property
    def status(self) -> str:
        """"completed", "aborted", "failed", or "running" (being written, or interrupted)."""
        return str(self.run["status"])

    @property
    def completed_points(self) -> int:
        return int(self.run["completed_points"])

    @property
    def branch(self) -> LoadBranch | None:
        """Branch of the stress path the run was measured on (None: unknown)."""
        return read_branch(self.sample.get("direction", ""), f"run file {self.path}")


def _open(path: Path, swmr: bool) -> h5py.File:
    if not path.is_file():
        raise StorageError(f"run file {path} does not exist; check the path")
    try:
        if swmr:
            return h5py.File(path, "r", libver="latest", swmr=True)
        return h5py.File(path, "r")
    except OSError as exc:
        if not swmr and _OPEN_FOR_WRITE in str(exc):
            # A live or killed SWMR writer leaves this flag; SWMR readers may still read.
            return _open(path, swmr=True)
        hint = ("its write flag is set and it is not a SWMR run file: run `h5clear -s` on it"
                if _OPEN_FOR_WRITE in str(exc) else
                "it is not an HDF5 run file or it is truncated: check the path or restore a copy")
        raise StorageError(f"cannot open {path} ({exc}); {hint}") from None


def _layout_version(f: h5py.File, path: Path) -> str:
    try:
        version = _text(f.attrs.get("layout_version", ""))
    except (OSError, RuntimeError) as exc:  # a damaged root object header
        raise StorageError(f"{path} is damaged ({exc!r}); restore it from a copy or "
                           "re-import its data") from None
    if version not in layout.READABLE_VERSIONS:
        raise StorageError(f"{path} is not an effmass run file of layout "
                           f"{' or '.join(layout.READABLE_VERSIONS)} "
                           f"(layout_version {version!r}); convert it with `effmass import` "
                           "or open it with a matching version")
    return version


def _damaged(path: Path, exc: BaseException) -> StorageError:
    return StorageError(f"{path} is damaged or incomplete ({exc!r}); restore it from a "
                        "copy or re-import its data")


def _read(f: h5py.File, path: Path) -> RunData:
    version = _layout_version(f, path)
    try:
        n = int(f[layout.COMPLETED_POINTS][()])
        point = {p.path: f[p.path][:n] for p in layout.MASS_FIELDS + layout.MEASUREMENT_FIELDS}
        quality = {name: item[:n] for name, item in f[layout.QUALITY].items()}
        run = {
            "run_id": _text(f[layout.ENTRY].attrs.get("run_id", "")),
            "status": _text(f[layout.STATUS][()]),
            "completed_points": n,
            "planned_points": int(f[layout.PLAN_FREQUENCIES].shape[0]),
            "layout_version": version,
            "start_time": _text(f[layout.ENTRY].attrs.get("start_time", "")),
            "end_time": _text(f[layout.END_TIME][()]),
            "resume_count": int(f[layout.RESUME_COUNT][()]),
            "metadata": json.loads(f[layout.RUN].attrs.get("metadata_json", "{}")),
            "raw_records": layout.RAW in f,
        }
        instruments = {name: _text(group["identity"][()])
                       for name, group in f[layout.INSTRUMENT].items()
                       if isinstance(group, h5py.Group) and "identity" in group}
        return RunData(
            path=str(path),
            f_hz=point[layout.FREQUENCY.path],
            mass=point[layout.M1.path] + 1j * point[layout.M2.path],
            mass_std=point[layout.M_STD.path],
            time_s=point[layout.TIME.path],
            force=point[layout.FORCE.path],
            accel1=point[layout.ACCEL1.path],
            accel2=point[layout.ACCEL2.path],
            drive=point[layout.DRIVE.path],
            quality=quality,
            sample=_group_values(f[layout.SAMPLE]),
            plan=_group_values(f[f"{layout.INSTRUMENT}/plan"]),
            settings=_group_values(f[f"{layout.INSTRUMENT}/settings"]),
            instruments=instruments,
            calibrations=read_calibrations(f[layout.CALIBRATION]),
            calibration_from={_text(sub.attrs["id"]): int(sub.attrs.get(layout.FROM_POINT, 0))
                              for sub in f[layout.CALIBRATION].values()},
            run=run,
        )
    # HDF5 reports checksum and heap damage as RuntimeError, the rest as OSError/KeyError.
    except (KeyError, OSError, RuntimeError, ValueError, TypeError, CalibrationError) as exc:
        raise _damaged(path, exc) from None


def read_run(path) -> RunData:
    """Read the completed points of a run file.

    Parameters
    ----------
    path : path-like
        A run file (complete, aborted, being written, or left by a killed writer).

    Returns
    -------
    RunData

    Raises
    ------
    StorageError
        Naming the file, if it is missing, not HDF5, not a run file, or damaged.
    """
    path = Path(path)
    with _open(path, swmr=False) as f:
        return _read(f, path)


def read_mass_curve(path) -> tuple[np.ndarray, np.ndarray]:
    """The frequencies (Hz) and complex mass (kg, ``M1 + i M2``) of the completed points of
    run file ``path``, and nothing else: what an overlay of the run needs, at a fraction of
    :func:`read_run`'s cost (which reads every group).

    Raises
    ------
    StorageError
        As :func:`read_run`.
    """
    path = Path(path)
    with _open(path, swmr=False) as f:
        _layout_version(f, path)
        try:
            n = int(f[layout.COMPLETED_POINTS][()])
            return (f[layout.FREQUENCY.path][:n],
                    f[layout.M1.path][:n] + 1j * f[layout.M2.path][:n])
        except (KeyError, OSError, RuntimeError, ValueError, TypeError) as exc:
            raise _damaged(path, exc) from None


@dataclass(frozen=True)
class RawRecord:
    """The raw record a stored point was measured from: ``volts`` by signal role (V at the
    scope), sampled every ``dt`` s."""

    index: int
    dt: float
    volts: Mapping[str, np.ndarray]


def read_raw_record(path, index: int) -> RawRecord | None:
    """The raw record of stored point ``index`` of run file ``path`` (None if the run does
    not keep raw records or holds none for that point).

    Raises
    ------
    StorageError
        As :func:`read_run`, or if ``index`` is not a stored point.
    """
    path = Path(path)
    with _open(path, swmr=False) as f:
        n = int(f[layout.COMPLETED_POINTS][()])
        if not 0 <= int(index) < n:
            raise StorageError(f"{path} holds points 0..{n - 1}; point {index} is not stored")
        if layout.RAW not in f:
            return None
        length = int(f[layout.RAW_LENGTH.path][index])
        if length <= 0:
            return None
        start = int(f[layout.RAW_START.path][index])
        volts = {}
        for role in f[layout.RAW].attrs["roles"]:
            dset = f[layout.raw_channel(_text(role))]
            if dset.shape[0] >= start + length:
                samples = dset[start:start + length]
                if np.isfinite(samples).all():   # a role not recorded is NaN-filled
                    volts[_text(role)] = samples
        return RawRecord(int(index), float(f[layout.RAW_DT.path][index]), volts)


def dataset_units(path, datasets: Mapping[str, str]) -> dict[str, str]:
    """The ``units`` attribute of datasets of run file ``path``.

    Parameters
    ----------
    path : path-like
        A run file (it may be being written).
    datasets : mapping of key -> dataset path
        What to look up, e.g. ``{"M1": layout.M1.path}``.

    Returns
    -------
    dict of key -> unit text

    Raises
    ------
    StorageError
        The file cannot be opened or a dataset has no ``units`` attribute.
    """
    path = Path(path)
    try:
        with _open(path, swmr=True) as f:
            return {key: _text(f[source].attrs["units"]) for key, source in datasets.items()}
    except (OSError, KeyError) as exc:
        raise StorageError(f"{path} has no readable units for {sorted(datasets)} ({exc}); "
                           "it is damaged or not a run file: restore it or re-import it") from None


class LiveRun:
    """Watch a run file while it is written (SWMR reader, e.g. for a live plot).

    Use as a context manager; call :meth:`refresh` to pick up new points, then
    :meth:`read` for the data so far.
    """

    def __init__(self, path):
        self.path = Path(path)
        self._file = _open(self.path, swmr=True)
        self._counter = self._file[layout.COMPLETED_POINTS]

    def refresh(self) -> int:
        """Reload the file's metadata; returns the number of completed points."""
        try:
            self._counter.id.refresh()
            self._file[layout.STATUS].id.refresh()
            for name in (layout.MASS, layout.MEASUREMENT, layout.QUALITY):
                for item in self._file[name].values():
                    if isinstance(item, h5py.Dataset):
                        item.id.refresh()
            return int(self._counter[()])
        except (OSError, KeyError) as exc:
            raise StorageError(f"lost the live run {self.path} ({exc}); reopen it") from None

    def read(self) -> RunData:
        """The points completed at the last :meth:`refresh`."""
        return _read(self._file, self.path)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> LiveRun:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
