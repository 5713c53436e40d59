"""Property-based fuzzing of everything that parses what an instrument or a file hands us.

Whatever the bytes or text, each parser either returns a value or raises its one typed error
(which the CLI prints as one line with exit 2); never another exception, never a hang.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from effmass.analysis.errors import AnalysisError
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.textio import parse_spectrum_text
from effmass.drivers.errors import CsvFormatError, MalformedReply
from effmass.drivers.ieee_block import Preamble, encode_block, parse_block
from effmass.drivers.press import parse_quantity
from effmass.drivers.press_csv import parse_press_csv

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# Text that looks enough like the real thing to reach the deeper branches.
_TOKENS = st.sampled_from(["#", "8", "0", "9", ",", "+", "-", "e", ".", "nan", "inf", "\n", " ",
                           "f_hz", "M1_kg", "M2_kg", "M_std_kg", ":", "stress_pa", "static_mass_kg",
                           "direction", "up", "1e308", "-1", "lbF", "N", "mm", "in", "\u00b5",
                           "Force", "Extension", "(N)", "(mm)", ";", "\t", "\x00", "1,5"])
_TEXT = st.one_of(st.text(max_size=300), st.lists(_TOKENS, max_size=120).map("".join))


@FUZZ
@given(st.one_of(st.binary(max_size=300),
                 st.binary(max_size=200).map(lambda b: encode_block(b)[: max(1, len(b) // 2)])))
def test_binary_blocks(data):
    try:
        payload = parse_block(data)
    except MalformedReply:
        return
    assert isinstance(payload, bytes) and len(payload) <= len(data)


@FUZZ
@given(st.one_of(_TEXT, st.lists(st.one_of(st.integers(-5, 10**6).map(str),
                                           st.floats().map(repr), st.text(max_size=5)),
                                 min_size=0, max_size=12).map(",".join)))
def test_waveform_preambles(text):
    try:
        preamble = Preamble.parse(text)
    except MalformedReply:
        return
    assert preamble.points >= 0


@FUZZ
@given(_TEXT, st.sampled_from(["force", "length"]))
def test_press_readings(text, kind):
    try:
        value = parse_quantity(text, kind)
    except ValueError:
        return
    assert isinstance(value, float)


@FUZZ
@given(_TEXT)
def test_press_csv_exports(text):
    try:
        curve = parse_press_csv(text, source="fuzz.csv")
    except CsvFormatError:
        return
    assert curve is not None


@FUZZ
@given(_TEXT)
def test_spectrum_text(text):
    try:
        spectrum = parse_spectrum_text(text, source="fuzz.csv")
    except AnalysisError:
        return
    assert isinstance(spectrum, Spectrum)
    assert np.all(spectrum.f_hz > 0)


@FUZZ
@given(st.lists(st.tuples(st.floats(allow_nan=True), st.floats(allow_nan=True),
                          st.floats(allow_nan=True)), min_size=1, max_size=30),
       st.one_of(st.floats(), st.just("x"), st.just("")), st.one_of(st.floats(), st.just("")))
def test_spectrum_text_numbers(rows, stress, mass):
    lines = [f"# stress_pa: {stress}", f"# static_mass_kg: {mass}", "f_hz,M1_kg,M2_kg"]
    lines += [",".join(repr(v) for v in row) for row in rows]
    try:
        spectrum = parse_spectrum_text("\n".join(lines))
    except AnalysisError:
        return
    assert math.isfinite(spectrum.stress_pa) and spectrum.static_mass_kg > 0


# -- SCPI replies read through the drivers (recorded-exchange harness, real transports) ------

def _scpi_reply():
    entry = st.tuples(st.integers(-999, 999), st.text(max_size=30)).map(
        lambda e: f'{e[0]:+d},"{e[1]}"')
    return st.one_of(_TEXT.map(str.strip), entry, st.sampled_from(['+0,"No error"', "0", '+0,',
                     '-350,"Queue overflow"', '"', ",", "+0 ,  \"No error\"", "1e3,\"x\""]))


@FUZZ
@given(st.lists(_scpi_reply(), min_size=1, max_size=40))
def test_scpi_error_queue_replies(replies):
    from effmass.drivers.errors import InstrumentReportedError
    from effmass.drivers.instrument import MAX_ERROR_READS
    from effmass.drivers.waveform_generator import WaveformGenerator
    from tests.drivers.protocol import expected_protocol

    replies = [r for r in replies if "\n" not in r and "\r" not in r] or ['+0,"No error"']
    # As many as the driver may read; it stops earlier at "+0,..." or a malformed entry.
    exchanges = [("SYST:ERR?", replies[i % len(replies)]) for i in range(MAX_ERROR_READS)]
    try:
        with expected_protocol(WaveformGenerator, exchanges) as gen:
            gen.check_errors("FREQ 1000")
    except InstrumentReportedError as exc:
        assert exc.code != 0 or "still not empty" in exc.instrument_message
    except MalformedReply as exc:
        assert "SYST:ERR?" in str(exc)
    except AssertionError as exc:   # the harness: the driver stopped earlier than replayed
        assert "exchanges never sent" in str(exc)


@FUZZ
@given(_TEXT.map(str.strip).filter(lambda t: "\n" not in t and "\r" not in t),
       st.sampled_from(["frequency", "output", "load", "function", "amplitude_unit", "sync"]))
def test_control_replies(reply, name):
    from effmass.drivers.waveform_generator import WaveformGenerator
    from tests.drivers.protocol import expected_protocol

    query = getattr(WaveformGenerator, name).get_cmd
    with expected_protocol(WaveformGenerator, [(query, reply)]) as gen:
        try:
            value = getattr(gen, name)
        except MalformedReply as exc:
            assert query in str(exc)
            return
    if name in ("frequency", "load"):
        assert isinstance(value, float)
    else:
        assert value in getattr(WaveformGenerator, name).map_values


@FUZZ
@given(_TEXT.map(str.strip).filter(lambda t: "\n" not in t and "\r" not in t))
def test_digitizer_scalar_replies(reply):
    from effmass.drivers.digitizer import Digitizer
    from tests.drivers.protocol import expected_protocol

    with expected_protocol(Digitizer, [(":ACQuire:SRATe?", reply)]) as scope:
        try:
            value = scope.sample_rate
        except MalformedReply:
            return
    assert isinstance(value, float)
