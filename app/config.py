"""The rig configuration file (TOML, format in docs/CONFIG_FORMATS.md).

Safety limits of the shaker have no defaults: a rig without them written down is refused.
Unknown keys are refused too, so a misspelt limit cannot silently fall back to nothing.
"""

from __future__ import annotations

import tomllib
from dataclasses import MISSING, dataclass, fields
from pathlib import Path

from effmass.app.errors import ConfigError
from effmass.common.checks import positive
from effmass.drivers.errors import LimitError
from effmass.drivers.shaker_limits import ShakerLimits

_TYPES = {"float": (float, int), "int": (int,), "str": (str,)}


@dataclass(frozen=True)
class GeneratorConfig:
    resource: str
    timeout_s: float = 2.0


@dataclass(frozen=True)
class ShakerConfig:
    """``[shaker]``: the power amplifier's gain (V/V) and the shaker's hard limits, one flat table."""

    amplifier_gain: float
    limits: ShakerLimits


@dataclass(frozen=True)
class DigitizerConfig:
    resource: str
    timeout_s: float = 5.0
    force_channel: int = 1
    accel1_channel: int = 2
    accel2_channel: int = 3
    drive_channel: int = 4  # 0: drive monitor not connected


@dataclass(frozen=True)
class PressConfig:
    resource: str
    baudrate: int = 115200


@dataclass(frozen=True)
class SensorsConfig:
    file: str


@dataclass(frozen=True)
class ClockConfig:
    kind: str = "real"
    control: str = ""


@dataclass(frozen=True)
class RigConfig:
    """A parsed rig config; ``sensor_file`` is resolved relative to the config file.

    ``press`` is None when the file has no ``[press]`` section (rig without a press).
    """

    path: Path
    generator: GeneratorConfig
    shaker: ShakerConfig
    digitizer: DigitizerConfig
    sensors: SensorsConfig
    clock: ClockConfig
    press: PressConfig | None = None

    @property
    def sensor_file(self) -> Path:
        return (self.path.parent / self.sensors.file).resolve()

    @classmethod
    def load(cls, path) -> RigConfig:
        """Read and validate a rig config.

        Raises
        ------
        ConfigError
            Naming the file and the key for a missing file, a TOML syntax error, a missing
            section or key, an unknown key, a wrong type or an invalid value.
        """
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise ConfigError(f"rig config {path} does not exist; give the path of the rig's "
                              "TOML file (see docs/CONFIG_FORMATS.md)") from None
        except OSError as exc:
            raise ConfigError(f"rig config {path} cannot be read ({exc}); check its permissions") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, ValueError) as exc:
            # ValueError: an integer of more than 4300 digits, which tomllib refuses to read.
            raise ConfigError(f"rig config {path} is not valid UTF-8 TOML ({exc}); "
                              "fix the syntax or the encoding") from None
        unknown = set(data) - {"generator", "shaker", "digitizer", "press", "sensors", "clock"}
        if unknown:
            raise ConfigError(f"rig config {path}: unknown section(s) {sorted(unknown)}; "
                              "check the spelling against docs/CONFIG_FORMATS.md")
        cfg = cls(
            path=path,
            generator=_section(path, data, "generator", GeneratorConfig),
            shaker=_shaker_section(path, data),
            digitizer=_section(path, data, "digitizer", DigitizerConfig),
            sensors=_section(path, data, "sensors", SensorsConfig),
            clock=_section(path, data, "clock", ClockConfig, optional=True) or ClockConfig(),
            press=_section(path, data, "press", PressConfig, optional=True),
        )
        _check_values(cfg)
        return cfg


def _section(path: Path, data: dict, name: str, kind, optional: bool = False):
    values = _values(path, data, name, fields(kind), optional)
    return None if values is None else kind(**values)


def _shaker_section(path: Path, data: dict) -> ShakerConfig:
    gain = [f for f in fields(ShakerConfig) if f.name == "amplifier_gain"]
    values = _values(path, data, "shaker", gain + list(fields(ShakerLimits)))
    try:
        limits = ShakerLimits.from_config(values)
    except LimitError as exc:
        raise ConfigError(f"rig config {path}: {exc.message}") from None
    return ShakerConfig(amplifier_gain=values["amplifier_gain"], limits=limits)


def _values(path: Path, data: dict, name: str, expected, optional: bool = False) -> dict | None:
    """The ``[name]`` table's values, checked against the dataclass fields ``expected``."""
    if name not in data:
        if optional:
            return None
        raise ConfigError(f"rig config {path} has no [{name}] section; add it "
                          "(see docs/CONFIG_FORMATS.md)")
    table = data[name]
    if not isinstance(table, dict):
        raise ConfigError(f"rig config {path}: '{name}' must be a [{name}] section, not a value")
    known = {f.name for f in expected}
    unknown = set(table) - known
    if unknown:
        raise ConfigError(f"rig config {path}: unknown key(s) {sorted(unknown)} in [{name}]; "
                          f"the keys are {sorted(known)}")
    values = {}
    for f in expected:
        if f.name not in table:
            if f.default is MISSING:
                raise ConfigError(f"rig config {path}: [{name}] {f.name} is missing; add it")
            continue
        value = table[f.name]
        if isinstance(value, bool) or not isinstance(value, _TYPES[f.type]):
            raise ConfigError(f"rig config {path}: [{name}] {f.name} = {value!r} should be "
                              f"a {f.type}")
        values[f.name] = float(value) if f.type == "float" else value
    return values


#: Largest plausible values of the numbers positive() alone would let through.
_PLAUSIBLE_MAX = {("generator", "timeout_s"): (3600.0, "s"), ("digitizer", "timeout_s"): (3600.0, "s"),
                  ("shaker", "amplifier_gain"): (1e4, "V/V")}
#: Serial speeds a press link can run at, baud.
_BAUD_RANGE = (50, 4_000_000)
_MAX_RESOURCE_CHARS = 256


def _check_values(cfg: RigConfig) -> None:
    path = cfg.path
    for (section, key), (top, unit) in _PLAUSIBLE_MAX.items():
        value = positive(getattr(getattr(cfg, section), key), f"rig config {path}: [{section}] {key}",
                         ConfigError)
        if value > top:
            raise ConfigError(f"rig config {path}: [{section}] {key} = {value:g} {unit} is beyond "
                              f"{top:g} {unit}; give a real value")
    sections = {"generator": cfg.generator, "digitizer": cfg.digitizer, "press": cfg.press}
    for section, part in sections.items():
        if part is not None and not (0 < len(part.resource.strip()) <= _MAX_RESOURCE_CHARS) \
                or part is not None and "\0" in part.resource:
            raise ConfigError(f"rig config {path}: [{section}] resource = {part.resource[:40]!r} is "
                              f"empty or longer than {_MAX_RESOURCE_CHARS} characters; give the "
                              "instrument's address (e.g. TCPIP0::host::5025::SOCKET)")
    if cfg.press is not None and not _BAUD_RANGE[0] <= cfg.press.baudrate <= _BAUD_RANGE[1]:
        raise ConfigError(f"rig config {path}: [press] baudrate = {cfg.press.baudrate} is not a "
                          f"serial speed ({_BAUD_RANGE[0]}..{_BAUD_RANGE[1]}); the ESM303 runs at 115200")
    channels = {k: getattr(cfg.digitizer, k) for k in
                ("force_channel", "accel1_channel", "accel2_channel", "drive_channel")}
    for key, ch in channels.items():
        if not (0 if key == "drive_channel" else 1) <= ch <= 4:
            raise ConfigError(f"rig config {path}: [digitizer] {key} = {ch} is not a scope "
                              "channel 1..4 (drive_channel may be 0: not connected)")
    used = [ch for ch in channels.values() if ch]
    if len(set(used)) != len(used):
        raise ConfigError(f"rig config {path}: [digitizer] two signals share a channel {channels}; "
                          "give each its own")
    if not cfg.sensor_file.is_relative_to(path.parent.resolve()):
        raise ConfigError(f"rig config {path}: [sensors] file = {cfg.sensors.file!r} lies outside "
                          f"the config's folder {path.parent}; put the sensor file beside rig.toml "
                          "(or below it) and name it relative to it")
    if cfg.clock.kind not in ("real", "simulated"):
        raise ConfigError(f"rig config {path}: [clock] kind = {cfg.clock.kind!r}; use 'real' or 'simulated'")
    # The control port is written in real-time mode too (the simulated operator turns the
    # cap through it); only kind = "simulated" makes runs use it as their clock.
    if cfg.clock.kind == "simulated" or cfg.clock.control:
        host, _, port = cfg.clock.control.rpartition(":")
        if not host or not port.isdigit() or len(cfg.clock.control) > _MAX_RESOURCE_CHARS:
            raise ConfigError(f"rig config {path}: [clock] control = {cfg.clock.control[:40]!r} must be "
                              "'HOST:PORT' of the simulator control port (needed when kind = "
                              "'simulated')")
