"""The rig: every instrument of a rig config opened through the real drivers.

``Rig`` is a context manager whose exit ramps the shaker down and switches the output off
before closing the links, whatever happened inside. Every message exchanged with the
generator and the digitizer is counted (:attr:`Rig.traffic`), so round trips per step can be
measured rather than guessed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import time
from dataclasses import dataclass

from effmass.app.clock import RealClock
from effmass.app.config import RigConfig
from effmass.app.errors import ConfigError
from effmass.app.plan import DeviceLimits
from effmass.app.rig_lock import RigLock
from effmass.app.stop_signals import shielded
from effmass.app.watchdog import Watchdog
from effmass.drivers.digitizer import POINTS, Digitizer
from effmass.drivers.reply_guard import ReplyGuard
from effmass.drivers.sensors import load_sensor_file
from effmass.drivers.shaker import Shaker
from effmass.drivers.waveform_generator import WaveformGenerator

log = logging.getLogger(__name__)

#: Reply timeout of the generator while the rig is made safe, s (also the watchdog's).
SAFE_TIMEOUT_S = 0.5

#: How long the safe path keeps trying to switch off a generator that does not answer, s.
SAFE_RETRY_S = 3.0

#: The digitizer's replies are due this long after what each exchange is expected to take
#: (drivers.digitizer's estimates); an overdue reply switches the drive off at once, while
#: the link waits on for its own timeout (see drivers.reply_guard). Short enough that the
#: output is off within a second of a silent fault, long enough that a loaded computer only
#: rarely costs a record measured again.
REPLY_MARGIN_S = 0.5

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


def config_resources(config: RigConfig) -> list[str]:
    """The instrument resources of a rig config (what the rig lock covers)."""
    resources = [config.generator.resource, config.digitizer.resource]
    if config.press is not None:
        resources.append(config.press.resource)
    return resources


class Rig:
    """Generator + shaker, digitizer, sensors (and the press on demand) of one rig config.

    Attributes used by :class:`app.runner.SweepRunner`: ``shaker``, ``digitizer``,
    ``sensors``, ``channels`` (role -> digitizer channel; "drive" only when wired),
    ``volts_per_unit`` (role -> V per SI unit at the digitizer), ``limits()``,
    ``identities()``.
    """

    #: The outcome of the last safe() of any rig in this process (for the CLI's final line).
    last_output_off_verified: bool | None = None

    def __init__(self, config: RigConfig, generator: WaveformGenerator, digitizer: Digitizer,
                 sensors, clock):
        self.config = config
        self.clock = clock
        self.generator = generator
        self.digitizer = digitizer
        self.traffic = {"generator": Traffic(), "digitizer": Traffic()}
        generator.transport = _CountedLink(generator.transport, self.traffic["generator"])
        digitizer.transport = _CountedLink(digitizer.transport, self.traffic["digitizer"])
        self._reply_guard = ReplyGuard(self._cut_drive, REPLY_MARGIN_S, "effmass-reply-guard")
        digitizer.transport.guard = self._reply_guard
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
        self._lock: RigLock | None = None
        self._closed = False
        self._watchdog: Watchdog | None = None
        #: After safe(): True when the generator read back its output as off, False when
        #: that could not be verified, None before safe() ran.
        self.output_off_verified: bool | None = None

    @classmethod
    def open(cls, config: RigConfig, clock=None, *, owns_clock: bool = False,
             watchdog: bool = False) -> Rig:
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
        watchdog : bool
            Start a watchdog process (:mod:`app.watchdog`) that switches the generator
            output off if this process dies without closing the rig.

        Raises
        ------
        RigBusy
            Another process (or rig) holds one of the resources: nothing was opened.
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
        lock = RigLock(config_resources(config))
        try:
            lock.acquire()  # before any instrument is opened: a refused process sends nothing
        except BaseException:
            if clock is not None and owns_clock:
                clock.close()
            raise
        clock = RealClock() if clock is None else clock
        opened = []
        guard = None
        try:
            if watchdog:
                guard = Watchdog(config.generator.resource, SAFE_TIMEOUT_S)
            sensors = load_sensor_file(config.sensor_file)
            gen = WaveformGenerator.open(config.generator.resource, config.generator.timeout_s)
            opened.append(gen)
            # An error an earlier controller left queued (a query it was stopped in, -410)
            # is not this session's: it would fail the first checked setting.
            gen.clear_status()
            gen.output_off()
            scope = Digitizer.open(config.digitizer.resource, config.digitizer.timeout_s)
            opened.append(scope)
            rig = cls(config, gen, scope, sensors, clock)
        except BaseException:
            try:
                for instrument in reversed(opened):
                    instrument.__exit__(None, None, None)
                if own_clock:
                    clock.close()
                if guard is not None:
                    guard.release()
            finally:
                lock.release()
            raise
        rig._own_clock = own_clock
        rig._lock = lock
        rig._watchdog = guard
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

    def _cut_drive(self) -> bool:
        """A digitizer reply is overdue: the drive off now, unramped (the reply guard's
        action, on its thread while the runner waits for the reply). True if a drive was on."""
        if not self.shaker.output_on:
            return False
        log.warning("a digitizer reply is overdue or the run is aborted: switching the "
                    "shaker drive off")
        self.shaker.switch_off(attempts=1)
        return True

    def cut_drive_now(self) -> None:
        """Switch the drive off now (read back) if the digitizer is being waited for: the
        reply guard's action, taken at once (an abort during a long record)."""
        self._reply_guard.act_now()

    def safe(self) -> bool:
        """Ramp the shaker down, switch the output off and read it back (never raises).

        Bounded: the generator link's timeout is cut to ``SAFE_TIMEOUT_S`` meanwhile, and a
        link that failed is not ramped but reconnected and switched off at once.

        Returns
        -------
        bool
            True when the generator read back its output as off (also in
            :attr:`output_off_verified`).
        """
        with shielded():
            return self._safe()

    def _safe(self) -> bool:
        link = self.generator.transport
        timeout_s = None
        try:
            timeout_s = link.timeout_s
            link.timeout_s = min(timeout_s, SAFE_TIMEOUT_S)
        except Exception:
            log.warning("could not shorten the generator timeout for the safe path", exc_info=True)
        try:
            if not getattr(link, "stale", False):
                try:
                    self.shaker.ramp_down(steps=5, duration_s=0.05)
                except Exception:
                    log.warning("shaker ramp-down failed; switching the output off", exc_info=True)
            # An instrument that refuses connections for a moment (rebooting, a replugged
            # cable) is tried again, within a bound.
            deadline = time.monotonic() + SAFE_RETRY_S
            while not (verified := self.shaker.switch_off()) and time.monotonic() < deadline:
                time.sleep(0.2)
            self.output_off_verified = verified
            Rig.last_output_off_verified = self.output_off_verified
        finally:
            if timeout_s is not None:
                with contextlib.suppress(Exception):
                    link.timeout_s = timeout_s
        if not self.output_off_verified:
            log.error("the generator output could not be verified off; switch it off by hand")
        return self.output_off_verified

    def close(self) -> None:
        """Make everything safe and close every link (and the rig's own clock); once."""
        if self._closed:
            return
        self._closed = True
        with shielded():
            self._close()

    def _close(self) -> None:
        try:
            self.safe()
        finally:
            # safe() above already switched the generator off (twice if it had to):
            # the generator is only closed, so a dead one costs no further timeout.
            with contextlib.suppress(Exception):
                self.generator.close()
            for instrument in (self._press, self.digitizer):
                if instrument is not None:
                    try:
                        instrument.__exit__(None, None, None)  # its own safe(), then close
                    except Exception:
                        log.exception("closing the %s failed", instrument.NAME)
            self._reply_guard.close()
            try:
                if self._own_clock:
                    self.clock.close()
            finally:
                if self._watchdog is not None:
                    self._watchdog.release()
                    self._watchdog = None
                if self._lock is not None:
                    self._lock.release()
                    self._lock = None

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
