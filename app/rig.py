"""The rig: every instrument of a rig config opened through the real drivers.

``Rig`` is a context manager whose exit ramps the shaker down and switches the output off
before closing the links, whatever happened inside. Every message exchanged with the
generator and the digitizer is counted (:attr:`Rig.traffic`), so round trips per step can be
measured rather than guessed.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

from effmass.app.clock import RealClock
from effmass.app.config import RigConfig
from effmass.app.errors import ConfigError
from effmass.app.plan import DeviceLimits
from effmass.drivers.digitizer import POINTS, Digitizer
from effmass.drivers.sensors import load_sensor_file
from effmass.drivers.shaker import Shaker
from effmass.drivers.waveform_generator import WaveformGenerator

log = logging.getLogger(__name__)

#: Highest sample rate of the InfiniiVision 3000T/4000X scopes, Sa/s (the driver does not
#: read it back; the dry check only needs an upper bound).
MAX_SAMPLE_RATE_HZ = 5e9


@dataclass
class Traffic:
    """Messages sent to one instrument: ``writes`` (no reply) and ``queries`` (round trips)."""

    writes: int = 0
    queries: int = 0


class _CountedLink:
    """A driver transport that counts what passes through it (everything else delegates)."""

    def __init__(self, link, traffic: Traffic):
        object.__setattr__(self, "_link", link)
        object.__setattr__(self, "_traffic", traffic)

    def write(self, command: str) -> None:
        self._traffic.writes += 1
        self._link.write(command)

    def query(self, command: str) -> str:
        self._traffic.queries += 1
        return self._link.query(command)

    def query_binary(self, command: str, datatype: str, big_endian: bool):
        self._traffic.queries += 1
        return self._link.query_binary(command, datatype, big_endian)

    def __getattr__(self, name):
        return getattr(self._link, name)

    def __setattr__(self, name, value):
        setattr(self._link, name, value)


class Rig:
    """Generator + shaker, digitizer, sensors (and the press on demand) of one rig config.

    Attributes used by :class:`app.runner.SweepRunner`: ``shaker``, ``digitizer``,
    ``sensors``, ``channels`` (role -> digitizer channel; "drive" only when wired),
    ``volts_per_unit`` (role -> V per SI unit at the digitizer), ``limits()``,
    ``identities()``.
    """

    def __init__(self, config: RigConfig, generator: WaveformGenerator, digitizer: Digitizer,
                 sensors, clock):
        self.config = config
        self.clock = clock
        self.generator = generator
        self.digitizer = digitizer
        self.traffic = {"generator": Traffic(), "digitizer": Traffic()}
        generator.transport = _CountedLink(generator.transport, self.traffic["generator"])
        digitizer.transport = _CountedLink(digitizer.transport, self.traffic["digitizer"])
        self.shaker = Shaker(generator, config.shaker.limits, config.shaker.amplifier_gain,
                             sleep=clock.sleep)
        d = config.digitizer
        self.sensors = sensors.with_channels(force=d.force_channel, accel1=d.accel1_channel,
                                             accel2=d.accel2_channel)
        self.channels = dict(self.sensors.channels)
        self.volts_per_unit = {role: getattr(self.sensors, role).volts_per_unit
                               for role in self.channels}
        if d.drive_channel:
            self.channels["drive"] = d.drive_channel
            self.volts_per_unit["drive"] = 1.0
        self._press = None
        self._own_clock = False

    @classmethod
    def open(cls, config: RigConfig, clock=None, *, owns_clock: bool = False) -> Rig:
        """Open every instrument of ``config`` (the press only when first used).

        Parameters
        ----------
        config : RigConfig
        clock : RealClock or SimulatedClock, optional
            Default: a RealClock (owned by the rig), if ``[clock]`` asks for the real one.
            The simulator's clock is made by the composition root
            (``app.commands.wiring.open_rig``), which alone wires the simulators in.
        owns_clock : bool
            Close the given ``clock`` with the rig (and if opening fails).

        Raises
        ------
        InstrumentError
            A resource cannot be opened or answers with the wrong identity; whatever
            was already open is made safe and closed again.
        SensorFileError
            The sensor file is missing or invalid.
        ConfigError
            ``[clock]`` asks for the simulator's clock and none is given.
        """
        if clock is None and config.clock.kind != "real":
            raise ConfigError(f"rig config {config.path} asks for the {config.clock.kind!r} clock; "
                              "open it through the effmass commands (they connect the simulator) "
                              "or set [clock] kind = 'real'")
        own_clock = clock is None or owns_clock
        clock = RealClock() if clock is None else clock
        opened = []
        try:
            sensors = load_sensor_file(config.sensor_file)
            gen = WaveformGenerator.open(config.generator.resource, config.generator.timeout_s)
            opened.append(gen)
            gen.output_off()
            scope = Digitizer.open(config.digitizer.resource, config.digitizer.timeout_s)
            opened.append(scope)
            rig = cls(config, gen, scope, sensors, clock)
        except BaseException:
            for instrument in reversed(opened):
                instrument.__exit__(None, None, None)
            if own_clock:
                clock.close()
            raise
        rig._own_clock = own_clock
        return rig

    @property
    def press(self):
        """The press of ``[press]``, opened on first use."""
        if self._press is None:
            from effmass.drivers.press import Press

            if self.config.press is None:
                raise ConfigError(f"rig config {self.config.path} has no [press] section; "
                                  "add the press resource to use the press")
            self._press = Press.open(self.config.press.resource,
                                     baudrate=self.config.press.baudrate)
        return self._press

    def limits(self) -> DeviceLimits:
        """The limits a plan is dry-checked against (shaker config and driver ranges)."""
        shaker = self.config.shaker.limits
        top = min(shaker.max_frequency_hz, self.generator.max_frequency_hz)
        return DeviceLimits(shaker=dataclasses.replace(shaker, max_frequency_hz=top),
                            max_sample_rate_hz=MAX_SAMPLE_RATE_HZ, max_record_points=POINTS[1])

    def identities(self) -> dict[str, str]:
        """Identity strings of the instruments and sensors, for the run metadata."""
        ids = {"generator": self.generator.identity, "digitizer": self.digitizer.identity}
        for role in ("force", "accel1", "accel2"):
            sensor = getattr(self.sensors, role)
            ids[role] = f"{sensor.model} s/n {sensor.serial}"
        if self._press is not None:
            ids["press"] = self._press.identity
        return ids

    def round_trips(self) -> int:
        """Queries (request + reply) sent to the generator and digitizer so far."""
        return sum(t.queries for t in self.traffic.values())

    def safe(self) -> None:
        """Ramp the shaker down and switch the output off (never raises)."""
        try:
            self.shaker.ramp_down(steps=5, duration_s=0.05)
        except Exception:
            log.exception("shaker ramp-down failed; switching the output off")
        self.shaker.safe()

    def close(self) -> None:
        """Make everything safe and close every link (and the rig's own clock)."""
        try:
            self.safe()
        finally:
            for instrument in (self._press, self.digitizer, self.generator):
                if instrument is not None:
                    try:
                        instrument.__exit__(None, None, None)  # its own safe(), then close
                    except Exception:
                        log.exception("closing the %s failed", instrument.NAME)
            if self._own_clock:
                self.clock.close()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
