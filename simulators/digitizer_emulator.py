"""Keysight InfiniiVision-style 4-channel oscilloscope over raw SCPI, recording the Plant.

Commands (short or long forms, any case, leading ``:`` optional):
``:CHANnel<n>:SCALe|RANGe|OFFSet|COUPling AC|DC|DISPlay|PROBe`` (n = 1..4),
``:TIMebase:RANGe|SCALe|POSition|REFerence LEFT|CENTer|RIGHt``,
``:TRIGger:EDGE:SOURce EXTernal|CHANnel<n>|LINE``, ``:TRIGger:EDGE:SLOPe``,
``:TRIGger:SWEep AUTO|NORMal``, ``:ACQuire:SRATe?``, ``:ACQuire:POINts?``,
``:WAVeform:SOURce CHANnel<n>``, ``:WAVeform:FORMat BYTE|WORD|ASCii``,
``:WAVeform:BYTeorder MSBFirst|LSBFirst``, ``:WAVeform:UNSigned ON|OFF``,
``:WAVeform:POINts <n>``, ``:WAVeform:POINts:MODE NORMal|MAXimum|RAW``,
``:WAVeform:PREamble?``, ``:WAVeform:DATA?``, ``:DIGitize [CHANnel<n>,...]``, ``:SINGle``,
``:RUN``, ``:STOP``, with queries, and the common ``*IDN?``, ``*RST``, ``*OPC?``, ...

Acquisition. The record length is the ``:WAVeform:POINts`` setting (100 .. 65536) over the
timebase range (10 divisions); the sample rate is points / range, capped at 5 GSa/s (then the
record is shorter). ``:DIGitize`` arms, waits for the trigger and fills the record, then stops;
it returns only when the record is complete, so ``*OPC?`` after it answers then. With the
trigger on ``EXTernal`` the trigger is the next rising edge of the generator's sync output
(once the pre-trigger part of the record has been filled); with no sync signal, or another
source, the scope auto-triggers at once (``:TRIGger:SWEep`` is stored but not modelled).
The record window in simulated time is [t_trig + x_origin, + n dt] with
x_origin = ``POSition`` - r * range (r = 0, 1/2, 1 for LEFT, CENTer, RIGHt); the emulator
is busy until the window has passed (`DeviceTiming.busy_until`: real time in real mode; in
fast mode the virtual time jumps there when the client waits for ``*OPC?``) and then asks the
plant for the samples.
The record stays until the next acquisition, so it can be read while the generator moves on.
AC coupling removes the record's mean (the real 3.5 Hz high-pass is not modelled: the ICP
signals have no DC of their own).

The scope's physics (simulators/plant/scope_frontend.py): its sample clock runs on its own
oscillator, so its samples are ``dt / (1 + error)`` apart in the generator's (the plant's)
time, and its converter adds its own noise before quantising.

Quantisation over the channel's range (8 divisions x scale, centred on the offset):

- ADC of 12 bits; ``WORD`` data are the 12-bit codes left-justified in 16 bits:
  code = 32768 + 16 k, volts = (code - 32768) * range / 65536 + offset.
  Clip codes: **0x0100 clipped low, 0xFF00 clipped high** (the BYTE clip codes in the top
  byte; valid words have a top byte of 0x02..0xFE), 0x0000 a hole (a sample the plant could
  not give: NaN).
- ``BYTE`` data: 8 bits, code = 128 + round(256 u) with u = (v - offset) / range;
  **0x01 clipped low, 0xFF clipped high**, 0x00 a hole.
- ``:WAVeform:UNSigned OFF`` subtracts 128 (BYTE) or 32768 (WORD) from every code and reports
  y_reference 0. ``ASCii`` sends the WORD-resolution volts as ``%+.6E`` comma-separated in a
  block, clipped samples as +9.9E+37.

``:WAVeform:PREamble?``: format (0 BYTE, 1 WORD, 4 ASCii), type (0 NORMal), points, count (1),
x_increment, x_origin, x_reference (0), y_increment, y_origin, y_reference; consistent with the
``DATA?`` block of the selected source. ``DATA?`` before any acquisition of that source queues
-230 and sends an empty block ``#10``.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from effmass.simulators.clock import SimClock
from effmass.simulators.plant.scope_frontend import ScopeFrontEnd
from effmass.simulators.scpi_parser import (
    Call,
    Command,
    ScpiDevice,
    ScpiError,
    header_regex,
    ieee_block,
    parse_bool,
    parse_choice,
    parse_number,
)
from effmass.simulators.timing import DeviceTiming

N_CHANNELS = 4
MAX_SAMPLE_RATE = 5e9
POINTS_RANGE = (100, 65536)
SCALE_RANGE_V = (1e-3, 5.0)
OFFSET_LIMIT_V = 20.0
TIMEBASE_RANGE_S = (1e-8, 500.0)
REFERENCE_FRACTION = {"LEFT": 0.0, "CENT": 0.5, "RIGH": 1.0}
FORMAT_CODE = {"BYTE": 0, "WORD": 1, "ASC": 4}
CLIPPED_ASCII_V = 9.9e37
DEFAULT_CHANNEL_MAP = {1: "force", 2: "accel1", 3: "accel2", 4: "drive"}
#: Segmented memory of a DSOX3024T: up to 1000 segments sharing 4 Mpts (data-sheet figures,
#: not checked against the 3000T guide); a larger count is clipped with -222.
MAX_SEGMENTS = 1000
MEMORY_POINTS = 4_000_000
REARM_S = 1e-6                  # segment re-arm time, estimate

_CHANNEL_WORD = header_regex("CHANnel#")


def quantise(volts: np.ndarray, range_v: float, offset_v: float, fmt: str) -> np.ndarray:
    """ADC codes of ``volts`` for a channel of full range ``range_v`` centred on ``offset_v``.

    Parameters
    ----------
    volts : ndarray
        Input voltages, V (NaN gives a hole code).
    range_v, offset_v : float
        Full scale (8 divisions) and centre voltage, V.
    fmt : {"BYTE", "WORD"}
        Transfer format; see the module docstring for the codes.

    Returns
    -------
    ndarray
        ``uint8`` (BYTE) or ``uint16`` (WORD) unsigned codes.
    """
    u = (np.asarray(volts, dtype=float) - offset_v) / range_v
    hole = ~np.isfinite(u)
    u = np.where(hole, 0.0, u)
    if fmt == "BYTE":
        codes = np.clip(np.rint(128.0 + 256.0 * u), 1, 255).astype(np.uint8)
    else:
        k = np.rint(4096.0 * np.clip(u, -1.0, 1.0))
        codes = np.where(k < -2016, 0x0100,
                         np.where(k > 2031, 0xFF00, 32768 + 16 * k)).astype(np.uint16)
    codes[hole] = 0
    return codes


@dataclass
class _Channel:
    scale_v: float = 1.0
    offset_v: float = 0.0
    coupling: str = "DC"
    display: bool = False
    probe: float = 1.0

    @property
    def range_v(self) -> float:
        return 8.0 * self.scale_v


@dataclass(frozen=True)
class _Trace:
    volts: np.ndarray
    range_v: float
    offset_v: float


@dataclass(frozen=True)
class _Record:
    dt: float
    x_origin: float
    t0s: tuple[float, ...]           # absolute simulated time of sample 0 of each segment, s
    traces: dict[int, _Trace]        # volts of shape (segments, points)

    @property
    def points(self) -> int:
        return next(iter(self.traces.values())).volts.shape[1] if self.traces else 0


class DigitizerEmulator(ScpiDevice):
    """An InfiniiVision-style scope whose inputs are the plant's conditioner outputs.

    Parameters
    ----------
    plant : Plant
        Provides ``acquire(t0, n, dt) -> dict[str, ndarray]`` (volts).
    clock : SimClock
        Simulated time; the emulator waits on it for each record.
    trigger : callable, optional
        ``trigger(t) -> t_edge | None``: the next external trigger edge at or after ``t``
        (the generator emulator's ``next_sync_edge``).
    channel_map : dict, optional
        Scope channel -> plant signal name (default CH1 force, CH2 accel1, CH3 accel2,
        CH4 drive).
    timing : DeviceTiming, optional
        Processing, arm/complete and transfer times (default: none).
    frontend : ScopeFrontEnd, optional
        The scope's sample clock against the generator's and its converter noise
        (simulators/plant/scope_frontend.py; default: locked, noiseless).
    """

    idn = "KEYSIGHT TECHNOLOGIES,DSOX3024T,MY00000002,07.50.2021102830"

    def __init__(self, plant, clock: SimClock,
                 trigger: Callable[[float], float | None] | None = None,
                 channel_map: dict[int, str] | None = None,
                 timing: DeviceTiming | None = None,
                 frontend: ScopeFrontEnd | None = None) -> None:
        self.plant = plant
        self.frontend = frontend or ScopeFrontEnd()
        self.clock = clock
        self.trigger = trigger
        self.channel_map = dict(channel_map or DEFAULT_CHANNEL_MAP)
        super().__init__(timing or DeviceTiming("ideal", clock))

    def reset(self) -> None:
        self.channels = {n: _Channel(display=(n == 1)) for n in range(1, N_CHANNELS + 1)}
        self.timebase_range_s = 1e-3
        self.position_s = 0.0
        self.reference = "CENT"
        self.trigger_source = "EXT"
        self.trigger_slope = "POS"
        self.trigger_sweep = "AUTO"
        self.points = 1000
        self.points_mode = "NORM"
        self.source = 1
        self.format = "BYTE"
        self.byte_order = "MSBF"
        self.unsigned = True
        self.running = True
        self.record: _Record | None = None
        self.acquire_mode = "RTIM"
        self.acquire_type = "NORM"
        self.segment_count = 2
        self.segment_index = 1
        self.segments_all = False

    # ------------------------------------------------------------ acquisition

    def record_timing(self) -> tuple[int, float]:
        """(points, dt in s) of the next record (of each segment) for the current timebase,
        points and acquisition mode."""
        points = self.points
        if self.acquire_mode == "SEGM":
            points = min(points, MEMORY_POINTS // self.segment_count)
        n = min(points, max(2, int(self.timebase_range_s * MAX_SAMPLE_RATE)))
        return n, self.timebase_range_s / n

    def acquire(self, channels: list[int]) -> _Record:
        """Arm, wait for the trigger and the record window (each segment's in segmented
        mode: a segment re-arms after the previous one and waits for the next trigger), take
        the plant's samples and complete (the profile's arm and complete times before the
        first window and after the last)."""
        n, dt = self.record_timing()
        x_origin = self.position_s - REFERENCE_FRACTION[self.reference] * self.timebase_range_s
        timing = self.timing
        armed = timing.spend(timing.draw(timing.profile.digitize_arm))
        t0s = []
        for _ in range(self.segment_count if self.acquire_mode == "SEGM" else 1):
            armed += max(0.0, -x_origin)   # the pre-trigger part must fill first
            external = self.trigger and self.trigger_source == "EXT"
            edge = self.trigger(armed) if external else None
            t0s.append((armed if edge is None else edge) + x_origin)
            armed = t0s[-1] + n * dt + REARM_S
        # The record's window is the scope's own (n samples of its clock); the plant is
        # sampled at those instants in the generator's time.
        timing.busy_until(t0s[-1] + n * dt)
        true_dt = self.frontend.sample_interval(dt)
        signals = [self.plant.acquire(t0, n, true_dt) for t0 in t0s]
        timing.spend(timing.draw(timing.profile.digitize_complete))
        traces = {}
        for ch in channels:
            settings = self.channels[ch]
            volts = np.array([np.asarray(seg[self.channel_map[ch]], dtype=float)
                              for seg in signals]) / settings.probe
            if settings.coupling == "AC":
                for row in volts:
                    finite = np.isfinite(row)
                    if finite.any():
                        row -= row[finite].mean()
            traces[ch] = _Trace(self.frontend.digitise(volts, settings.range_v),
                                settings.range_v, settings.offset_v)
        self.record = _Record(dt=dt, x_origin=x_origin, t0s=tuple(t0s), traces=traces)
        self.segment_index = len(t0s)
        self.running = False
        return self.record

    def _channel_list(self, args: tuple[str, ...]) -> list[int]:
        channels = []
        for text in args:
            match = _CHANNEL_WORD.match(text.strip())
            number = int(match.group(1) or 1) if match else 0
            if not 1 <= number <= N_CHANNELS:
                raise ScpiError(-224, f"{text.strip()!r} is not CHANnel1..CHANnel{N_CHANNELS}")
            if number not in self.channel_map:
                raise ScpiError(-221, f"CHANnel{number} has no signal in the simulated rig")
            channels.append(number)
        return channels

    def _digitize(self, call: Call) -> None:
        channels = self._channel_list(call.args) if call.args else self._displayed()
        for ch in channels:
            self.channels[ch].display = True
        self.acquire(channels)

    def _single(self, call: Call) -> None:
        self.acquire(self._displayed())

    def _displayed(self) -> list[int]:
        return [n for n, c in self.channels.items() if c.display and n in self.channel_map]

    # ------------------------------------------------------------ transfer

    def _trace(self) -> _Trace | None:
        """The source's trace to transfer: the indexed segment, or every segment one after
        the other with ``:WAVeform:SEGMented:ALL ON``."""
        full = None if self.record is None else self.record.traces.get(self.source)
        if full is None:
            return None
        if self.segments_all:
            return _Trace(full.volts.reshape(-1), full.range_v, full.offset_v)
        row = min(self.segment_index, full.volts.shape[0]) - 1
        return _Trace(full.volts[row], full.range_v, full.offset_v)

    def _y_scaling(self, range_v: float) -> tuple[float, int]:
        bits = 8 if self.format == "BYTE" else 16
        y_reference = 1 << (bits - 1) if self.unsigned else 0
        return range_v / (1 << bits), y_reference

    def _preamble(self, call: Call) -> str:
        trace = self._trace()
        if trace is None:
            n, dt = self.record_timing()
            x_origin = self.position_s - REFERENCE_FRACTION[self.reference] \
                * self.timebase_range_s
            range_v, offset_v = self.channels[self.source].range_v, \
                self.channels[self.source].offset_v
        else:
            n, dt, x_origin = self.record.points, self.record.dt, self.record.x_origin
            range_v, offset_v = trace.range_v, trace.offset_v
        y_increment, y_reference = self._y_scaling(range_v)
        return (f"{FORMAT_CODE[self.format]:+d},+0,{n:+d},+1,{dt:+.10E},{x_origin:+.10E},+0,"
                f"{y_increment:+.10E},{offset_v:+.10E},{y_reference:+d}")

    def _data(self, call: Call) -> bytes:
        self.timing.spend(self.timing.draw(self.timing.profile.transfer_fixed))
        trace = self._trace()
        if trace is None:
            self.errors.push(-230, f"Data corrupt or stale; CHANnel{self.source} holds no "
                                   "record: :DIGitize it first")
            return ieee_block(b"")
        if self.format == "ASC":
            return ieee_block(self._ascii(trace))
        codes = quantise(trace.volts, trace.range_v, trace.offset_v, self.format)
        if not self.unsigned:
            codes = (codes.astype(np.int32) - (128 if self.format == "BYTE" else 32768))
            codes = codes.astype(np.int8 if self.format == "BYTE" else np.int16)
        if self.format == "WORD":
            codes = codes.astype(codes.dtype.newbyteorder(">" if self.byte_order == "MSBF"
                                                          else "<"))
        return ieee_block(codes.tobytes())

    @staticmethod
    def _ascii(trace: _Trace) -> bytes:
        words = quantise(trace.volts, trace.range_v, trace.offset_v, "WORD").astype(float)
        volts = (words - 32768.0) * trace.range_v / 65536.0 + trace.offset_v
        volts[(words == 0x0100) | (words == 0xFF00)] = CLIPPED_ASCII_V
        buffer = io.StringIO()
        np.savetxt(buffer, volts[None, :], fmt="%+.6E", delimiter=",", newline="")
        return buffer.getvalue().encode()

    # ------------------------------------------------------------ settings

    def _set_scale(self, ch: int, scale_v: float) -> None:
        self.channels[ch].scale_v = self.clamp(scale_v, *SCALE_RANGE_V,
                                               f"CHANnel{ch} scale (V/div)")

    def _set_points(self, call: Call) -> None:
        value = parse_number(call.arg(), minimum=POINTS_RANGE[0], maximum=POINTS_RANGE[1])
        self.points = int(round(self.clamp(value, *POINTS_RANGE, "waveform points")))

    def _set_timebase(self, range_s: float) -> None:
        self.timebase_range_s = self.clamp(range_s, *TIMEBASE_RANGE_S, "timebase range (s)")

    def _points_query(self, call: Call) -> str:
        trace = self._trace()
        return f"{self.record_timing()[0] if trace is None else self.record.points:+d}"

    def _waveform_source(self, call: Call) -> None:
        self.source = self._channel_list((call.arg(),))[0]

    def commands(self) -> list[Command]:
        ch = "CHANnel#"

        def channel(call: Call) -> _Channel:
            return self.channels[call.suffix(0, maximum=N_CHANNELS)]

        def number(call: Call) -> float:
            return parse_number(call.arg())

        def nr3(value: float) -> str:
            return f"{value:+.10E}"

        def put(name: str, value: object) -> None:
            setattr(self, name, value)

        return [
            Command(f"{ch}:SCALe", lambda c: self._set_scale(c.suffix(0, N_CHANNELS),
                                                             number(c)), 1),
            Command(f"{ch}:SCALe?", lambda c: nr3(channel(c).scale_v)),
            Command(f"{ch}:RANGe", lambda c: self._set_scale(c.suffix(0, N_CHANNELS),
                                                             number(c) / 8.0), 1),
            Command(f"{ch}:RANGe?", lambda c: nr3(channel(c).range_v)),
            Command(f"{ch}:OFFSet", lambda c: setattr(channel(c), "offset_v", self.clamp(
                number(c), -OFFSET_LIMIT_V, OFFSET_LIMIT_V, "channel offset (V)")), 1),
            Command(f"{ch}:OFFSet?", lambda c: nr3(channel(c).offset_v)),
            Command(f"{ch}:COUPling", lambda c: setattr(
                channel(c), "coupling", parse_choice(c.arg(), ["AC", "DC"])), 1),
            Command(f"{ch}:COUPling?", lambda c: channel(c).coupling),
            Command(f"{ch}:DISPlay", lambda c: setattr(channel(c), "display",
                                                       parse_bool(c.arg())), 1),
            Command(f"{ch}:DISPlay?", lambda c: str(int(channel(c).display))),
            Command(f"{ch}:PROBe", lambda c: setattr(channel(c), "probe", self.clamp(
                number(c), 0.001, 10000.0, "probe attenuation")), 1),
            Command(f"{ch}:PROBe?", lambda c: nr3(channel(c).probe)),
            Command("TIMebase:RANGe", lambda c: self._set_timebase(number(c)), 1),
            Command("TIMebase:RANGe?", lambda c: nr3(self.timebase_range_s)),
            Command("TIMebase:SCALe", lambda c: self._set_timebase(10.0 * number(c)), 1),
            Command("TIMebase:SCALe?", lambda c: nr3(self.timebase_range_s / 10.0)),
            Command("TIMebase:POSition", lambda c: put("position_s", self.clamp(
                number(c), -500.0, 500.0, "timebase position (s)")), 1),
            Command("TIMebase:POSition?", lambda c: nr3(self.position_s)),
            Command("TIMebase:REFerence", lambda c: put("reference", parse_choice(
                c.arg(), ["LEFT", "CENTer", "RIGHt"])), 1),
            Command("TIMebase:REFerence?", lambda c: self.reference),
            Command("TRIGger[:EDGE]:SOURce", lambda c: put("trigger_source", self._trigger(
                c.arg())), 1),
            Command("TRIGger[:EDGE]:SOURce?", lambda c: self.trigger_source),
            Command("TRIGger[:EDGE]:SLOPe", lambda c: put("trigger_slope", parse_choice(
                c.arg(), ["POSitive", "NEGative", "EITHer", "ALTernate"])), 1),
            Command("TRIGger[:EDGE]:SLOPe?", lambda c: self.trigger_slope),
            Command("TRIGger:SWEep", lambda c: put("trigger_sweep", parse_choice(
                c.arg(), ["AUTO", "NORMal"])), 1),
            Command("TRIGger:SWEep?", lambda c: self.trigger_sweep),
            Command("ACQuire:SRATe?", lambda c: nr3(1.0 / self.record_timing()[1])),
            Command("ACQuire:POINts?", lambda c: f"{self.record_timing()[0]:+d}"),
            Command("WAVeform:SOURce", self._waveform_source, 1),
            Command("WAVeform:SOURce?", lambda c: f"CHAN{self.source}"),
            Command("WAVeform:FORMat", lambda c: put("format", parse_choice(
                c.arg(), ["BYTE", "WORD", "ASCii"])), 1),
            Command("WAVeform:FORMat?", lambda c: self.format),
            Command("WAVeform:BYTeorder", lambda c: put("byte_order", parse_choice(
                c.arg(), ["MSBFirst", "LSBFirst"])), 1),
            Command("WAVeform:BYTeorder?", lambda c: self.byte_order),
            Command("WAVeform:UNSigned", lambda c: put("unsigned", parse_bool(c.arg())), 1),
            Command("WAVeform:UNSigned?", lambda c: str(int(self.unsigned))),
            Command("WAVeform:POINts", self._set_points, 1),
            Command("WAVeform:POINts?", self._points_query),
            Command("WAVeform:POINts:MODE", lambda c: put("points_mode", parse_choice(
                c.arg(), ["NORMal", "MAXimum", "RAW"])), 1),
            Command("WAVeform:POINts:MODE?", lambda c: self.points_mode),
            Command("WAVeform:PREamble?", self._preamble),
            Command("WAVeform:DATA?", self._data),
            Command("ACQuire:MODE", lambda c: put("acquire_mode", self._acquire_mode(c)), 1),
            Command("ACQuire:MODE?", lambda c: self.acquire_mode),
            Command("ACQuire:TYPE", lambda c: put("acquire_type", self._acquire_type(c)), 1),
            Command("ACQuire:TYPE?", lambda c: self.acquire_type),
            Command("ACQuire:SEGMented:COUNt", self._segment_count, 1),
            Command("ACQuire:SEGMented:COUNt?", lambda c: f"{self.segment_count:+d}"),
            Command("ACQuire:SEGMented:INDex", self._segment_index, 1),
            Command("ACQuire:SEGMented:INDex?", lambda c: f"{self.segment_index:+d}"),
            Command("WAVeform:SEGMented:ALL", lambda c: put("segments_all", parse_bool(c.arg())), 1),
            Command("WAVeform:SEGMented:ALL?", lambda c: str(int(self.segments_all))),
            Command("WAVeform:SEGMented:COUNt?",
                    lambda c: f"{0 if self.record is None else len(self.record.t0s):+d}"),
            Command("WAVeform:SEGMented:TTAG?", self._time_tag),
            Command("WAVeform:VIEW", lambda c: parse_choice(c.arg(), ["MAIN"]) and None, 1),
            Command("WAVeform:VIEW?", lambda c: "MAIN"),
            Command("OPERegister:CONDition?", lambda c: f"{8 if self.running else 0:+d}"),
            Command("OPERegister[:EVENt]?", lambda c: "+0"),
            Command("DIGitize", self._digitize, N_CHANNELS),
            Command("SINGle", self._single),
            Command("RUN", lambda c: put("running", True)),
            Command("STOP", lambda c: put("running", False)),
        ]

    def _acquire_mode(self, call: Call) -> str:
        mode = parse_choice(call.arg(), ["RTIMe", "ETIMe", "SEGMented"])
        if mode == "ETIM":
            raise ScpiError(-221, "ACQuire:MODE ETIMe (equivalent time) is not emulated")
        return mode

    def _acquire_type(self, call: Call) -> str:
        kind = parse_choice(call.arg(), ["NORMal", "AVERage", "HRESolution", "PEAK"])
        if kind != "NORM":
            raise ScpiError(-221, f"ACQuire:TYPE {kind} is not emulated; use NORMal")
        return kind

    def _segment_count(self, call: Call) -> None:
        value = parse_number(call.arg(), minimum=2, maximum=MAX_SEGMENTS)
        self.segment_count = int(round(self.clamp(value, 2, MAX_SEGMENTS, "segment count")))

    def _segment_index(self, call: Call) -> None:
        acquired = 1 if self.record is None else len(self.record.t0s)
        value = parse_number(call.arg(), minimum=1, maximum=acquired)
        self.segment_index = int(round(self.clamp(value, 1, acquired, "segment index")))

    def _time_tag(self, call: Call) -> str:
        if self.record is None:
            return f"{0.0:+.10E}"
        t0s = self.record.t0s
        return f"{t0s[min(self.segment_index, len(t0s)) - 1] - t0s[0]:+.10E}"

    def _trigger(self, text: str) -> str:
        word = text.strip()
        if _CHANNEL_WORD.match(word):
            return f"CHAN{self._channel_list((word,))[0]}"
        return parse_choice(word, ["EXTernal", "LINE"])
