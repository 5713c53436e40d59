"""Keysight InfiniiVision-style digitizer (oscilloscope) over a raw SCPI socket.

Opening configures the transfer once (``\\n`` terminated, each followed by an error
check at the end)::

    :WAVeform:FORMat WORD          (or BYTE)
    :WAVeform:BYTeorder MSBFirst
    :WAVeform:UNSigned ON
    :WAVeform:POINts:MODE RAW
    :TIMebase:REFerence LEFT
    :TIMebase:POSition 0           (record starts at the trigger)
    :TRIGger:EDGE:SOURce EXTernal  (the generator's sync output)
    :ACQuire:MODE RTIMe            (single records, whatever a stopped run left)

Identity: ``*IDN?`` must match ``KEYSIGHT TECHNOLOGIES,DSO..``/``MSO..`` (or AGILENT).

Per acquisition: :meth:`Digitizer.set_record` (``:TIMebase:RANGe <s>``,
``:WAVeform:POINts <n>``, ``SYST:ERR?``, ``:ACQuire:SRATe?``), :meth:`Digitizer.digitize`
(``:DIGitize CHANnel1,CHANnel2,...;*OPC?``, one message), :meth:`Digitizer.fetch` (per
channel ``:WAVeform:SOURce CHANnel<n>;DATA?`` read as a binary block, one message; when the
channel or the record changed since the last fetch, ``:WAVeform:SOURce CHANnel<n>;PREamble?``
first, then ``:WAVeform:DATA?``). Special
codes (holes, clipping) are documented in :mod:`drivers.ieee_block`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from effmass.drivers.errors import IncompleteRecord, InstrumentTimeout, LimitError
from effmass.drivers.ieee_block import FORMAT_BYTE, FORMAT_NAMES, FORMAT_WORD, Preamble, codes_to_volts, special_codes
from effmass.drivers.instrument import ScpiInstrument, checked_number, control, in_range
from effmass.drivers.transport import VisaTransport

#: The scope's analog inputs, by number.
ANALOG_CHANNELS = (1, 2, 3, 4)
#: Full-scale vertical range (8 divisions) at 1 Mohm input, V.
RANGE_V = (8e-3, 40.0)
MAX_OFFSET_V = 40.0
COUPLINGS = ("AC", "DC")
POINTS = (10, 8_000_000)
#: Record lengths (10 divisions), s.
RECORD_S = (2e-8, 500.0)
#: Segments of one segmented acquisition (DSOX3024T: 1000; the 4000X has more).
MAX_SEGMENTS = 1000
_RANGE_STEPS = (1.0, 2.0, 5.0)
#: What an exchange is expected to take beyond the signal itself, for the link's reply guard
#: (estimates, docs instrument-timing.md: arm to complete 20-60 ms; a transfer 2-5 ms plus
#: the bytes at 2-8 MB/s, taken here at a slower 1 MB/s).
DIGITIZE_OVERHEAD_S = 0.06
TRANSFER_FIXED_S = 0.005
TRANSFER_BYTES_PER_S = 1e6
#: Command prefixes that may change a preamble (upper case; :WAVeform:SOURce does not).
_SCALING_COMMANDS = (":TIM", ":CHAN", ":ACQ", ":WAV:POIN", ":WAVEFORM:POIN", ":WAV:FORM",
                     ":WAVEFORM:FORM", "*RST")


def next_range_125(range_v: float) -> float:
    """Smallest value of the 1-2-5 sequence strictly above ``range_v``.

    Parameters
    ----------
    range_v : float
        Present full-scale range, V (> 0).

    Returns
    -------
    float
        E.g. 0.8 -> 1.0, 1.0 -> 2.0, 2.5 -> 5.0, 5.0 -> 10.0.
    """
    decade = 10.0 ** math.floor(math.log10(range_v))
    for factor in (*_RANGE_STEPS, 10.0):
        candidate = factor * decade
        # A range read back as 1.9999999 V is the 2 V range: step to 5 V, not onto 2 V.
        if candidate > range_v * (1 + 1e-9):
            return candidate
    return 20.0 * decade


@dataclass(frozen=True)
class Capture:
    """One record of several channels.

    Attributes
    ----------
    dt : float
        Sample interval, s.
    t0 : float
        Time of sample 0 relative to the trigger, s.
    volts : mapping of int to ndarray
        Read-only voltages at the digitizer inputs per channel, V.
    overload : mapping of int to bool
        True where the channel clipped (low or high) at least once.
    codes : mapping of int to ndarray, or None
        Raw codes, when asked for.
    """

    dt: float
    t0: float
    volts: Mapping[int, np.ndarray]
    overload: Mapping[int, bool]
    codes: Mapping[int, np.ndarray] | None = None
    _segment_overload: Mapping[int, np.ndarray] = field(
        default_factory=lambda: MappingProxyType({}))

    @property
    def n(self) -> int:
        """Samples per channel."""
        return len(next(iter(self.volts.values())))

    def times(self) -> np.ndarray:
        """Sample times relative to the trigger, s."""
        return self.t0 + self.dt * np.arange(self.n)

    def segment(self, k: int) -> Capture:
        """Segment ``k`` of a segmented record (volts of shape ``(segments, n)``) as a
        record of its own; the overload flags are those of the segment."""
        volts = {ch: v[k] for ch, v in self.volts.items()}
        codes = None if self.codes is None else MappingProxyType(
            {ch: c[k] for ch, c in self.codes.items()})
        return Capture(self.dt, self.t0, MappingProxyType(volts), MappingProxyType(
            {ch: bool(self.segment_overload[ch][k]) for ch in volts}), codes)

    @property
    def segment_overload(self) -> Mapping[int, np.ndarray]:
        """Per channel, which segments clipped (one flag per row of a segmented record)."""
        return self._segment_overload


def _check_channel(n, instrument: str) -> int:
    if n not in ANALOG_CHANNELS:
        raise LimitError(instrument, f"digitizer channel {n!r} does not exist; use one of "
                         f"{ANALOG_CHANNELS} (see the channel map in the rig config).")
    return int(n)


def _check_points(value, digitizer: Digitizer) -> int:
    points = checked_number(value, *POINTS, "points", digitizer.NAME, "record length")
    if points != int(points):
        raise LimitError(digitizer.NAME, f"record length must be a whole number of points, "
                         f"got {value!r}.")
    return int(points)


class Digitizer(ScpiInstrument):
    """InfiniiVision-style scope acquiring force and acceleration channels.

    Parameters
    ----------
    transport : VisaTransport
        Open link.
    fmt : {"WORD", "BYTE"}
        Transfer format (WORD: 16-bit unsigned, MSB first).
    """

    NAME = "digitizer"
    IDENTITY_PATTERN = re.compile(r"^(KEYSIGHT|AGILENT) TECHNOLOGIES,(DSO|MSO)", re.IGNORECASE)
    EXPECTED = "an InfiniiVision oscilloscope ('KEYSIGHT TECHNOLOGIES,DSO..' or 'MSO..')"

    timebase_range = control(":TIMebase:RANGe?", ":TIMebase:RANGe {:.10g}",
                             "Record length (10 divisions), s.",
                             validator=in_range(*RECORD_S, "s", "record length"))
    sample_rate = control(":ACQuire:SRATe?", None, "Acquisition sample rate, Sa/s.")
    points = control(":WAVeform:POINts?", ":WAVeform:POINts {:d}",
                     "Points transferred per channel.", validator=_check_points, parse=int)

    def __init__(self, transport, fmt: str = "WORD"):
        super().__init__(transport)
        formats = {name.upper(): code for code, name in FORMAT_NAMES.items()
                   if code in (FORMAT_BYTE, FORMAT_WORD)}
        if fmt.upper() not in formats:
            raise LimitError(self.NAME, f"transfer format {fmt!r} is not supported; use "
                             "'WORD' or 'BYTE'.")
        self.format = formats[fmt.upper()]
        self._channels: dict[int, tuple[float, float, str]] = {}
        self._preambles: dict[int, Preamble] = {}
        self.segments = 1
        self.trigger_delay_s = 0.0
        #: Waveform data bytes transferred so far (the codes of every DATA? block).
        self.bytes_received = 0

    @classmethod
    def _open_transport(cls, resource: str, timeout_s: float):
        return VisaTransport.open(resource, instrument=cls.NAME, timeout_s=timeout_s)

    @classmethod
    def open(cls, resource: str, timeout_s: float = 5.0, **options) -> Digitizer:
        """As :meth:`Instrument.open`, with a longer default timeout for transfers."""
        return super().open(resource, timeout_s, **options)

    def write(self, command: str) -> None:
        """Send ``command``; one that can change the record's scaling voids cached preambles."""
        if command.upper().startswith(_SCALING_COMMANDS):
            self._preambles.clear()
        super().write(command)

    def _configure(self) -> None:
        for command in (f":WAVeform:FORMat {FORMAT_NAMES[self.format]}",
                        ":WAVeform:BYTeorder MSBFirst", ":WAVeform:UNSigned ON",
                        ":WAVeform:POINts:MODE RAW", ":TIMebase:REFerence LEFT",
                        ":TIMebase:POSition 0", ":TRIGger:EDGE:SOURce EXTernal",
                        ":ACQuire:MODE RTIMe"):
            self.write(command)
        self.check_errors("transfer and trigger setup")

    def setup_channel(self, n: int, range_v: float, offset_v: float = 0.0,
                      coupling: str = "AC") -> None:
        """Set the full-scale range (8 divisions), offset and coupling of channel ``n``.

        Raises
        ------
        LimitError
            Unknown channel, range outside 8 mV..40 V, offset beyond 40 V, or a coupling
            other than AC/DC; nothing was sent.
        """
        n = _check_channel(n, self.NAME)
        rng = checked_number(range_v, *RANGE_V, "V", self.NAME, f"channel {n} range")
        offset = checked_number(offset_v, -MAX_OFFSET_V, MAX_OFFSET_V, "V", self.NAME,
                                f"channel {n} offset")
        if str(coupling).upper() not in COUPLINGS:
            raise LimitError(self.NAME, f"channel {n} coupling must be AC or DC, "
                             f"got {coupling!r}.")
        coupling = str(coupling).upper()
        # If the scope refuses the change, the channel's setting is unknown, not the old one.
        self._channels.pop(n, None)
        self.write(f":CHANnel{n}:RANGe {rng:.6g}")
        self.write(f":CHANnel{n}:OFFSet {offset:.6g}")
        self.write(f":CHANnel{n}:COUPling {coupling}")
        self.check_errors(f"setup of channel {n}")
        self._channels[n] = (rng, offset, coupling)

    def channel_range(self, n: int) -> float:
        """Full-scale range of channel ``n``, V (asked only if not set by this driver)."""
        n = _check_channel(n, self.NAME)
        if n not in self._channels:
            command = f":CHANnel{n}:RANGe?"
            reply = self.query(command)
            try:
                return float(reply)
            except ValueError:
                raise self.malformed(command, reply, "is not a range in V") from None
        return self._channels[n][0]

    def range_up(self, n: int) -> float:
        """Switch channel ``n`` to the next range of the 1-2-5 sequence (after an overload).

        The sequence is capped at the largest range, 40 V.

        Returns
        -------
        float
            The new full-scale range, V.

        Raises
        ------
        LimitError
            The channel is already at its largest range.
        """
        present = self.channel_range(n)
        # The top range (40 V) is not a 1-2-5 value: step onto it from 20 V.
        new = min(next_range_125(present), RANGE_V[1])
        if present >= RANGE_V[1] * (1 - 1e-9):
            raise LimitError(self.NAME, f"channel {n} overloads at its largest range "
                             f"({present:g} V); lower the drive amplitude or add an "
                             "attenuator.")
        _, offset, coupling = self._channels.get(n, (present, 0.0, "AC"))
        self.setup_channel(n, new, offset, coupling)
        return new

    def set_record(self, duration_s: float, points: int) -> tuple[float, int]:
        """Set the record length and the points to transfer per channel.

        Parameters
        ----------
        duration_s : float
            Record length, s (``:TIMebase:RANGe``, 10 divisions).
        points : int
            Requested points per channel.

        Returns
        -------
        (dt, n) : tuple of float, int
            Expected sample interval, s, and points: fewer than requested when the
            sample rate (``:ACQuire:SRATe?``) gives fewer in the record. The preamble
            of each fetch is authoritative.
        """
        cls = type(self)
        settings = ((cls.timebase_range, cls.timebase_range.validate(self, duration_s)),
                    (cls.points, cls.points.validate(self, points)))
        for setting, value in settings:
            setting.send(self, value, check_errors=False)
        self.check_errors("record setup")
        rate = self.sample_rate
        if not (math.isfinite(rate) and rate > 0):
            raise self.malformed(":ACQuire:SRATe?", str(rate), "is not a positive rate")
        duration = cls.timebase_range.last(self)
        n = max(1, min(cls.points.last(self), int(duration * rate + 0.5)))
        return duration / n, n

    def set_segments(self, count: int | None) -> None:
        """Segmented acquisition of ``count`` records, one per trigger, transferred all in
        one block per channel (``:ACQuire:MODE SEGMented``, ``:ACQuire:SEGMented:COUNt``,
        ``:WAVeform:SEGMented:ALL ON``); None for single records (``:ACQuire:MODE RTIMe``).

        Raises
        ------
        LimitError
            A count outside 2..1000; nothing was sent.
        """
        if count is None:
            self.write(":ACQuire:MODE RTIMe")
            self.segments = 1
        else:
            n = int(checked_number(count, 2, MAX_SEGMENTS, "segments", self.NAME,
                                   "segment count"))
            self.write(f":ACQuire:MODE SEGMented;:ACQuire:SEGMented:COUNt {n};"
                       ":WAVeform:SEGMented:ALL ON")
            self.segments = n
        self.check_errors("acquisition mode")

    def set_segmented_record(self, count: int, delay_s: float, duration_s: float,
                             points: int) -> None:
        """Segmented acquisition of ``count`` records of ``duration_s`` and ``points``, each
        starting ``delay_s`` after its trigger, in one message and without reading the error
        queue (read it once per block with :meth:`check_errors`, before trusting the data)::

            :ACQuire:MODE SEGMented;:ACQuire:SEGMented:COUNt <n>;:WAVeform:SEGMented:ALL ON;
            :TIMebase:POSition <s>;:TIMebase:RANGe <s>;:WAVeform:POINts <n>

        Raises
        ------
        LimitError
            A count outside 2..1000, a delay outside 0..500 s, a record length or point
            count the driver refuses; nothing was sent.
        """
        n = int(checked_number(count, 2, MAX_SEGMENTS, "segments", self.NAME, "segment count"))
        delay = checked_number(delay_s, 0.0, 500.0, "s", self.NAME, "trigger delay")
        cls = type(self)
        duration = cls.timebase_range.validate(self, duration_s)
        n_points = cls.points.validate(self, points)
        self.write(f":ACQuire:MODE SEGMented;:ACQuire:SEGMented:COUNt {n};"
                   f":WAVeform:SEGMented:ALL ON;:TIMebase:POSition {delay:.9g};"
                   f":TIMebase:RANGe {duration:.10g};:WAVeform:POINts {n_points:d}")
        self.segments, self.trigger_delay_s = n, delay
        self._settings.update(timebase_range=duration, points=n_points)

    def set_trigger_delay(self, delay_s: float) -> None:
        """Start each record ``delay_s`` after its trigger (``:TIMebase:POSition``, the
        reference being LEFT)."""
        delay = checked_number(delay_s, 0.0, 500.0, "s", self.NAME, "trigger delay")
        self.write(f":TIMebase:POSition {delay:.9g}")
        self.trigger_delay_s = delay

    def digitize(self, channels: Iterable[int], extra_wait_s: float = 0.0) -> None:
        """Acquire one record (every segment, when segmented) of ``channels`` and wait
        until it is complete.

        The reply timeout is raised for the wait to the link timeout plus twice the
        record length (a record has to wait for its trigger and fill) plus
        ``extra_wait_s`` (the time segmented triggers take to come), s.
        """
        chans = [_check_channel(n, self.NAME) for n in channels]
        sources = ",".join(f"CHANnel{n}" for n in chans)
        record_s = type(self).timebase_range.last(self)
        link_timeout = self.transport.timeout_s
        wait_s = link_timeout + 2.0 * record_s + float(extra_wait_s)
        self.transport.timeout_s = wait_s
        command = f":DIGitize {sources};*OPC?"
        try:
            with self.transport.expecting(2.0 * record_s + float(extra_wait_s) + DIGITIZE_OVERHEAD_S):
                reply = self.query(command)
            if reply.lstrip("+") != "1":
                raise self.malformed(command, reply, "is not 1")
        except InstrumentTimeout as exc:
            raise InstrumentTimeout(
                self.NAME, f"the digitizer did not complete the record of {sources} within "
                f"{wait_s:g} s after :DIGitize: either it stopped answering (check that it is on "
                "and not busy) or no trigger came on EXTernal (check the cable from the "
                "generator's sync output and that the generator output is on).",
                command="*OPC?") from exc
        finally:
            self.transport.timeout_s = link_timeout

    def _read_codes(self, n: int) -> tuple[Preamble, np.ndarray]:
        # One message per query: the source goes with the preamble or, once the preamble
        # is known, with the data (one round trip per channel).
        source = f":WAVeform:SOURce CHANnel{n}"
        preamble = self._preambles.get(n)
        if preamble is None:
            preamble = Preamble.parse(self.query(f"{source};PREamble?"))
            data = ":WAVeform:DATA?"
        else:
            data = f"{source};DATA?"
        width = 2 if self.format == FORMAT_WORD else 1
        size = width * self.segments * self._settings.get("points", preamble.points)
        with self.transport.expecting(TRANSFER_FIXED_S + size / TRANSFER_BYTES_PER_S):
            codes = self.transport.query_binary(data, "H" if width == 2 else "B", True)
        self.bytes_received += codes.nbytes
        if len(codes) != preamble.points * self.segments and n in self._preambles:
            # The record changed behind the cached preamble: ask again, once.
            preamble = Preamble.parse(self.query(":WAVeform:PREamble?"))
        if len(codes) != preamble.points * self.segments:
            raise self.malformed(":WAVeform:DATA?", f"{len(codes)} samples",
                                 f"disagrees with the preamble's {preamble.points} points x "
                                 f"{self.segments} segments")
        self._preambles[n] = preamble
        return preamble, codes.reshape(self.segments, preamble.points) \
            if self.segments > 1 else codes

    def fetch(self, channels: Iterable[int], keep_codes: bool = False) -> Capture:
        """Transfer the last record of ``channels`` (after :meth:`digitize`).

        Returns
        -------
        Capture
            Volts per channel, the overload flags (clip codes) and optionally raw codes.

        Raises
        ------
        IncompleteRecord
            A channel contains holes (code 0x00): digitize again.
        MalformedReply
            Bad preamble or block, or a length disagreeing with the preamble.
        """
        volts, overload, codes_by_channel, segment_overload = {}, {}, {}, {}
        first: Preamble | None = None
        for n in (_check_channel(n, self.NAME) for n in channels):
            preamble, codes = self._read_codes(n)
            first = first or preamble
            if preamble.points != first.points or preamble.x_increment != first.x_increment:
                raise self.malformed(":WAVeform:PREamble?", preamble.to_text(),
                                     f"has another time base than channel {next(iter(volts))}")
            hole, low, high = special_codes(codes, self.format)
            if hole.any():
                raise IncompleteRecord(self.NAME, f"channel {n} record has {int(hole.sum())} "
                                       "empty samples: the acquisition did not complete "
                                       "(trigger missing?). Check the sync cable and "
                                       "digitize again.")
            clipped = low | high
            overload[n] = bool(clipped.any())
            segment_overload[n] = clipped.any(axis=-1) if clipped.ndim > 1 else clipped.any()
            v = codes_to_volts(codes, preamble)
            v.setflags(write=False)
            volts[n] = v
            codes_by_channel[n] = codes
        if first is None:
            raise LimitError(self.NAME, "fetch needs at least one channel.")
        return Capture(dt=first.x_increment, t0=first.t0, volts=MappingProxyType(volts),
                       overload=MappingProxyType(overload),
                       codes=MappingProxyType(codes_by_channel) if keep_codes else None,
                       _segment_overload=MappingProxyType(segment_overload))

    def run(self) -> None:
        """``:RUN``: free-running acquisition (for the front panel)."""
        self.write(":RUN")

    def stop(self) -> None:
        """``:STOP``."""
        self.write(":STOP")

    def single(self) -> None:
        """``:SINGle``: arm one acquisition."""
        self.write(":SINGle")
