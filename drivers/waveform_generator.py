"""Keysight/Agilent 33500B-series waveform generator over a raw SCPI socket (port 5025).

Commands used (``\\n`` terminated both ways, channel 1, ``SOURce`` prefix omitted):
``FUNC SIN``, ``FREQ <Hz>``, ``VOLT <amp>``, ``VOLT:UNIT VPP|VRMS|DBM``,
``VOLT:OFFS <V>``, ``PHAS <deg>``, ``OUTP ON|OFF``, ``OUTP:LOAD 50|INF``,
``OUTP:SYNC ON|OFF``, ``APPL:SIN <f>,<amp>,<offset>`` and the queries of each
(``FREQ?`` -> ``+1.000000000000000E+03``, ``OUTP?`` -> ``0``/``1``, ``OUTP:LOAD?`` ->
``+5.000000000000000E+01`` or ``+9.900000000000000E+37`` for INF, ``VOLT:UNIT?`` ->
``VPP``, ``FUNC?`` -> ``SIN``), ``*IDN?``, ``*RST``, ``*CLS``, ``*OPC?``, ``SYST:ERR?``.

The identity must match ``Agilent Technologies,335..`` or ``Keysight Technologies,335..``.
Settings are checked against the instrument's ranges before anything is sent and the
error queue is read after each checked setting; :meth:`WaveformGenerator.set_frequency`
is the exception: one write, no readback, for the stepped-sine fast path.
:meth:`WaveformGenerator.run_list` steps a frequency list on the instrument's clock
(``FREQ:MODE LIST``, ``LIST:DWEL``, ``LIST:FREQ``, ``TRIG:SOUR IMM``, ``TRIG:DEL``, ``INIT``).
"""

from __future__ import annotations

import math
import re

import numpy as np

from effmass.drivers.errors import LimitError
from effmass.drivers.instrument import ScpiInstrument, checked_number, control, in_range
from effmass.drivers.transport import VisaTransport

MIN_FREQUENCY_HZ = 1e-6
#: Points of one frequency list (LIST:FREQuency); see simulators/generator_emulator.py.
LIST_MAX_POINTS = 128
#: Arbitrary waveforms: 8 to 1,000,000 points of volatile memory (the 33500B's standard arb
#: memory, docs: instrument-timing.md), 1 uSa/s to 250 MSa/s (data-sheet figure, unverified),
#: loaded as DAC codes -32767..+32767.
ARB_POINTS = (8, 1_000_000)
ARB_RATE_SA_S = (1e-6, 250e6)
ARB_FULL_SCALE = 32767
ARB_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,11}$")
#: Sine bandwidth by model number; other 335xx models get the smaller one.
MAX_SINE_HZ = {**dict.fromkeys(("33509", "33510", "33511", "33512"), 20e6),
               **dict.fromkeys(("33519", "33520", "33521", "33522"), 30e6)}
#: Amplitude range into 50 ohm, Vpp; into high impedance (INF) it doubles.
AMPLITUDE_50_OHM_VPP = (1e-3, 10.0)
#: |offset| + Vpp/2 may not exceed this into 50 ohm (doubles at INF), V.
PEAK_50_OHM_V = 5.0
HIGH_Z_OHM = math.inf
_HIGH_Z_REPLY = 9.9e37  # what OUTP:LOAD? answers for INFinity


def _parse_load(reply: str) -> float:
    ohm = float(reply)
    return HIGH_Z_OHM if ohm >= _HIGH_Z_REPLY else ohm


def _check_load(value, generator: WaveformGenerator) -> float:
    if isinstance(value, str) and value.upper().startswith("INF") or value == math.inf:
        return HIGH_Z_OHM
    return checked_number(value, 1.0, 10e3, "ohm", generator.NAME, "output load")


def _load_token(ohm: float) -> str:
    return "INF" if math.isinf(ohm) else f"{ohm:g}"


def load_scale(load_ohm: float) -> float:
    """Ratio of the displayed voltage at ``load_ohm`` to that at a matched 50 ohm load.

    The 50 ohm source drives ``R/(R + 50)`` of its open-circuit voltage into R, so the
    ratio is ``2 R / (R + 50)`` (2 into high impedance).
    """
    return 2.0 if math.isinf(load_ohm) else 2.0 * load_ohm / (load_ohm + 50.0)


def amplitude_range_vpp(load_ohm: float) -> tuple[float, float]:
    """Amplitude range of the 33500B, Vpp, for the configured output load.

    Parameters
    ----------
    load_ohm : float
        ``OUTP:LOAD`` setting, ohm (``inf`` for high impedance).

    Returns
    -------
    (min_vpp, max_vpp) : tuple of float
    """
    low, high = AMPLITUDE_50_OHM_VPP
    return low * load_scale(load_ohm), high * load_scale(load_ohm)


def vpp_in_unit(vpp: float, unit: str, load_ohm: float) -> float:
    """Express a sine amplitude in Vpp in ``unit`` (VPP, VRMS or DBM into ``load_ohm``)."""
    if unit == "VPP":
        return vpp
    vrms = vpp / (2.0 * math.sqrt(2.0))
    if unit == "VRMS":
        return vrms
    return 10.0 * math.log10(vrms ** 2 / load_ohm / 1e-3)


def _check_amplitude(value, generator: WaveformGenerator) -> float:
    load = WaveformGenerator.load.last(generator)
    unit = WaveformGenerator.amplitude_unit.last(generator)
    if unit == "DBM" and math.isinf(load):
        raise LimitError(generator.NAME, "an amplitude in dBm needs a finite output load; "
                         "set the amplitude unit to VPP or the load to 50 ohm.")
    low, high = (vpp_in_unit(v, unit, load) for v in amplitude_range_vpp(load))
    return checked_number(value, low, high, unit, generator.NAME, "amplitude")


def _check_offset(value, generator: WaveformGenerator) -> float:
    # |offset| + Vpp/2 <= peak is left to the instrument's error queue: the amplitude
    # may be changed after the offset.
    peak = PEAK_50_OHM_V * load_scale(WaveformGenerator.load.last(generator))
    return checked_number(value, -peak, peak, "V", generator.NAME, "offset")


def _check_frequency(value, generator: WaveformGenerator) -> float:
    return checked_number(value, MIN_FREQUENCY_HZ, generator.max_frequency_hz, "Hz",
                          generator.NAME, "frequency")


class WaveformGenerator(ScpiInstrument):
    """Keysight/Agilent 33500B (channel 1) driving the shaker's power amplifier."""

    NAME = "waveform generator"
    IDENTITY_PATTERN = re.compile(r"^(Agilent|Keysight) Technologies,335\d\d", re.IGNORECASE)
    EXPECTED = ("a 33500B-series generator ('Agilent Technologies,335..' or "
                "'Keysight Technologies,335..')")

    function = control("FUNC?", "FUNC {}", "Waveform shape (the rig uses 'SIN').",
                       map_values={"SIN": "SIN", "SQU": "SQU", "RAMP": "RAMP",
                                   "NOIS": "NOIS", "DC": "DC", "ARB": "ARB"})
    frequency = control("FREQ?", "FREQ {:.10g}", "Output frequency, Hz.",
                        validator=_check_frequency)
    amplitude = control("VOLT?", "VOLT {:.6g}",
                        "Amplitude in ``amplitude_unit`` (Vpp on the rig), checked against "
                        "the range for the configured load.", validator=_check_amplitude)
    amplitude_unit = control("VOLT:UNIT?", "VOLT:UNIT {}", "Amplitude unit VPP|VRMS|DBM.",
                             map_values={"VPP": "VPP", "VRMS": "VRMS", "DBM": "DBM"})
    offset = control("VOLT:OFFS?", "VOLT:OFFS {:.6g}", "DC offset, V.",
                     validator=_check_offset)
    phase_deg = control("PHAS?", "PHAS {:.6g}", "Phase of the waveform, degrees.",
                        validator=in_range(-360.0, 360.0, "deg", "phase"))
    output = control("OUTP?", "OUTP {}", "Output relay on (True) or off.",
                     map_values={True: "ON", False: "OFF"})
    load = control("OUTP:LOAD?", "OUTP:LOAD {}",
                   "Expected load, ohm (math.inf for high impedance, as for an amplifier).",
                   validator=_check_load, parse=_parse_load, token=_load_token)
    sync = control("OUTP:SYNC?", "OUTP:SYNC {}", "Sync output (scope trigger) on or off.",
                   map_values={True: "ON", False: "OFF"})

    @classmethod
    def _open_transport(cls, resource: str, timeout_s: float):
        return VisaTransport.open(resource, instrument=cls.NAME, timeout_s=timeout_s)

    @property
    def max_frequency_hz(self) -> float:
        """Sine bandwidth of this model (from the identity), Hz."""
        match = re.search(r",(\d{5})", self.identity)
        return MAX_SINE_HZ.get(match.group(1) if match else "", min(MAX_SINE_HZ.values()))

    def set_frequency(self, frequency_hz: float) -> None:
        """Fast path: validate, then a single ``FREQ`` write with no readback."""
        type(self).frequency.send(self, frequency_hz, check_errors=False)

    def apply_sine(self, frequency_hz: float, amplitude: float, offset_v: float = 0.0) -> None:
        """``APPL:SIN f,amp,offset``: sine, frequency, amplitude and offset in one command.

        The 33500B also turns the output on with APPLy.
        """
        f = _check_frequency(frequency_hz, self)
        amp = _check_amplitude(amplitude, self)
        off = _check_offset(offset_v, self)
        command = f"APPL:SIN {f:.10g},{amp:.6g},{off:.6g}"
        self.write(command)
        self._settings.update(function="SIN", frequency=f, amplitude=amp, offset=off,
                              output=True)
        self.check_errors(command)

    def run_list(self, frequencies_hz, dwell_s: float, delay_s: float) -> None:
        """Step the frequency on the instrument's own clock: ``dwell_s`` per point, the
        first step ``delay_s`` after the list is started, one sync edge per step.

        One message (``FREQ:MODE LIST;LIST:DWEL ..;LIST:FREQ ..;TRIG:SOUR IMM;TRIG:DEL ..;
        INIT``) and the error queue read once, so the list has started when this returns.

        Raises
        ------
        LimitError
            More than 128 points, or a frequency outside the model's range; nothing sent.
        InstrumentReportedError
            The generator refused part of it (the list is not running then).
        """
        values = [_check_frequency(f, self) for f in frequencies_hz]
        if not 1 <= len(values) <= LIST_MAX_POINTS:
            raise LimitError(self.NAME, f"a frequency list holds 1 to {LIST_MAX_POINTS} points, "
                             f"got {len(values)}; split the block.")
        dwell = checked_number(dwell_s, 1e-6, 3600.0, "s", self.NAME, "list dwell")
        delay = checked_number(delay_s, 0.0, 1000.0, "s", self.NAME, "list start delay")
        listed = ",".join(f"{f:.10g}" for f in values)
        command = (f"FREQ:MODE LIST;LIST:DWEL {dwell:.9g};LIST:FREQ {listed};TRIG:SOUR IMM;"
                   f"TRIG:DEL {delay:.9g};INIT")
        self._settings.pop("frequency", None)
        self.write(command)
        self.check_errors("frequency list")

    def load_arbitrary(self, name: str, samples, *, binary: bool = True) -> None:
        """Load one period of an arbitrary waveform (values in -1..+1, +-1 being
        +-amplitude/2) into volatile memory, replacing what was there: ``FUNC SIN``,
        ``DATA:VOL:CLE`` and ``DATA:ARB:DAC <name>,<codes>`` in one message, then the error
        queue. ``binary``: the DAC codes as an IEEE 488.2 definite-length block of
        big-endian 16-bit integers (``FORM:BORD NORM`` in the same message; 2 bytes a point),
        else as ASCII numbers (up to 7 bytes a point, each parsed by the instrument).

        Raises
        ------
        LimitError
            A bad name, too few or too many points, or values outside -1..+1; nothing sent.
        InstrumentReportedError
            The generator refused the waveform.
        """
        if not isinstance(name, str) or not ARB_NAME.match(name):
            raise LimitError(self.NAME, f"arb name {name!r}: 1 to 12 letters, digits or '_', "
                             "beginning with a letter.")
        try:
            values = np.asarray(samples, dtype=float).ravel()
        except (TypeError, ValueError):
            raise LimitError(self.NAME, "arbitrary waveform values must be numbers.") from None
        if not ARB_POINTS[0] <= values.size <= ARB_POINTS[1]:
            raise LimitError(self.NAME, f"an arbitrary waveform holds {ARB_POINTS[0]} to "
                             f"{ARB_POINTS[1]} points, got {values.size}.")
        if not np.all(np.isfinite(values) & (np.abs(values) <= 1.0)):
            raise LimitError(self.NAME, "arbitrary waveform values must lie in -1..+1 "
                             "(scale the waveform to its peak).")
        codes = np.round(values * ARB_FULL_SCALE).astype(np.int16)
        self._settings.pop("function", None)
        if binary:
            self.transport.write_binary(f"FUNC SIN;:DATA:VOL:CLE;:FORM:BORD NORM;:DATA:ARB:DAC "
                                        f"{name},", codes, "h", True)
        else:
            self.write(f"FUNC SIN;:DATA:VOL:CLE;:DATA:ARB:DAC {name},"
                       + ",".join(map(str, codes.tolist())))
        self.check_errors("arbitrary waveform load")

    def play_arbitrary(self, name: str, sample_rate: float, amplitude: float) -> None:
        """Play the loaded waveform ``name`` at ``sample_rate`` Sa/s and ``amplitude``
        (in ``amplitude_unit``, the waveform's full scale), output on: one message, then
        the error queue."""
        rate = checked_number(sample_rate, *ARB_RATE_SA_S, "Sa/s", self.NAME, "arb sample rate")
        amp = _check_amplitude(amplitude, self)
        command = f"FUNC:ARB {name};:FUNC:ARB:SRAT {rate:.10g};:VOLT {amp:.6g};:FUNC ARB;:OUTP ON"
        self.write(command)
        self._settings.update(function="ARB", amplitude=amp, output=True)
        self._settings.pop("frequency", None)
        self.check_errors("arbitrary waveform")

    def end_list(self) -> None:
        """``FREQ:MODE CW``: back to a fixed frequency (set it next)."""
        self.write("FREQ:MODE CW")

    def output_off(self) -> None:
        """Open the output relay and check that the instrument accepted it."""
        self.output = False

    def safe(self) -> None:
        """Output off."""
        self.output_off()
