"""Calibration records: what a calibration found, with an id every run that uses it cites.

A record is a kind (``"cup_mass"``, ``"press"``, ``"sensor_check"``), named values (numbers,
1-D arrays of numbers, or text), the unit of every numeric value, and where it came from.
Records are saved as JSON next to a campaign and embedded in every run file that uses them
(``app.storage.builder`` writes them as an HDF5 group), so a run file stands on its own. The
calibrations make records and storage keeps them: this module sits below both.
"""

from __future__ import annotations

import json
import math
import os
import uuid
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from effmass.app.errors import CalibrationError

KINDS = ("cup_mass", "press", "sensor_check")


def utc_now() -> str:
    """The current time as an ISO 8601 UTC string (seconds)."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def read_json(path: Path, what: str, error: type[Exception] = CalibrationError) -> dict:
    """The JSON object in ``path``; ``error`` (naming ``what`` and the file) if it is not one."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror}; check the path") from None
    except json.JSONDecodeError as exc:
        raise error(f"{what} {path} is not valid JSON ({exc.msg} at line {exc.lineno}); "
                    "restore it from a copy") from None
    if not isinstance(data, dict):
        raise error(f"{what} {path} holds no JSON object; restore it from a copy")
    return data


def write_json(path: Path, data: dict, what: str, error: type[Exception] = CalibrationError) -> None:
    """Write ``data`` to ``path`` atomically (temporary file + rename)."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        raise error(f"cannot write {what} {path}: {exc.strerror}; check free space and that "
                    "the folder exists and is writable") from None


def _checked_value(kind: str, name: str, value):
    if isinstance(value, str):
        return value
    arr = np.array(value, dtype=float)
    if arr.ndim > 1:
        raise CalibrationError(f"{kind} record value {name!r} has shape {arr.shape}; "
                               "store scalars or 1-D arrays")
    if arr.ndim == 0:
        return float(arr)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class CalibrationRecord:
    """One calibration's result.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    values : Mapping[str, float | str | array_like]
        The results: numbers, 1-D numeric arrays (stored read-only) or text.
    units : Mapping[str, str]
        The unit of every numeric value (``"1"`` for dimensionless).
    source : str
        Where the data came from (run file, press CSV, operator entry).
    id : str
        A UUID; runs cite the record by it.
    created_utc : str
        ISO 8601 creation time.
    """

    kind: str
    values: Mapping[str, object]
    units: Mapping[str, str]
    source: str = ""
    id: str = field(default_factory=lambda: str(uuid.uuid4()))
    created_utc: str = field(default_factory=utc_now)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise CalibrationError(f"calibration kind {self.kind!r} is unknown; use one of {KINDS}")
        values = {str(k): _checked_value(self.kind, k, v) for k, v in self.values.items()}
        missing = [k for k, v in values.items() if not isinstance(v, str) and k not in self.units]
        if missing:
            raise CalibrationError(f"{self.kind} record has no unit for {missing}; "
                                   "give every numeric value a unit")
        try:
            uuid.UUID(str(self.id))
        except ValueError:
            raise CalibrationError(f"calibration id {self.id!r} is not a UUID") from None
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "units", {str(k): str(v) for k, v in self.units.items()})
        object.__setattr__(self, "id", str(self.id))

    def __eq__(self, other) -> bool:
        if not isinstance(other, CalibrationRecord):
            return NotImplemented
        same = (self.id, self.kind, self.created_utc, self.source, self.units) == \
            (other.id, other.kind, other.created_utc, other.source, other.units)
        return same and self.values.keys() == other.values.keys() and all(
            np.array_equal(v, other.values[k], equal_nan=not isinstance(v, str))
            for k, v in self.values.items())

    def __hash__(self) -> int:
        return hash(self.id)

    def number(self, name: str) -> float:
        """A scalar value (CalibrationError naming the record if it is absent or not scalar)."""
        value = self.values.get(name)
        if not isinstance(value, float):
            raise CalibrationError(f"{self.kind} calibration {self.id} has no number {name!r}; "
                                   "redo the calibration with this version")
        return value

    def array(self, name: str) -> np.ndarray:
        """A 1-D array value (CalibrationError if it is absent)."""
        value = self.values.get(name)
        if not isinstance(value, np.ndarray):
            raise CalibrationError(f"{self.kind} calibration {self.id} has no array {name!r}; "
                                   "redo the calibration with this version")
        return value

    def to_dict(self) -> dict:
        """A JSON-ready dict (arrays as lists; NaN as null)."""
        def plain(v):
            if isinstance(v, np.ndarray):
                return [None if math.isnan(x) else x for x in v.tolist()]
            if isinstance(v, float) and math.isnan(v):
                return None
            return v
        return {"id": self.id, "kind": self.kind, "created_utc": self.created_utc,
                "source": self.source, "units": dict(self.units),
                "values": {k: plain(v) for k, v in self.values.items()}}

    @classmethod
    def from_dict(cls, data: Mapping, origin: str = "calibration record") -> CalibrationRecord:
        """Rebuild a record from :meth:`to_dict` output; CalibrationError on a bad layout."""
        try:
            values = {k: (np.array([math.nan if x is None else x for x in v], dtype=float)
                          if isinstance(v, list) else (math.nan if v is None else v))
                      for k, v in data["values"].items()}
            return cls(kind=data["kind"], values=values, units=data["units"],
                       source=data.get("source", ""), id=data["id"],
                       created_utc=data["created_utc"])
        except (KeyError, TypeError, AttributeError, ValueError) as exc:
            raise CalibrationError(f"{origin} is not a valid calibration record ({exc!r}); "
                                   "redo the calibration or restore the file") from None

    def save(self, path) -> Path:
        """Write the record as JSON to ``path``; returns the path."""
        path = Path(path)
        write_json(path, self.to_dict(), "calibration")
        return path

    @classmethod
    def load(cls, path) -> CalibrationRecord:
        """Read a record saved by :meth:`save`."""
        return cls.from_dict(read_json(Path(path), "calibration"), origin=str(path))
