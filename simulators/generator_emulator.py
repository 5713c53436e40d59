"""Keysight/Agilent 33500B waveform generator (channel 1) over raw SCPI, driving the Plant.

Commands (``[SOURce1:]`` optional, short or long forms, any case):
``FUNCtion SINusoid``, ``FREQuency <Hz>|MIN|MAX|DEF``, ``VOLTage[:AMPLitude] <amp>``,
``VOLTage:UNIT VPP|VRMS|DBM``, ``VOLTage:OFFSet <V>``, ``PHASe <deg>``,
``OUTPut[1][:STATe] ON|OFF``, ``OUTPut[1]:LOAD <ohm>|INFinity|MIN|MAX|DEF``,
``OUTPut[1]:SYNC ON|OFF``, ``OUTPut[1]:SYNC:MODE NORMal|CARRier``,
``APPLy:SINusoid [<f>[,<amp>[,<offset>]]]`` (also turns the output on) and ``APPLy?``;
every setting has its query. Plus ``*IDN?``, ``*RST``, ``*CLS``, ``*OPC?``, ``SYSTem:ERRor?``.

Model of the output (why the load setting matters): the generator has a 50 ohm source
impedance and keeps its open-circuit voltage (EMF) internally. ``OUTPut:LOAD`` only tells it
what it is connected to, so the *displayed* amplitude is EMF * R / (R + 50). The shaker's power
amplifier has a high-impedance input, so the plant receives the EMF: with ``LOAD 50`` a setting
of 1 Vpp drives the amplifier with 2 Vpp; with ``LOAD INF`` it gets exactly the setting.
Changing the load setting keeps the EMF and changes what ``VOLT?`` reports (doubles from 50 to
INF), as on the real instrument.

Ranges (sine): frequency 1 uHz .. 30 MHz (33522B); amplitude 1 mVpp .. 10 Vpp into 50 ohm (2 mVpp ..
20 Vpp EMF) with |offset| + amplitude/2 <= 5 V into 50 ohm. A value outside is clipped to the
limit and error -222 queued ("Data out of range; ... clipped to upper limit"), which is what
the 33500B does. Only the sine is emulated: another ``FUNCtion`` is refused with -221.

Frequency changes are phase-continuous here (the plant is told so). Whether the real 33500B
keeps phase on a ``FREQ`` change is not confirmed from public documents; ``PHASe`` changes are
phase jumps.

The sync output (a scope trigger) rises at each zero phase of the carrier while the output
and ``OUTP:SYNC`` are on; `next_sync_edge` gives the digitizer emulator those instants.
"""

from __future__ import annotations

import math

from effmass.simulators.clock import SimClock
from effmass.simulators.scpi_parser import (
    Call,
    Command,
    ScpiDevice,
    ScpiError,
    format_nr3,
    parse_bool,
    parse_choice,
    parse_number,
)
from effmass.simulators.timing import DeviceTiming, relay_range

SOURCE_OHM = 50.0
INFINITE_LOAD = 9.9e37          # what the 33500B reports for OUTP:LOAD? at INFinity
FREQUENCY_RANGE_HZ = (1e-6, 30e6)   # 33522B sine bandwidth
EMF_VPP_RANGE = (2e-3, 20.0)     # 1 mVpp .. 10 Vpp into 50 ohm
EMF_PEAK_MAX_V = 10.0            # +-5 V into 50 ohm


# The instrument model keeps its own unit conversions instead of importing the driver's:
# a mistake shared by both sides would pass every driver-against-emulator test.
_VPP_PER_VRMS = 2.0 * math.sqrt(2.0)


def vpp_from_unit(value: float, unit: str, load_ohm: float) -> float:
    """Peak-to-peak volts of a sine given in VPP, VRMS or DBM (power into ``load_ohm``)."""
    if unit == "DBM":
        return _VPP_PER_VRMS * math.sqrt(load_ohm * 1e-3 * 10.0 ** (value / 10.0))
    return value * (_VPP_PER_VRMS if unit == "VRMS" else 1.0)


def vpp_to_unit(vpp: float, unit: str, load_ohm: float) -> float:
    """Inverse of `vpp_from_unit`."""
    if unit == "DBM":
        return 10.0 * math.log10((vpp / _VPP_PER_VRMS) ** 2 / (load_ohm * 1e-3))
    return vpp / (_VPP_PER_VRMS if unit == "VRMS" else 1.0)


class GeneratorEmulator(ScpiDevice):
    """A 33522B channel 1 whose output drives ``plant`` (anything with ``set_generator``).

    Parameters
    ----------
    plant : Plant
        Receives ``set_generator(frequency_hz, amplitude_vpp, offset_v, output_on,
        phase_continuous)`` with the EMF at every change of the output.
    clock : SimClock
        Time base of the sync output.
    timing : DeviceTiming, optional
        Processing, frequency-change and relay-range times (default: none); a change
        takes effect at ``timing.now``, after the instrument has processed it.
    """

    idn = "Agilent Technologies,33522B,MY00000001,4.00-1.19-2.00-52-00"

    def __init__(self, plant, clock: SimClock, timing: DeviceTiming | None = None) -> None:
        self.plant = plant
        self.clock = clock
        super().__init__(timing or DeviceTiming("ideal", clock))
        self._publish()

    # ------------------------------------------------------------ state

    def reset(self) -> None:
        self.load_ohm = SOURCE_OHM
        self.unit = "VPP"
        self.frequency_hz = 1e3
        self.emf_vpp = 0.2               # 100 mVpp into 50 ohm, the *RST amplitude
        self.emf_offset_v = 0.0
        self.phase_deg = 0.0
        self.output_on = False
        self.sync_on = True
        self.sync_mode = "NORM"
        self._phase_t = self.timing.now   # carrier phase (cycles) at time _phase_t
        self._phase_cycles = 0.0
        self._phase_jump = True
        self._published = None

    def inject_reset(self) -> None:
        """Back to the defaults (output off) as if reset behind the controller's back (a
        power glitch, someone at the front panel); the plant sees the output go off."""
        with self.lock:
            self.reset()
            self._publish()

    @property
    def load_factor(self) -> float:
        """Displayed / EMF voltage for the load setting."""
        if self.load_ohm >= INFINITE_LOAD:
            return 1.0
        return self.load_ohm / (self.load_ohm + SOURCE_OHM)

    def execute(self, line: bytes) -> bytes | None:
        with self.lock:
            reply = super().execute(line)
            self._publish()
        return reply

    def _publish(self) -> None:
        """Tell the plant about the output once per program line, and only if it changed.

        ``FREQ 1e3;VOLT 0.5;OUTP ON`` is one drive change, not three transients.
        """
        state = (self.frequency_hz, self.emf_vpp, self.emf_offset_v, self.output_on)
        if state == self._published and not self._phase_jump:
            return
        self.plant.set_generator(*state, phase_continuous=not self._phase_jump,
                                 at=self.timing.now)
        self._published = state
        self._phase_jump = False

    def _rephase(self) -> None:
        """Carry the carrier phase to now before the frequency changes."""
        now = self.timing.now
        self._phase_cycles += self.frequency_hz * (now - self._phase_t)
        self._phase_t = now

    def next_sync_edge(self, t: float) -> float | None:
        """First rising sync edge at or after ``t`` (s); None while there is no sync signal."""
        with self.lock:
            if not (self.output_on and self.sync_on):
                return None
            cycles = self._phase_cycles + self.frequency_hz * (t - self._phase_t)
            return self._phase_t + (math.ceil(cycles) - self._phase_cycles) / self.frequency_hz

    # ------------------------------------------------------------ setters

    def set_frequency(self, value: float) -> None:
        value = self.clamp(value, *FREQUENCY_RANGE_HZ, "frequency")
        self.timing.spend(self.timing.draw(self.timing.profile.frequency_change))
        self._rephase()
        self.frequency_hz = value

    def set_amplitude(self, displayed: float) -> None:
        if self.unit == "DBM" and self.load_ohm >= INFINITE_LOAD:
            raise ScpiError(-221, "amplitude in DBM needs a finite OUTPut:LOAD")
        emf = vpp_from_unit(displayed, self.unit, self.load_ohm) / self.load_factor
        headroom = 2.0 * (EMF_PEAK_MAX_V - abs(self.emf_offset_v))
        emf = self.clamp(emf, EMF_VPP_RANGE[0], min(EMF_VPP_RANGE[1], headroom),
                         "EMF amplitude (Vpp)")
        if relay_range(emf) != relay_range(self.emf_vpp):
            self._switch_relays()
        self.emf_vpp = emf

    def _switch_relays(self) -> None:
        """An amplitude across an output relay range: the output is blanked while the
        relays switch (the glitch), then comes back at the new amplitude."""
        relay_s = self.timing.draw(self.timing.profile.relay_change)
        if relay_s <= 0:
            return
        self._rephase()
        if self.output_on:
            self.plant.set_generator(self.frequency_hz, 0.0, self.emf_offset_v, True,
                                     phase_continuous=True, at=self.timing.now)
            self._published = None
        self.timing.spend(relay_s)

    def set_offset(self, displayed: float) -> None:
        limit = EMF_PEAK_MAX_V - self.emf_vpp / 2.0
        self.emf_offset_v = self.clamp(displayed / self.load_factor, -limit, limit,
                                       "EMF offset (V)")

    def amplitude_display(self) -> float:
        return vpp_to_unit(self.emf_vpp * self.load_factor, self.unit, self.load_ohm)

    # ------------------------------------------------------------ handlers

    def _function(self, call: Call) -> None:
        shape = parse_choice(call.arg(), ["SINusoid", "SQUare", "TRIangle", "RAMP", "PULSe",
                                          "PRBS", "NOISe", "ARB", "DC"])
        if shape != "SIN":
            raise ScpiError(-221, f"FUNCtion {shape}: the simulated generator produces "
                                  "only SINusoid")

    def _frequency(self, call: Call) -> None:
        self.set_frequency(parse_number(call.arg(), minimum=FREQUENCY_RANGE_HZ[0],
                                        maximum=FREQUENCY_RANGE_HZ[1], default=1e3))

    def _frequency_query(self, call: Call) -> str:
        if call.args:
            return format_nr3(parse_number(call.arg(), minimum=FREQUENCY_RANGE_HZ[0],
                                           maximum=FREQUENCY_RANGE_HZ[1], default=1e3))
        return format_nr3(self.frequency_hz)

    def _amplitude_limits(self) -> tuple[float, float]:
        return tuple(vpp_to_unit(v * self.load_factor, self.unit, self.load_ohm)
                     for v in EMF_VPP_RANGE)

    def _amplitude(self, call: Call) -> None:
        low, high = self._amplitude_limits()
        self.set_amplitude(parse_number(call.arg(), minimum=low, maximum=high,
                                        default=vpp_to_unit(0.1, self.unit, self.load_ohm)))

    def _amplitude_query(self, call: Call) -> str:
        if call.args:
            low, high = self._amplitude_limits()
            return format_nr3(parse_number(call.arg(), minimum=low, maximum=high))
        return format_nr3(self.amplitude_display())

    def _unit(self, call: Call) -> None:
        unit = parse_choice(call.arg(), ["VPP", "VRMS", "DBM"])
        if unit == "DBM" and self.load_ohm >= INFINITE_LOAD:
            raise ScpiError(-221, "VOLTage:UNIT DBM needs a finite OUTPut:LOAD")
        self.unit = unit

    def _offset(self, call: Call) -> None:
        self.set_offset(parse_number(call.arg(), default=0.0,
                                     minimum=-EMF_PEAK_MAX_V * self.load_factor,
                                     maximum=EMF_PEAK_MAX_V * self.load_factor))

    def _phase(self, call: Call) -> None:
        value = self.clamp(parse_number(call.arg(), minimum=-360.0, maximum=360.0,
                                        default=0.0), -360.0, 360.0, "phase (deg)")
        self._rephase()
        self._phase_cycles += (value - self.phase_deg) / 360.0
        self.phase_deg = value
        self._phase_jump = True

    def _output(self, call: Call) -> None:
        state = parse_bool(call.arg())
        self.output_on = state

    def _load(self, call: Call) -> None:
        text = call.arg().strip().upper()
        if text in ("INF", "INFINITY"):
            self.load_ohm = INFINITE_LOAD
            if self.unit == "DBM":
                self.unit = "VPP"  # the 33500B leaves dBm when the load becomes infinite
            return
        ohm = parse_number(text, minimum=1.0, maximum=10e3, default=SOURCE_OHM)
        self.load_ohm = self.clamp(ohm, 1.0, 10e3, "load (ohm)")

    def _sync(self, call: Call) -> None:
        self.sync_on = parse_bool(call.arg())

    def _sync_mode(self, call: Call) -> None:
        self.sync_mode = parse_choice(call.arg(), ["NORMal", "CARRier", "MARKer"])

    def _apply(self, call: Call) -> None:
        defaults = (1e3, vpp_to_unit(0.1, self.unit, self.load_ohm), 0.0)
        values = [parse_number(call.args[i], default=defaults[i])
                  if i < len(call.args) and call.args[i] else defaults[i] for i in range(3)]
        self.set_frequency(values[0])
        self.emf_offset_v = 0.0  # so the new amplitude is not limited by the old offset
        self.set_amplitude(values[1])
        self.set_offset(values[2])
        self.output_on = True

    def _apply_query(self, call: Call) -> str:
        offset = self.emf_offset_v * self.load_factor
        return (f'"SIN {format_nr3(self.frequency_hz)},{format_nr3(self.amplitude_display())},'
                f'{format_nr3(offset)}"')

    @staticmethod
    def _channel1(handler):
        """Refuse suffixes other than 1: only channel 1 is wired to the shaker."""
        def checked(call: Call):
            for index in range(len(call.suffixes)):
                call.suffix(index, maximum=1)
            return handler(call)
        return checked

    def commands(self) -> list[Command]:
        src = "[SOURce#:]"
        out = "OUTPut#"
        table = [
            Command(src + "FUNCtion[:SHAPe]", self._function, 1),
            Command(src + "FUNCtion[:SHAPe]?", lambda c: "SIN"),
            Command(src + "FREQuency[:CW]", self._frequency, 1),
            Command(src + "FREQuency[:CW]?", self._frequency_query, 1),
            Command(src + "VOLTage[:LEVel][:IMMediate][:AMPLitude]", self._amplitude, 1),
            Command(src + "VOLTage[:LEVel][:IMMediate][:AMPLitude]?", self._amplitude_query, 1),
            Command(src + "VOLTage:UNIT", self._unit, 1),
            Command(src + "VOLTage:UNIT?", lambda c: self.unit),
            Command(src + "VOLTage[:LEVel][:IMMediate]:OFFSet", self._offset, 1),
            Command(src + "VOLTage[:LEVel][:IMMediate]:OFFSet?",
                    lambda c: format_nr3(self.emf_offset_v * self.load_factor)),
            Command(src + "PHASe[:ADJust]", self._phase, 1),
            Command(src + "PHASe[:ADJust]?", lambda c: format_nr3(self.phase_deg)),
            Command(out + "[:STATe]", self._output, 1),
            Command(out + "[:STATe]?", lambda c: str(int(self.output_on))),
            Command(out + ":LOAD", self._load, 1),
            Command(out + ":LOAD?", lambda c: format_nr3(self.load_ohm)),
            Command(out + ":SYNC[:STATe]", self._sync, 1),
            Command(out + ":SYNC[:STATe]?", lambda c: str(int(self.sync_on))),
            Command(out + ":SYNC:MODE", self._sync_mode, 1),
            Command(out + ":SYNC:MODE?", lambda c: self.sync_mode),
            Command(src + "APPLy:SINusoid", self._apply, 3),
            Command(src + "APPLy?", self._apply_query),
        ]
        return [Command(c.pattern, self._channel1(c.handler), c.max_args) for c in table]
