"""Force gauge and accelerometers: calibration data and volts <-> SI conversion.

Volts at the digitizer = physical value x sensitivity x conditioner gain, so
``to_si(v) = v / (sensitivity * gain)`` and ``to_volts(x) = x * sensitivity * gain``
(sensitivities kept in SI: V/N and V/(m/s^2)). The sensor file (TOML, see
docs/CONFIG_FORMATS.md) has tables ``[force]``, ``[accel1]``, ``[accel2]`` with ``model``,
``serial``, the sensitivity (``sensitivity_mv_per_n`` for the force gauge;
``sensitivity_mv_per_ms2`` or ``sensitivity_mv_per_g`` with g = 9.80665 m/s^2 for the
accelerometers), optional ``conditioner_gain`` (default 1) and optional digitizer
``channel`` (default 1, 2, 3).
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from effmass.common.checks import positive
from effmass.drivers.errors import SensorFileError
from effmass.drivers.units import STANDARD_GRAVITY

ROLES = ("force", "accel1", "accel2")
# Plausible ranges: ICP force gauges and accelerometers span about 0.01 mV/N .. 10 V/N and
# 0.01 mV/g .. 10 V/g, conditioners 0.01 .. 1000 V/V; the bounds leave a wide margin. A value
# outside is a typo or a unit slip that would turn every reading into nonsense (a force of
# 1e-300 N, M = -M_c everywhere) without any error.
SENSITIVITY_RANGE_V = (1e-8, 1e3)
"""Accepted sensitivity, V per SI unit (V/N, V/(m/s^2))."""
GAIN_RANGE = (1e-4, 1e5)
"""Accepted conditioner gain, V/V."""
DEFAULT_CHANNELS = {"force": 1, "accel1": 2, "accel2": 3}


@dataclass(frozen=True)
class Transducer:
    """A calibrated sensor behind a conditioner channel.

    Attributes
    ----------
    model, serial : str
        From the calibration certificate.
    sensitivity_v_per_unit : float
        Sensitivity in V per SI unit of the measured quantity (V/N, V/(m/s^2)).
    conditioner_gain : float
        Gain of the conditioner channel, V/V.
    channel : int
        Digitizer channel it is wired to.
    """

    UNIT: ClassVar[str] = ""

    model: str
    serial: str
    sensitivity_v_per_unit: float
    conditioner_gain: float = 1.0
    channel: int = 1

    @property
    def volts_per_unit(self) -> float:
        """Overall scale factor at the digitizer, V per SI unit."""
        return self.sensitivity_v_per_unit * self.conditioner_gain

    def to_si(self, volts):
        """Digitizer volts (array, scalar or phasor) -> physical value in ``UNIT``."""
        return np.asarray(volts) / self.volts_per_unit

    def to_volts(self, value):
        """Physical value in ``UNIT`` -> volts at the digitizer."""
        return np.asarray(value) * self.volts_per_unit


@dataclass(frozen=True)
class ForceGauge(Transducer):
    """ICP force sensor between shaker and cup (values in N)."""

    UNIT: ClassVar[str] = "N"


@dataclass(frozen=True)
class Accelerometer(Transducer):
    """ICP accelerometer on the cup (values in m/s^2)."""

    UNIT: ClassVar[str] = "m/s^2"


@dataclass(frozen=True)
class SensorSet:
    """The three sensors of the rig."""

    force: ForceGauge
    accel1: Accelerometer
    accel2: Accelerometer

    @property
    def channels(self) -> dict[str, int]:
        """Digitizer channel per role."""
        return {role: getattr(self, role).channel for role in ROLES}

    def with_channels(self, **channels: int) -> SensorSet:
        """A copy with the channels from the rig config (``force=1, accel1=2, ...``)."""
        return replace(self, **{role: replace(getattr(self, role), channel=ch)
                                for role, ch in channels.items()})

    def to_si(self, volts: Mapping[int, object]) -> dict[str, np.ndarray]:
        """Convert per-channel volts (e.g. ``Capture.volts`` or phasors) to SI per role.

        Returns
        -------
        dict
            ``{"force": N, "accel1": m/s^2, "accel2": m/s^2}``.
        """
        return {role: getattr(self, role).to_si(volts[getattr(self, role).channel])
                for role in ROLES}


def _fail(path: Path, sensor: str, message: str) -> SensorFileError:
    return SensorFileError(sensor, f"sensor file {path}: [{sensor}] {message}; fix the file "
                           "(format in docs/CONFIG_FORMATS.md).")


def _positive(path: Path, role: str, key: str, value, bounds, scale: float = 1.0) -> float:
    """``value * scale`` if ``value`` is a number and ``value * scale`` lies within ``bounds``."""
    number = positive(value, key, lambda message: _fail(path, role, message))
    low, high = (b / scale for b in bounds)
    if not low <= number <= high:
        raise _fail(path, role, f"{key} = {value!r} is implausible (outside {low:.3g}..{high:.3g}); "
                    "copy it from the calibration certificate in the unit of the key")
    return number * scale


def _sensitivity_v(path: Path, role: str, table: Mapping) -> float:
    if role == "force":
        scales = {"sensitivity_mv_per_n": 1e-3}
    else:
        scales = {"sensitivity_mv_per_ms2": 1e-3, "sensitivity_mv_per_g": 1e-3 / STANDARD_GRAVITY}
    given = [key for key in scales if key in table]
    if len(given) != 1:
        what = "gives both " if given else "lacks "
        raise _fail(path, role, what + " or ".join(scales))
    key = given[0]
    return _positive(path, role, key, table[key], SENSITIVITY_RANGE_V, scales[key])


def _text(path: Path, role: str, table: Mapping, key: str) -> str:
    if key not in table:
        raise _fail(path, role, f"lacks {key}")
    if not isinstance(table[key], str):
        raise _fail(path, role, f"{key} must be a string, got {table[key]!r}")
    return table[key]


def _sensor(path: Path, role: str, document: Mapping):
    table = document.get(role)
    if not isinstance(table, Mapping):
        raise _fail(path, role, "table is missing")
    channel = table.get("channel", DEFAULT_CHANNELS[role])
    if isinstance(channel, bool) or channel not in (1, 2, 3, 4):
        raise _fail(path, role, f"channel must be 1-4, got {channel!r}")
    kind = ForceGauge if role == "force" else Accelerometer
    return kind(model=_text(path, role, table, "model"),
                serial=_text(path, role, table, "serial"),
                sensitivity_v_per_unit=_sensitivity_v(path, role, table),
                conditioner_gain=_positive(path, role, "conditioner_gain",
                                           table.get("conditioner_gain", 1.0), GAIN_RANGE),
                channel=channel)


def load_sensor_file(path: str | Path) -> SensorSet:
    """Read the sensor file.

    Parameters
    ----------
    path : str or Path
        TOML file with ``[force]``, ``[accel1]``, ``[accel2]``.

    Returns
    -------
    SensorSet

    Raises
    ------
    SensorFileError
        Missing or unreadable file, invalid TOML, a missing table or key, or a
        non-positive sensitivity or gain; the message names file, sensor and key.
    """
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SensorFileError("sensor file", f"cannot read sensor file {path}: "
                              f"{exc.strerror or exc}; check the [sensors] file entry of "
                              "the rig config.") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, ValueError) as exc:
        # ValueError: an integer of more than 4300 digits, which tomllib refuses to read.
        raise SensorFileError("sensor file", f"sensor file {path} is not valid TOML: {exc}; "
                              "fix the file (format in docs/CONFIG_FORMATS.md).") from exc
    return SensorSet(*(_sensor(path, role, document) for role in ROLES))
