"""The simulated rig: plant, clock and the four servers on localhost, plus its rig config.

>>> with SimulatedRig(preset="tungsten", fast=True) as rig:      # doctest: +SKIP
...     config = rig.write_config(tmp_dir)        # rig.toml + sensors.toml for the drivers
...     rig.resources["generator"]                # 'TCPIP0::127.0.0.1::40123::SOCKET'

Servers: generator (33522B, SCPI), digitizer (InfiniiVision-style, SCPI), press (ESM303 +
gauge, CR-terminated), control (simulator control port, SCPI syntax). Port 0 (the default)
picks free ports; ``ports={"generator": 5025, ...}`` asks for fixed ones.
"""

from __future__ import annotations

import dataclasses
import json
import numbers
import time
from pathlib import Path

from effmass.simulators.clock import SimClock
from effmass.simulators.control import ControlDevice
from effmass.simulators.digitizer_emulator import DEFAULT_CHANNEL_MAP, DigitizerEmulator
from effmass.simulators.errors import SimulatorConfigError
from effmass.simulators.faults import FaultPlan
from effmass.simulators.generator_emulator import GeneratorEmulator
from effmass.simulators.line_server import LineServer
from effmass.simulators.plant.press import PressPlant
from effmass.simulators.plant.rig import Plant
from effmass.simulators.plant.sample import SampleModel
from effmass.simulators.plant.scope_frontend import ScopeFrontEnd
from effmass.simulators.press_emulator import PressEmulator
from effmass.simulators.timing import DEFAULT_PROFILE, DeviceTiming, profile

SERVERS = ("generator", "digitizer", "press", "control")
GENERATOR_TIMEOUT_S = 2.0
DIGITIZER_TIMEOUT_S = 5.0
PRESS_BAUDRATE = 115200


PRESETS = ("tungsten", "glass", "steel")
PACKING_PREFIX = "packing:"


def sample_for(name: str, seed: int = 0):
    """The sample called ``name``: a pole-model preset, or ``packing:<material>[:<grains>]``.

    ``packing:tungsten`` is a simulated packing of 1000 tungsten spheres
    (``simulators/plant/packing``; docs/packing.md), ``packing:glass:200`` one of 200 glass
    spheres. Packings are computed once and kept in the packing cache.
    """
    if name in PRESETS:
        return SampleModel.preset(name, seed=seed)
    if isinstance(name, str) and name.startswith(PACKING_PREFIX):
        from effmass.simulators.plant.packing.materials import MATERIALS
        from effmass.simulators.plant.packing.sample import DEFAULT_GRAINS, PackingSample

        material, _, grains = name[len(PACKING_PREFIX):].partition(":")
        if material in MATERIALS and (not grains or grains.isdigit()):
            try:
                return PackingSample.preset(material, n_grains=int(grains or DEFAULT_GRAINS), seed=seed)
            except ValueError as exc:
                raise SimulatorConfigError(f"sample {name!r}: {exc}") from None
    raise SimulatorConfigError(
        f"unknown sample {name!r}; use one of {', '.join(PRESETS)}, or packing:<material>[:<grains>] "
        f"with a material among {', '.join(PRESETS)} (e.g. packing:tungsten or packing:glass:200)")


def _sample(preset: str, seed: int, replay):
    """The sample model: a preset, or a recorded M(f) (a CSV path or a Spectrum-like object)."""
    if replay is None:
        return sample_for(preset, seed)
    # Imported here: replay is optional and its module may pull in the analysis text format.
    from effmass.simulators.plant.replay import ReplaySample
    if isinstance(replay, (str, Path)):
        return ReplaySample.from_csv(replay)
    return ReplaySample.from_spectrum(replay)


@dataclasses.dataclass(frozen=True)
class RigFacts:
    """What a program driving the simulated rig may know of it without asking an instrument:
    the sample in the cup at start (its description and static mass, what an operator writes
    down), the cup mass and the press's loaded area. The same for a rig in this process and
    one in its own (`simulators.rig_process`), where they travel as JSON."""

    preset: str
    material: str
    static_mass_kg: float | None
    size_m: float | None
    shape: str | None
    coating: str | None
    cup_mass_kg: float
    press_area_m2: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


class SimulatedRig:
    """Plant, clock and emulators on localhost; a context manager (start on enter, stop on exit).

    Parameters
    ----------
    preset : str
        Sample: a preset (``"tungsten"``, ``"glass"``, ``"steel"``; see SampleModel.preset) or a
        simulated packing ``"packing:<material>[:<grains>]"`` (see `sample_for`).
    fast : bool
        Virtual time (True) or real time (False); see `SimClock`.
    seed : int
        Seeds the sample's random modes, the plant's noise and the scope's clock error and
        converter noise (`ScopeFrontEnd.realistic`).
    replay : path or object, optional
        Replay a recorded M(f) instead of the preset (CSV path, or an object with ``f_hz``,
        ``mass`` and ``stress_pa`` such as an analysis Spectrum).
    host : str
        Interface the servers listen on.
    ports : dict, optional
        Fixed ports by server name (``generator``, ``digitizer``, ``press``, ``control``);
        missing names get free ports.
    timing : str or TimingProfile
        How long the generator and the digitizer take (`simulators.timing`):
        ``"realistic"`` (default) or ``"ideal"`` (answers at once, for unit tests).
    softening : float
        Amplitude dependence of the sample (``Plant(softening=...)``,
        simulators/plant/softening.py); 0 (default): linear.

    Attributes
    ----------
    plant, clock : Plant, SimClock
    generator, digitizer, press, control : the emulated devices (their state, for tests)
    servers : dict of LineServer by name (stop one to simulate a dead instrument)
    faults : dict of FaultPlan by server name (`simulators.faults`: schedule faults there)
    """

    def __init__(self, preset: str = "tungsten", fast: bool = True, seed: int = 0,
                 replay=None, host: str = "127.0.0.1", ports: dict[str, int] | None = None,
                 timing=DEFAULT_PROFILE, softening: float = 0.0) -> None:
        ports = dict(ports or {})
        unknown = set(ports) - set(SERVERS)
        if unknown:
            raise SimulatorConfigError(f"unknown server name(s) {sorted(unknown)} in ports; "
                                       f"use {', '.join(SERVERS)}")
        self.preset = preset
        self.fast = bool(fast)
        self.seed = seed
        self.host = host
        self.timing = profile(timing)
        self.clock = SimClock(fast=self.fast)
        sample = _sample(preset, seed, replay)
        # A packing keeps its preparation stress with the cap loose (compaction residue).
        floor = {"min_stress_pa": sample.min_stress_pa} if hasattr(sample, "min_stress_pa") else {}
        self.plant = Plant(sample=sample, clock=self.clock, seed=seed, softening=softening,
                           **floor)
        # Each instrument draws its own jitter stream, fixed by the seed.
        self.generator = GeneratorEmulator(
            self.plant, self.clock, DeviceTiming(self.timing, self.clock, (seed, 1)))
        self.digitizer = DigitizerEmulator(
            self.plant, self.clock, trigger=self.generator.next_sync_edge,
            timing=DeviceTiming(self.timing, self.clock, (seed, 2)),
            frontend=ScopeFrontEnd.realistic(seed))
        self.press = PressEmulator(PressPlant.for_sample(self.plant.sample, self.plant.cup),
                                   self.clock)
        self.control = ControlDevice(self.plant, self.clock, preset if replay is None
                                     else "replay")
        devices = (("generator", self.generator), ("digitizer", self.digitizer),
                   ("press", self.press), ("control", self.control))
        self.faults = {name: FaultPlan(device, seed=seed * len(devices) + index)
                       for index, (name, device) in enumerate(devices)}
        self.servers = {
            name: LineServer(device.session, host, ports.get(name, 0),
                             terminator=b"\r" if name == "press" else b"\n",
                             name=f"simulated {name}", faults=self.faults[name])
            for name, device in devices}
        # A whole arb memory as an ASCII list (DATA:ARBitrary:DAC, 1e6 codes of up to 7 bytes).
        self.servers["generator"].max_line = 8 << 20

    def start(self) -> SimulatedRig:
        """Start all servers (all or none: a failure stops those already started)."""
        try:
            for server in self.servers.values():
                server.start()
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        """Stop all servers and join their threads."""
        for server in self.servers.values():
            server.stop()

    def __enter__(self) -> SimulatedRig:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    @property
    def facts(self) -> RigFacts:
        sample = self.plant.sample
        return RigFacts(
            preset=self.preset, material=str(sample.material),
            static_mass_kg=_number(getattr(sample, "static_mass_kg", None)),
            size_m=_number(getattr(sample, "size_m", None)),
            shape=getattr(sample, "shape", None), coating=getattr(sample, "coating", None),
            cup_mass_kg=float(self.plant.cup_mass_kg), press_area_m2=float(self.plant.press.area_m2))

    @property
    def resources(self) -> dict[str, str]:
        """Resource strings/URLs by server name, for the drivers and the runner's clock."""
        ports = {name: server.port for name, server in self.servers.items()}
        return {
            "generator": f"TCPIP0::{self.host}::{ports['generator']}::SOCKET",
            "digitizer": f"TCPIP0::{self.host}::{ports['digitizer']}::SOCKET",
            "press": f"socket://{self.host}:{ports['press']}",
            "control": f"{self.host}:{ports['control']}",
        }

    def write_config(self, directory) -> Path:
        """Write ``rig.toml`` and ``sensors.toml`` (docs/CONFIG_FORMATS.md) into ``directory``.

        Returns
        -------
        Path
            The rig config; its ``[sensors] file`` is the sensor file next to it, and in fast
            mode ``[clock]`` is ``simulated`` with this rig's control port.
        """
        directory = Path(directory)
        res = self.resources
        channels = {f"{name}_channel": ch for ch, name in DEFAULT_CHANNEL_MAP.items()}
        mode = "fast" if self.fast else "real-time"
        sensors = _toml(self.plant.sensor_file_dict(),
                        f"Sensor file of the simulated rig ({self.preset}, seed {self.seed}).")
        rig = _toml({
            "generator": {"resource": res["generator"], "timeout_s": GENERATOR_TIMEOUT_S},
            "shaker": self.plant.shaker_limits_dict(),
            "digitizer": {"resource": res["digitizer"], "timeout_s": DIGITIZER_TIMEOUT_S,
                          **channels},
            "press": {"resource": res["press"], "baudrate": PRESS_BAUDRATE},
            "sensors": {"file": "sensors.toml"},
            # The control port is written in real-time mode too: tests and the simulated
            # operator turn the cap through it; only kind = "simulated" makes runs use it.
            "clock": {"kind": "simulated" if self.fast else "real", "control": res["control"]},
        }, f"Rig config of the simulated rig ({self.preset}, seed {self.seed}, {mode} mode), "
           "written by simulators/launcher.py; valid while that simulator runs.")
        path = directory / "rig.toml"
        try:
            directory.mkdir(parents=True, exist_ok=True)
            (directory / "sensors.toml").write_text(sensors)
            path.write_text(rig)
        except OSError as exc:
            raise SimulatorConfigError(f"cannot write rig.toml and sensors.toml into {directory} "
                                       f"({exc.strerror or exc}); choose a writable "
                                       "--config-dir") from None
        return path


def _number(value) -> float | None:
    return None if value is None else float(value)


def _toml(tables: dict[str, dict], comment: str) -> str:
    """Tables of scalars as TOML (strings in JSON quoting, which TOML basic strings accept)."""
    lines = [f"# {comment}"]
    for name, table in tables.items():
        lines += ["", f"[{name}]"]
        for key, value in table.items():
            if isinstance(value, bool):
                text = "true" if value else "false"
            elif isinstance(value, str):
                text = json.dumps(value)
            elif isinstance(value, numbers.Integral):
                text = str(int(value))
            elif isinstance(value, numbers.Real):
                text = repr(float(value))
            else:
                raise SimulatorConfigError(f"cannot write {name}.{key} = {value!r} to TOML")
            lines.append(f"{key} = {text}")
    return "\n".join(lines) + "\n"


def serve_forever(preset: str = "tungsten", fast: bool = False, seed: int = 0,
                  config_dir=".", ports: dict[str, int] | None = None, replay=None,
                  cap_turns: float | None = None) -> None:
    """Run a simulated rig until Ctrl-C: print its resources and the rig config path.

    Parameters are those of `SimulatedRig`; ``config_dir`` receives ``rig.toml`` and
    ``sensors.toml``; ``cap_turns`` sets the cap before the servers answer. A run file to
    replay is read by the caller (app/storage/reader.py) and passed as the Spectrum.
    """
    with SimulatedRig(preset=preset, fast=fast, seed=seed, replay=replay, ports=ports) as rig:
        if cap_turns is not None:
            rig.plant.cap_turns = cap_turns
        path = rig.write_config(config_dir)
        mode = "fast (virtual time)" if fast else "real time"
        try:
            print(f"simulated rig: {preset}, seed {seed}, {mode}")
            for name, resource in rig.resources.items():
                print(f"  {name:10s} {resource}")
            print(f"rig config: {path.resolve()}")
            print("Ctrl-C stops the simulator.", flush=True)
            while True:
                time.sleep(0.5)
        except KeyboardInterrupt:
            print("simulated rig stopped.")
