"""Crash-safe HDF5 run writer: stores every point of a run as it arrives.

:meth:`RunFileWriter.begin` builds the whole file (``app.storage.builder``); each point given to
:meth:`RunFileWriter.add_point` is written and flushed, then the ``completed_points`` counter is
raised and flushed, so a reader (live with ``swmr=True``, or after a ``kill -9``) always finds at
least every point before the last flush. :meth:`RunFileWriter.resume` reopens an interrupted
file and says where to continue. One process writes a file at a time (``app.storage.lock``).

The writer knows run files, not the runner: ``app.recording.RunRecorder`` turns the runner's
events into these calls.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Iterable, Mapping
from pathlib import Path

import h5py
import numpy as np

from effmass.app.errors import StorageError
from effmass.app.records import CalibrationRecord, utc_now
from effmass.app.storage import layout
from effmass.app.storage.builder import (
    RunHeader,
    as_record,
    checked_target,
    create_run_file,
    embed_calibrations,
    fill_value,
    point_fields,
    storage_errors,
)
from effmass.app.storage.lock import WriteLock
from effmass.app.storage.sample import LoadState, Sample
from effmass.app.storage.superblock import clear_write_flags, write_flags_set


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


MAX_PENDING_S = 0.05
"""Longest time a received point waits to be written when events keep arriving (s)."""
MIN_WRITE_INTERVAL_S = 0.02
"""Shortest time between two writes when the event bus runs idle (s): a fast simulated sweep
delivers a point every few ms, and one write per point would cost more than the sweep."""


class RunFileWriter:
    """Writer of one run file.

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
        to those the header given to :meth:`begin` carries.
    overwrite : bool
        Replace an existing file instead of refusing.

    Raises
    ------
    StorageError
        If the folder is missing or read-only, or the file exists and ``overwrite`` is false.
    """

    def __init__(self, path, sample: Sample, load: LoadState = LoadState(),
                 calibrations: Iterable = (), overwrite: bool = False):
        self._setup(checked_target(path, overwrite), sample, load,
                    [as_record(c) for c in calibrations])

    def _setup(self, path: Path, sample: Sample | None, load: LoadState | None,
               records: list[CalibrationRecord]) -> None:
        self.path = path
        self.sample = sample
        self.load = load
        self._calibrations = records
        self._lock = WriteLock(path)
        self._file: h5py.File | None = None
        self._datasets: dict[str, h5py.Dataset] = {}
        self._n = 0
        self._pending: dict[int, dict[str, object]] = {}
        self._pending_raw: dict[int, tuple[float, Mapping[str, np.ndarray]]] = {}
        self._raw_index: dict[str, h5py.Dataset] = {}
        self._raw_samples: dict[str, h5py.Dataset] = {}
        self._raw_end = 0       # samples queued or stored
        self._raw_written = 0   # samples on disk
        self._raw_tail: dict[str, list[np.ndarray]] = {}
        self._raw_waiting: list[tuple[int, int, int, float]] = []
        self._pending_since = 0.0
        self._written_at = -float("inf")
        self.completed_points = 0
        self.resume_index = 0
        self.status = "created"

    # -- resuming -------------------------------------------------------------------------
    @classmethod
    def resume(cls, path, frequencies_hz, new_calibrations: Iterable = ()) -> RunFileWriter:
        """Reopen an interrupted run file to continue it.

        Parameters
        ----------
        path : path-like
            A run file this writer created whose status is not "completed".
        frequencies_hz : array_like
            The plan's frequencies in Hz; they must equal the file's plan.
        new_calibrations : iterable
            Calibration records that replace the file's from the resume point on (e.g. a new
            cup mass): embedded with that point as their ``from_point``.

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
            writer._reopen(np.asarray(frequencies_hz, dtype=float),
                           [as_record(c) for c in new_calibrations])
        except BaseException:
            writer._close_file()
            writer._lock.release()
            raise
        return writer

    def _reopen(self, frequencies_hz: np.ndarray, new_records: list) -> None:
        with storage_errors(self.path, "reopening"):
            if write_flags_set(self.path):
                clear_write_flags(self.path)  # left by a killed writer; we hold the lock
            try:
                self._file = h5py.File(self.path, "r+", libver="latest")
            except OSError as exc:
                raise StorageError(f"{self.path} cannot be opened as HDF5 ({exc}); it is not "
                                   "a run file or is damaged: start the run again") from None
        f = self._file
        version = _text(f.attrs.get("layout_version", ""))
        if version not in layout.READABLE_VERSIONS or layout.COMPLETED_POINTS not in f:
            raise StorageError(f"{self.path} is not a run file of layout "
                               f"{' or '.join(layout.READABLE_VERSIONS)} (found {version!r}); "
                               "start a new run")
        planned = self._check_plan(frequencies_hz)
        status = _text(f[layout.STATUS][()])
        if status == "completed":
            raise StorageError(f"{self.path} is complete already; nothing to resume")
        self._n = planned.size
        self._datasets = {p.path: f[p.path] for p in point_fields()}
        self.completed_points = self.resume_index = int(f[layout.COMPLETED_POINTS][()])
        self._open_raw()
        if new_records:
            # Groups and attributes cannot be added once SWMR writing has started.
            embed_calibrations(f[layout.CALIBRATION], new_records, from_point=self.resume_index)
            for holder in (f.attrs, f[layout.RUN].attrs):
                holder["layout_version"] = layout.LAYOUT_VERSION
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

    # -- the run ------------------------------------------------------------------------
    def begin(self, header: RunHeader, resume_index: int = 0) -> None:
        """Create the run file for ``header`` (its calibration records added to the writer's),
        or, on a writer from :meth:`resume`, check that ``header`` continues the file's run.

        Raises
        ------
        StorageError
            The plan differs from a resumed file's, ``resume_index`` lies beyond its stored
            points, another process writes the file, or it cannot be created.
        """
        if self._file is not None:
            self._check_plan(header.frequencies_hz)
            if resume_index > self.completed_points:
                raise StorageError(f"the runner resumes at point {resume_index} but "
                                   f"{self.path} holds {self.completed_points}; resume at "
                                   f"index {self.completed_points}")
            return
        header = dataclasses.replace(header, records=self._calibrations + list(header.records))
        self._lock.acquire(self.path)
        try:
            with storage_errors(self.path, "creating"):
                self._file = create_run_file(self.path, header, self.sample, self.load, swmr=True)
        except BaseException:
            self._lock.release()
            raise
        self._datasets = {p.path: self._file[p.path] for p in point_fields()}
        self._n = header.frequencies_hz.size
        self._open_raw()
        self.status = "running"

    def _open_raw(self) -> None:
        """The raw-record datasets, if the run keeps them; raw samples of points beyond the
        stored ones (written before a crash, their point not counted) are written over."""
        f = self._file
        if layout.RAW not in f:
            return
        self._raw_index = {p.path: f[p.path] for p in layout.RAW_INDEX_FIELDS}
        self._raw_samples = {_text(role): f[layout.raw_channel(_text(role))]
                             for role in f[layout.RAW].attrs["roles"]}
        n = self.completed_points
        start = self._raw_index[layout.RAW_START.path][:n]
        length = self._raw_index[layout.RAW_LENGTH.path][:n]
        kept = length > 0
        self._raw_end = int((start[kept] + length[kept]).max()) if kept.any() else 0
        # The chunk the next samples go into is written again whole: its stored part waits.
        self._raw_written = self._raw_end // layout.RAW_CHUNK * layout.RAW_CHUNK
        self._raw_tail = {}
        for role, dset in self._raw_samples.items():
            stored = dset[self._raw_written:min(self._raw_end, dset.shape[0])]
            gap = np.full(self._raw_end - self._raw_written - stored.size, np.nan,
                          layout.RAW_SAMPLE_DTYPE)
            self._raw_tail[role] = [stored, gap]

    @property
    def keeps_raw_records(self) -> bool:
        return bool(self._raw_samples)

    def add_raw(self, index: int, dt: float, volts: Mapping[str, np.ndarray]) -> None:
        """Queue the raw record of point ``index`` (``volts`` by signal role, V; ``dt`` its
        sample interval, s), written with the points; ignored unless the run keeps them."""
        if self._raw_samples:
            self._pending_raw[int(index)] = (float(dt), volts)

    def add_point(self, index: int, values: Mapping[str, object]) -> None:
        """Queue point ``index`` for writing: ``values`` maps per-point dataset paths
        (``layout.M1.path``, ...) to its value (None or absent: left unmeasured).

        Raises
        ------
        StorageError
            Before :meth:`begin`, or if ``index`` does not follow the points received.
        """
        if self._file is None:
            raise StorageError(f"a point arrived before the run started for {self.path}; "
                               "subscribe the writer before the runner starts")
        i = int(index)
        received = max(self.completed_points, max(self._pending, default=-1) + 1)
        if not 0 <= i < self._n or i > received:
            raise StorageError(f"point index {i} does not follow the {received} "
                               f"points stored in {self.path} (plan of {self._n}); "
                               "resume the runner at the stored count")
        if not self._pending:
            self._pending_since = time.monotonic()
        self._pending[i] = dict(values)
        if time.monotonic() - self._pending_since >= MAX_PENDING_S:
            self.flush()

    def idle(self) -> None:
        """Write and flush the points received so far, unless the last write was less than
        ``MIN_WRITE_INTERVAL_S`` ago. Called whenever the event bus has no further event
        queued (``app.recording.RunRecorder``): at real-time pace every point is flushed on its own; points that come
        faster go in blocks."""
        if time.monotonic() - self._written_at >= MIN_WRITE_INTERVAL_S:
            self.flush()

    def flush(self) -> None:
        """Write and flush every point (and raw record) received and not yet stored."""
        if self._pending_raw and self._file is not None:
            self._write_raw()
        if not self._pending or self._file is None:
            return
        indices = sorted(self._pending)
        first, last = indices[0], indices[-1]
        with storage_errors(self.path, f"writing points {first}..{last} to",
                             self.completed_points):
            contiguous = last - first + 1 == len(indices)
            for path, dset in self._datasets.items():
                fill = fill_value(dset.dtype)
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

    def _write_raw(self, final: bool = False) -> None:
        """Append the queued raw records. Compressed chunks are written whole, once (a chunk
        rewritten at every flush leaves its old copy as dead space: 6.6 bytes per float32
        sample against 1.8, docs/bench/raw_records.md), so samples wait in memory up to a
        chunk boundary, the rest at close (``final``). A record's index entries are written only once its samples
        are on disk: a record is stored whole or its point has none."""
        chunk = layout.RAW_CHUNK
        for i in sorted(self._pending_raw):
            dt, volts = self._pending_raw[i]
            length = len(next(iter(volts.values())))
            for role, tail in self._raw_tail.items():
                tail.append(np.asarray(volts[role], dtype=layout.RAW_SAMPLE_DTYPE)
                            if role in volts else np.full(length, np.nan, layout.RAW_SAMPLE_DTYPE))
            self._raw_waiting.append((i, self._raw_end, length, dt))
            self._raw_end += length
        self._pending_raw.clear()
        upto = self._raw_end if final else self._raw_end // chunk * chunk
        if upto <= self._raw_written:
            return
        with storage_errors(self.path, "writing raw records to", self.completed_points):
            for role, tail in self._raw_tail.items():
                samples = np.concatenate(tail)
                dset = self._raw_samples[role]
                dset.resize((max(dset.shape[0], upto),))
                dset[self._raw_written:upto] = samples[:upto - self._raw_written]
                self._raw_tail[role] = [samples[upto - self._raw_written:]]
            index = self._raw_index
            waiting = []
            for i, start, length, dt in self._raw_waiting:
                if start + length > upto:
                    waiting.append((i, start, length, dt))
                    continue
                index[layout.RAW_START.path][i] = start
                index[layout.RAW_LENGTH.path][i] = length
                index[layout.RAW_DT.path][i] = dt
            self._raw_waiting = waiting
        self._raw_written = upto

    # -- the end --------------------------------------------------------------------------
    def close(self, status: str | None = None) -> None:
        """Store the final ``status`` (if given) and close; without it the file stays
        "running", which readers treat as interrupted and :meth:`resume` continues."""
        if self._file is None:
            return
        try:
            self.flush()
            if self._raw_samples:
                self._write_raw(final=True)
                self._file.flush()
            if status is not None:
                final = status if status in layout.STATUSES else "failed"
                with storage_errors(self.path, "closing", self.completed_points):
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
            self._raw_index, self._raw_samples = {}, {}

    def __enter__(self) -> RunFileWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
