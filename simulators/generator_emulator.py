"""Keysight/Agilent 33500B waveform generator (channel 1) over raw SCPI, driving the Plant.

Commands (``[SOURce1:]`` optional, short or long forms, any case):
``FUNCtion SINusoid``, ``FREQuency <Hz>|MIN|MAX|DEF``, ``VOLTage[:AMPLitude] <amp>``,
``VOLTage:UNIT VPP|VRMS|DBM``, ``VOLTage:OFFSet <V>``, ``PHASe <deg>``,
``OUTPut[1][:STATe] ON|OFF``, ``OUTPut[1]:LOAD <ohm>|INFinity|MIN|MAX|DEF``,
``OUTPut[1]:SYNC ON|OFF``, ``OUTPut[1]:SYNC:MODE NORMal|CARRier``,
``APPLy:SINusoid [<f>[,<amp>[,<offset>]]]`` (also turns the output on) and ``APPLy?``;
every setting has its query. Plus ``*IDN?``, ``*RST``, ``*CLS``, ``*OPC?``, ``SYSTem:ERRor?``.

Frequency list (the instrument steps the frequency on its own clock):
``FREQuency:MODE CW|FIXed|LIST`` (SWEep is refused with -221: not emulated),
``LIST:FREQuency <f1>,<f2>,...`` (at most 128 points, more is -223 "Too much data"),
``LIST:FREQuency:POINts?``, ``LIST:DWELl <s>`` (time at each point),
``TRIGger:SOURce IMMediate|EXTernal|TIMer|BUS`` (only IMMediate runs a list here),
``TRIGger:DELay <s>``, ``TRIGger:COUNt <n>`` and ``INITiate[:IMMediate]``: in LIST mode
with the immediate trigger, INITiate runs the list ``COUNt`` times, starting ``DELay`` after
the command, ``DWELl`` per point, phase-continuous, then holds the last frequency. Each list
step is a rising edge of the sync output (what triggers one scope segment per step); outside
a list run the sync marks every zero phase of the carrier. That the real 33500B's sync or
trigger output marks every list step, and that a list can be run once like this, are
unverified assumptions of this emulator. A command other than a query ends a running list
at once (the output stays at the point it was on), so ``OUTPut OFF`` always stops the drive.

Arbitrary waveforms (a multisine): ``[SOURce1:]DATA:ARBitrary <name>,<v1>,<v2>,...`` (values
-1..+1) and ``DATA:ARBitrary:DAC <name>,<c1>,...`` (codes -32767..+32767) load a waveform into
volatile memory, as ASCII lists or as one IEEE 488.2 definite-length block
(``#<N><length><bytes>``: 16-bit codes for ``:DAC``, 32-bit floats otherwise, in the byte
order ``FORMat:BORDer NORMal`` (big-endian, the default) or ``SWAPped``), at least 8 and at
most 1,000,000 points in all (the 33500B's standard arb memory); a longer one, or one that does
not fit beside those loaded, is -223 "Too much data", fewer points -222; names of at most 12
letters, digits or underscores, beginning with a letter (-224 otherwise, also for an unknown
name). ``FUNCtion:ARBitrary <name>`` selects one, ``FUNCtion:ARBitrary:SRATe <Sa/s>`` (1 uSa/s
.. 250 MSa/s, clipped with -222; the 33500B data-sheet figure, not checked here) sets its
sample rate, ``FUNCtion ARB`` plays it: one period of ``points / SRATe`` s, scaled so that
+-1 is +-``VOLTage``/2, through the same plant (every line of the waveform), repeated without
a gap; the sync output marks the start of each period. ``DATA:VOLatile:CLEar``,
``DATA:VOLatile:CATalog?``, ``DATA:VOLatile:FREE?``, ``FUNCtion:ARBitrary:POINts?``. The error
numbers of the refusals are this emulator's choice (the guide's were not at hand).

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
the 33500B does. Only the sine and the arbitrary waveform are emulated: another ``FUNCtion``
is refused with -221.

Frequency changes are phase-continuous here (the plant is told so). Whether the real 33500B
keeps phase on a ``FREQ`` change is not confirmed from public documents; ``PHASe`` changes are
phase jumps.

The sync output (a scope trigger) rises at each zero phase of the carrier while the output
and ``OUTP:SYNC`` are on; `next_sync_edge` gives the digitizer emulator those instants.
"""

from __future__ import annotations

import bisect
import math
import re

import numpy as np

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
    split_commands,
)
from effmass.simulators.timing import DeviceTiming, relay_range

SOURCE_OHM = 50.0
INFINITE_LOAD = 9.9e37          # what the 33500B reports for OUTP:LOAD? at INFinity
FREQUENCY_RANGE_HZ = (1e-6, 30e6)   # 33522B sine bandwidth
EMF_VPP_RANGE = (2e-3, 20.0)     # 1 mVpp .. 10 Vpp into 50 ohm
EMF_PEAK_MAX_V = 10.0            # +-5 V into 50 ohm
#: Points of a frequency list: a public 33512B simulator accepts 128 and refuses 129
#: (check the 33500B guide); a longer list is refused with -223 "Too much data".
LIST_MAX_POINTS = 128
DWELL_RANGE_S = (1e-6, 3600.0)    # estimate: the guide's range was not at hand
TRIGGER_DELAY_RANGE_S = (0.0, 1000.0)
ARB_MEMORY_POINTS = 1_000_000     # standard volatile arb memory (Keysight tutorial, instrument-timing.md)
ARB_MIN_POINTS = 8
ARB_RATE_RANGE_SA_S = (1e-6, 250e6)
ARB_DAC_FULL_SCALE = 32767
ARB_DEFAULT_RATE_SA_S = 40e3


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
        self.frequency_mode = "CW"
        self.byte_order = "NORM"
        self.list_hz: tuple[float, ...] = (1e3,)
        self.dwell_s = 1e-3
        self.trigger_source = "IMM"
        self.trigger_delay_s = 0.0
        self.trigger_count = 1
        self._list_run: tuple[float, float, tuple[float, ...]] | None = None  # t0, dwell, freqs
        self.function = "SIN"
        self.sine_hz = self.frequency_hz
        self.arbs: dict[str, np.ndarray] = {}
        self.arb_name = ""
        self.arb_rate = ARB_DEFAULT_RATE_SA_S
        self._arb_lines: tuple = ()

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
            if self._list_run is not None and not _only_queries(line):
                self._end_list(self.timing.spend(0.0))
            reply = super().execute(line)
            self._publish()
        return reply

    # ------------------------------------------------------------ frequency list

    def _run_list(self) -> None:
        """INITiate in LIST mode: hand the plant every step of the run at its time."""
        t0 = self.timing.now + self.trigger_delay_s
        steps = self.list_hz * int(self.trigger_count)
        self._rephase()
        for k, f in enumerate(steps):
            self.plant.set_generator(f, self.emf_vpp, self.emf_offset_v, self.output_on,
                                     phase_continuous=True, at=t0 + k * self.dwell_s)
        self._list_run = (t0, self.dwell_s, steps)

    def _end_list(self, t: float) -> None:
        """Stop a list run at simulated time ``t``: later steps are withdrawn from the plant
        and the carrier phase is carried to ``t`` through the steps taken."""
        cycles, frequency = self._list_phase(t)
        self._list_run = None
        self.plant.cancel_changes_after(t)
        self._phase_cycles, self._phase_t, self.frequency_hz = cycles, t, frequency
        self.sine_hz = frequency
        self._published = (frequency, self.emf_vpp, self.emf_offset_v, self.output_on,
                           self.function, self.arb_name, self.arb_rate)

    def _list_phase(self, t: float) -> tuple[float, float]:
        """Carrier phase (cycles) and frequency at ``t`` during or after a list run (the
        frequency before the run holds until its first step, the last step after it)."""
        t0, dwell, steps = self._list_run
        cycles = self._phase_cycles + self.frequency_hz * (min(t, t0) - self._phase_t)
        frequency = self.frequency_hz
        for k, f_step in enumerate(steps):
            start = t0 + k * dwell
            if start > t:
                break
            end = t if k == len(steps) - 1 else min(t, start + dwell)
            cycles += f_step * (end - start)
            frequency = f_step
        return cycles, frequency

    def _list_edge(self, t: float) -> float | None:
        """The first list step at or after ``t``, or None outside a run."""
        if self._list_run is None:
            return None
        t0, dwell, steps = self._list_run
        edges = [t0 + k * dwell for k in range(len(steps))]
        k = bisect.bisect_left(edges, t - 1e-12)
        return edges[k] if k < len(edges) else None

    def _publish(self) -> None:
        """Tell the plant about the output once per program line, and only if it changed.

        ``FREQ 1e3;VOLT 0.5;OUTP ON`` is one drive change, not three transients.
        """
        state = (self.frequency_hz, self.emf_vpp, self.emf_offset_v, self.output_on,
                 self.function, self.arb_name, self.arb_rate)
        if self._list_run is not None or (state == self._published and not self._phase_jump):
            return   # a running list has handed the plant its steps already
        waveform = {"harmonics": self._arb_lines} if self._arb_lines else {}
        self.plant.set_generator(*state[:4], phase_continuous=not self._phase_jump,
                                 at=self.timing.now, **waveform)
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
            edge = self._list_edge(t)
            if edge is not None:
                return edge
            if self._list_run is not None:   # after the run: the last point's carrier
                cycles, frequency = self._list_phase(t)
                return t + (math.ceil(cycles) - cycles) / frequency
            cycles = self._phase_cycles + self.frequency_hz * (t - self._phase_t)
            return self._phase_t + (math.ceil(cycles) - self._phase_cycles) / self.frequency_hz

    # ------------------------------------------------------------ setters

    def set_frequency(self, value: float) -> None:
        value = self.clamp(value, *FREQUENCY_RANGE_HZ, "frequency")
        self.timing.spend(self.timing.draw(self.timing.profile.frequency_change))
        self.sine_hz = value
        if self.function == "ARB":
            return               # the sine's frequency, for when FUNCtion SIN returns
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
        if shape not in ("SIN", "ARB"):
            raise ScpiError(-221, f"FUNCtion {shape}: the simulated generator produces "
                                  "only SINusoid and ARB")
        if shape == "ARB" and self.arb_name not in self.arbs:
            raise ScpiError(-221, "FUNCtion ARB: no arbitrary waveform selected; load one with "
                                  "DATA:ARBitrary and select it with FUNCtion:ARBitrary")
        if shape == "ARB" and self.frequency_mode == "LIST":
            raise ScpiError(-221, "FUNCtion ARB with FREQuency:MODE LIST: set the mode to CW first")
        self._rephase()
        if shape == "SIN" and self.function == "ARB":
            self.frequency_hz = self.sine_hz
        self.function = shape
        self._play_arb()

    def _play_arb(self) -> None:
        """In ARB mode: the carrier is the waveform's period, its lines go to the plant."""
        if self.function != "ARB":
            self._arb_lines = ()
            return
        self._rephase()
        wave = self.arbs[self.arb_name]
        n = wave.size
        spectrum = np.fft.rfft(wave)
        k = np.arange(1, spectrum.size)
        c = np.conj(2.0 * spectrum[1:] / n)
        if n % 2 == 0:
            c[-1] /= 2.0                 # the Nyquist line is counted once
        keep = np.abs(c) > 1e-12 * max(float(np.max(np.abs(c), initial=0.0)), 1e-300)
        self._arb_lines = tuple(zip(k[keep].tolist(), c[keep].tolist()))
        self.frequency_hz = self.arb_rate / n

    def _arb_data(self, call: Call, dac: bool) -> None:
        if len(call.args) < 2:
            raise ScpiError(-109, "DATA:ARBitrary needs a name and the waveform's points")
        name = self._arb_name_arg(call.arg(0))
        block = call.block(1) if len(call.args) == 2 else None
        if block is not None:
            values = self._block_points(block, dac)
        else:
            try:
                values = np.array([float(v) for v in call.args[1:]])
            except ValueError:
                raise ScpiError(-104, "DATA:ARBitrary: the points must be numbers") from None
        count = values.size
        if count < ARB_MIN_POINTS:
            raise ScpiError(-222, f"an arbitrary waveform needs at least {ARB_MIN_POINTS} points, "
                                  f"got {count}")
        used = sum(w.size for n, w in self.arbs.items() if n != name)
        if used + count > ARB_MEMORY_POINTS:
            raise ScpiError(-223, f"{count} points do not fit in the arb memory "
                                  f"({ARB_MEMORY_POINTS - used} of {ARB_MEMORY_POINTS} free); "
                                  "DATA:VOLatile:CLEar first")
        limit = ARB_DAC_FULL_SCALE if dac else 1.0
        if not np.all(np.isfinite(values)) or np.any(np.abs(values) > limit):
            raise ScpiError(-222, f"arbitrary waveform points must lie in -{limit:g}..{limit:g}")
        if self.function == "ARB" and name == self.arb_name:
            raise ScpiError(-221, f"waveform {name} is playing; select another or FUNCtion SIN first")
        self.arbs[name] = values / limit

    def _block_points(self, block: bytes, dac: bool) -> np.ndarray:
        """A binary block's points: 16-bit codes (``:DAC``) or 32-bit floats, in the
        ``FORMat:BORDer`` byte order."""
        size = 2 if dac else 4
        if len(block) % size:
            raise ScpiError(-104, f"a block of {len(block)} bytes is not whole {8 * size}-bit "
                                  "points")
        order = ">" if self.byte_order == "NORM" else "<"
        return np.frombuffer(block, f"{order}{'i' if dac else 'f'}{size}").astype(float)

    def _arb_name_arg(self, text: str) -> str:
        name = text.strip().strip('"').upper()
        if not re.fullmatch(r"[A-Z][A-Z0-9_]{0,11}", name):
            raise ScpiError(-224, f"arb name {text!r}: at most 12 letters, digits or '_', "
                                  "beginning with a letter")
        return name

    def _arb_select(self, call: Call) -> None:
        name = self._arb_name_arg(call.arg())
        if name not in self.arbs:
            raise ScpiError(-224, f"no arbitrary waveform {name} in volatile memory")
        self.arb_name = name
        self._play_arb()

    def _arb_rate(self, call: Call) -> None:
        value = parse_number(call.arg(), minimum=ARB_RATE_RANGE_SA_S[0],
                             maximum=ARB_RATE_RANGE_SA_S[1], default=ARB_DEFAULT_RATE_SA_S)
        self.arb_rate = self.clamp(value, *ARB_RATE_RANGE_SA_S, "arb sample rate (Sa/s)")
        self._play_arb()

    def _arb_clear(self, call: Call) -> None:
        if self.function == "ARB":
            raise ScpiError(-221, "DATA:VOLatile:CLEar while an arb plays; FUNCtion SIN first")
        self.arbs.clear()
        self.arb_name = ""

    def _byte_order(self, call: Call) -> None:
        self.byte_order = parse_choice(call.arg(), ["NORMal", "SWAPped"])

    def _frequency(self, call: Call) -> None:
        self.set_frequency(parse_number(call.arg(), minimum=FREQUENCY_RANGE_HZ[0],
                                        maximum=FREQUENCY_RANGE_HZ[1], default=1e3))

    def _frequency_query(self, call: Call) -> str:
        if call.args:
            return format_nr3(parse_number(call.arg(), minimum=FREQUENCY_RANGE_HZ[0],
                                           maximum=FREQUENCY_RANGE_HZ[1], default=1e3))
        return format_nr3(self.sine_hz)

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
        if self.function == "ARB":           # APPLy:SINusoid leaves the arb
            self._rephase()
            self.function, self._arb_lines = "SIN", ()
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

    def _frequency_mode(self, call: Call) -> None:
        mode = parse_choice(call.arg(), ["CW", "FIXed", "LIST", "SWEep"])
        if mode == "SWE":
            raise ScpiError(-221, "FREQuency:MODE SWEep is not emulated; use LIST or CW")
        self.frequency_mode = "CW" if mode == "FIX" else mode

    def _list_frequencies(self, call: Call) -> None:
        if len(call.args) > LIST_MAX_POINTS:
            raise ScpiError(-223, f"LIST:FREQuency holds at most {LIST_MAX_POINTS} points, "
                                  f"got {len(call.args)}")
        values = [parse_number(call.arg(i), minimum=FREQUENCY_RANGE_HZ[0],
                               maximum=FREQUENCY_RANGE_HZ[1]) for i in range(len(call.args))]
        if not values:
            raise ScpiError(-109, "LIST:FREQuency needs at least one frequency")
        self.list_hz = tuple(self.clamp(v, *FREQUENCY_RANGE_HZ, "list frequency") for v in values)

    def _dwell(self, call: Call) -> None:
        value = parse_number(call.arg(), minimum=DWELL_RANGE_S[0], maximum=DWELL_RANGE_S[1],
                             default=1e-3)
        self.dwell_s = self.clamp(value, *DWELL_RANGE_S, "list dwell (s)")

    def _trigger_source(self, call: Call) -> None:
        self.trigger_source = parse_choice(call.arg(), ["IMMediate", "EXTernal", "TIMer",
                                                        "BUS"])

    def _trigger_delay(self, call: Call) -> None:
        value = parse_number(call.arg(), minimum=TRIGGER_DELAY_RANGE_S[0],
                             maximum=TRIGGER_DELAY_RANGE_S[1], default=0.0)
        self.trigger_delay_s = self.clamp(value, *TRIGGER_DELAY_RANGE_S, "trigger delay (s)")

    def _trigger_count(self, call: Call) -> None:
        value = parse_number(call.arg(), minimum=1, maximum=1e6, default=1)
        self.trigger_count = int(round(self.clamp(value, 1, 1e6, "trigger count")))

    def _initiate(self, call: Call) -> None:
        if self.frequency_mode != "LIST":
            return                       # CW: nothing to trigger
        if self.trigger_source != "IMM":
            raise ScpiError(-221, f"INITiate with TRIGger:SOURce {self.trigger_source}: "
                                  "only IMMediate list runs are emulated")
        self._run_list()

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
            Command(src + "FUNCtion[:SHAPe]?", lambda c: self.function),
            Command(src + "FUNCtion:ARBitrary", self._arb_select, 1),
            Command(src + "FUNCtion:ARBitrary?", lambda c: f'"{self.arb_name}"'),
            Command(src + "FUNCtion:ARBitrary:SRATe", self._arb_rate, 1),
            Command(src + "FUNCtion:ARBitrary:SRATe?", lambda c: format_nr3(self.arb_rate)),
            Command(src + "FUNCtion:ARBitrary:POINts?",
                    lambda c: f"{self.arbs[self.arb_name].size if self.arb_name else 0:+d}"),
            Command(src + "DATA:ARBitrary", lambda c: self._arb_data(c, False),
                    ARB_MEMORY_POINTS + 1),
            Command(src + "DATA:ARBitrary:DAC", lambda c: self._arb_data(c, True),
                    ARB_MEMORY_POINTS + 1),
            Command(src + "DATA:VOLatile:CLEar", self._arb_clear),
            Command("FORMat:BORDer", self._byte_order, 1),
            Command("FORMat:BORDer?", lambda c: self.byte_order),
            Command(src + "DATA:VOLatile:CATalog?",
                    lambda c: ",".join(f'"{n}"' for n in self.arbs) or '""'),
            Command(src + "DATA:VOLatile:FREE?",
                    lambda c: f"{ARB_MEMORY_POINTS - sum(w.size for w in self.arbs.values()):+d}"),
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
            Command(src + "FREQuency:MODE", self._frequency_mode, 1),
            Command(src + "FREQuency:MODE?", lambda c: self.frequency_mode),
            Command(src + "LIST:FREQuency", self._list_frequencies, 4 * LIST_MAX_POINTS),
            Command(src + "LIST:FREQuency?",
                    lambda c: ",".join(format_nr3(f) for f in self.list_hz)),
            Command(src + "LIST:FREQuency:POINts?", lambda c: f"{len(self.list_hz):+d}"),
            Command(src + "LIST:DWELl", self._dwell, 1),
            Command(src + "LIST:DWELl?", lambda c: format_nr3(self.dwell_s)),
            Command("TRIGger#[:SEQuence]:SOURce", self._trigger_source, 1),
            Command("TRIGger#[:SEQuence]:SOURce?", lambda c: self.trigger_source),
            Command("TRIGger#[:SEQuence]:DELay", self._trigger_delay, 1),
            Command("TRIGger#[:SEQuence]:DELay?", lambda c: format_nr3(self.trigger_delay_s)),
            Command("TRIGger#[:SEQuence]:COUNt", self._trigger_count, 1),
            Command("TRIGger#[:SEQuence]:COUNt?", lambda c: format_nr3(self.trigger_count)),
            Command("INITiate#[:IMMediate]", self._initiate),
        ]
        return [Command(c.pattern, self._channel1(c.handler), c.max_args) for c in table]


def _only_queries(line: bytes) -> bool:
    """Does a program line hold queries only (which leave a running list alone)?"""
    units = split_commands(line.decode("ascii", errors="replace"))
    return all(unit.split(None, 1)[0].endswith("?") for unit in units)
