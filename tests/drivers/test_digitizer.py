"""Digitizer against recorded exchanges: setup, record, digitize, fetch, overloads."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.drivers.digitizer import Digitizer, next_range_125
from effmass.drivers.errors import (
    IdentityMismatch,
    IncompleteRecord,
    InstrumentReportedError,
    InstrumentTimeout,
    LimitError,
    MalformedReply,
)
from effmass.drivers.ieee_block import Preamble, encode_block
from tests.drivers.protocol import SILENT, expected_protocol

IDN = "KEYSIGHT TECHNOLOGIES,DSOX3024T,MY12345,07.50.2021102830"
OK = ("SYST:ERR?", '+0,"No error"')
CONFIGURE = [(":WAVeform:FORMat WORD", None), (":WAVeform:BYTeorder MSBFirst", None),
             (":WAVeform:UNSigned ON", None), (":WAVeform:POINts:MODE RAW", None),
             (":TIMebase:REFerence LEFT", None), (":TIMebase:POSition 0", None),
             (":TRIGger:EDGE:SOURce EXTernal", None), (":ACQuire:MODE RTIMe", None), OK]
PRE = Preamble(format=1, type=0, points=4, count=1, x_increment=1e-5, x_origin=0.0,
               x_reference=0, y_increment=1e-4, y_origin=0.0, y_reference=32768)


def word_block(codes):
    return encode_block(np.asarray(codes, dtype=">u2").tobytes()) + b"\n"


def test_open_configures_transfer():
    with expected_protocol(Digitizer, [("*IDN?", IDN)] + CONFIGURE, connect=True) as scope:
        assert scope.identity == IDN


def test_generator_answering_on_the_scope_address_is_rejected():
    with pytest.raises(IdentityMismatch, match="InfiniiVision"):
        with expected_protocol(Digitizer, [("*IDN?", "Keysight Technologies,33522B,X,1")],
                               connect=True):
            pass


def test_setup_channel_and_limits():
    exchanges = [(":CHANnel2:RANGe 0.8", None), (":CHANnel2:OFFSet 0", None),
                 (":CHANnel2:COUPling AC", None), OK]
    with expected_protocol(Digitizer, exchanges) as scope:
        scope.setup_channel(2, 0.8)
        with pytest.raises(LimitError, match="channel 5"):
            scope.setup_channel(5, 1.0)
        with pytest.raises(LimitError, match="range 100 V"):
            scope.setup_channel(1, 100.0)
        with pytest.raises(LimitError, match="coupling"):
            scope.setup_channel(1, 1.0, coupling="GND")


def test_channel_setup_refused_by_the_scope_raises_its_message():
    exchanges = [(":CHANnel4:RANGe 0.008", None), (":CHANnel4:OFFSet 35", None),
                 (":CHANnel4:COUPling DC", None),
                 ("SYST:ERR?", '-222,"Data out of range"'), OK]
    with expected_protocol(Digitizer, exchanges) as scope:
        with pytest.raises(InstrumentReportedError, match="reported after setup of channel 4: -222,Data out"):
            scope.setup_channel(4, 0.008, offset_v=35.0, coupling="dc")


def test_range_up_follows_125_and_stops_at_the_top():
    exchanges = [(":CHANnel1:RANGe?", "+2.00000E+01"),
                 (":CHANnel1:RANGe 40", None), (":CHANnel1:OFFSet 0", None),
                 (":CHANnel1:COUPling AC", None), OK]
    with expected_protocol(Digitizer, exchanges) as scope:
        assert scope.range_up(1) == 40.0
        with pytest.raises(LimitError, match="largest range"):
            scope.range_up(1)


@pytest.mark.parametrize("present, expected", [(0.8, 1.0), (1.0, 2.0), (1.9999999999, 5.0),
                                               (2.0, 5.0), (2.5, 5.0), (5.0, 10.0),
                                               (9.0, 10.0), (0.016, 0.02)])
def test_next_range_125(present, expected):
    assert next_range_125(present) == pytest.approx(expected)


@settings(max_examples=80, deadline=None)
@given(st.floats(min_value=1e-3, max_value=39.0, allow_nan=False))
def test_next_range_is_the_next_125_value(present):
    new = next_range_125(present)
    mantissa = new / 10.0 ** np.floor(np.log10(new) + 1e-12)
    assert min(abs(mantissa - m) for m in (1.0, 2.0, 5.0)) < 1e-9
    assert present < new <= 2.5 * present * (1 + 1e-9)


def test_set_record_reads_back_sample_rate():
    exchanges = [(":TIMebase:RANGe 0.01", None), (":WAVeform:POINts 1000", None), OK,
                 (":ACQuire:SRATe?", "+5.00000000E+05")]
    with expected_protocol(Digitizer, exchanges) as scope:
        # 0.01 s at 500 kSa/s holds 5000 samples: the requested 1000 are all there
        assert scope.set_record(0.01, 1000) == (pytest.approx(1e-5), 1000)


def test_set_record_with_too_low_sample_rate_gives_fewer_points():
    exchanges = [(":TIMebase:RANGe 0.01", None), (":WAVeform:POINts 1000", None), OK,
                 (":ACQuire:SRATe?", "+5.00000000E+04")]
    with expected_protocol(Digitizer, exchanges) as scope:
        assert scope.set_record(0.01, 1000) == (pytest.approx(2e-5), 500)
        with pytest.raises(LimitError, match="whole number"):
            scope.set_record(0.01, 10.5)


def test_digitize_scales_the_timeout_with_the_record():
    exchanges = [(":TIMebase:RANGe 2", None), (":WAVeform:POINts 1000", None), OK,
                 (":ACQuire:SRATe?", "+1.0E+03"),
                 (":DIGitize CHANnel1,CHANnel2,CHANnel3;*OPC?", "1")]
    with expected_protocol(Digitizer, exchanges) as scope:
        scope.set_record(2.0, 1000)
        scope.digitize([1, 2, 3])
        assert scope.fake.query_timeouts_ms[-1] == 2000 + 4000
        assert scope.transport.timeout_s == 2.0


def test_digitize_timeout_names_the_command():
    exchanges = [(":TIMebase:RANGe?", "+1.0E-02"), (":DIGitize CHANnel1;*OPC?", SILENT)]
    with expected_protocol(Digitizer, exchanges) as scope:
        with pytest.raises(InstrumentTimeout, match="record of CHANnel1 within 2.02 s.*sync"):
            scope.digitize([1])
        assert scope.transport.timeout_s == 2.0


def test_fetch_scales_codes_and_reuses_preamble():
    codes1 = [32768, 32778, 32758, 32768]
    codes2 = [0x0200, 0xFEFF, 0x8000, 0xFF00]   # last one clipped high
    exchanges = [(":WAVeform:SOURce CHANnel1;PREamble?", PRE.to_text()),
                 (":WAVeform:DATA?", word_block(codes1)),
                 (":WAVeform:SOURce CHANnel2;PREamble?", PRE.to_text()),
                 (":WAVeform:DATA?", word_block(codes2)),
                 (":WAVeform:SOURce CHANnel1;DATA?", word_block(codes1))]
    with expected_protocol(Digitizer, exchanges) as scope:
        cap = scope.fetch([1, 2])
        assert cap.dt == 1e-5 and cap.t0 == 0.0 and cap.n == 4
        np.testing.assert_allclose(cap.volts[1], [0.0, 1e-3, -1e-3, 0.0])
        assert cap.overload == {1: False, 2: True}
        np.testing.assert_allclose(cap.times(), [0, 1e-5, 2e-5, 3e-5])
        with pytest.raises(ValueError):
            cap.volts[1][0] = 1.0            # read-only record
        again = scope.fetch([1], keep_codes=True)
        assert list(again.codes[1]) == codes1


def test_fetch_byte_format_clip_low_and_hole():
    pre = Preamble(format=0, type=0, points=3, count=1, x_increment=1e-6, x_origin=-1e-6,
                   x_reference=0, y_increment=0.01, y_origin=0.0, y_reference=128)
    exchanges = [(":WAVeform:SOURce CHANnel3;PREamble?", pre.to_text()),
                 (":WAVeform:DATA?", encode_block(bytes([1, 128, 200])) + b"\n"),
                 (":WAVeform:SOURce CHANnel3;DATA?", encode_block(bytes([0, 128, 200])) + b"\n")]
    with expected_protocol(Digitizer, exchanges, fmt="BYTE") as scope:
        cap = scope.fetch([3])
        assert cap.overload[3] and cap.t0 == -1e-6
        np.testing.assert_allclose(cap.volts[3], [-1.27, 0.0, 0.72])
        with pytest.raises(IncompleteRecord, match="channel 3 record has 1 empty"):
            scope.fetch([3])


def test_fetch_refreshes_a_stale_preamble_once_then_fails():
    longer = Preamble(**{**PRE.__dict__, "points": 5})
    exchanges = [(":WAVeform:SOURce CHANnel1;PREamble?", PRE.to_text()),
                 (":WAVeform:DATA?", word_block([32768] * 4)),
                 (":WAVeform:SOURce CHANnel1;DATA?", word_block([32768] * 5)),
                 (":WAVeform:PREamble?", longer.to_text()),
                 (":WAVeform:SOURce CHANnel1;DATA?", word_block([32768] * 3)),
                 (":WAVeform:PREamble?", longer.to_text())]
    with expected_protocol(Digitizer, exchanges) as scope:
        scope.fetch([1])
        assert scope.fetch([1]).n == 5
        with pytest.raises(MalformedReply, match="3 samples"):
            scope.fetch([1])


def test_corrupt_block_is_malformed():
    exchanges = [(":WAVeform:SOURce CHANnel1;PREamble?", PRE.to_text()),
                 (":WAVeform:DATA?", b"#9000\n")]
    with expected_protocol(Digitizer, exchanges) as scope:
        with pytest.raises(MalformedReply, match="DATA"):
            scope.fetch([1])


def test_unsupported_format_refused():
    with pytest.raises(LimitError, match="ASCII"):
        with expected_protocol(Digitizer, [], fmt="ASCII"):
            pass


def test_refused_channel_setup_drops_the_cached_preamble():
    exchanges = [(":WAVeform:SOURce CHANnel1;PREamble?", PRE.to_text()),
                 (":WAVeform:DATA?", word_block([32768] * 4)),
                 (":CHANnel1:RANGe 40", None), (":CHANnel1:OFFSet 0", None),
                 (":CHANnel1:COUPling AC", None),
                 ("SYST:ERR?", '-221,"Settings conflict"'), OK,
                 (":WAVeform:SOURce CHANnel1;PREamble?", PRE.to_text()),
                 (":WAVeform:DATA?", word_block([32768] * 4))]
    with expected_protocol(Digitizer, exchanges) as scope:
        scope.fetch([1])
        with pytest.raises(InstrumentReportedError):
            scope.setup_channel(1, 40.0)
        scope.fetch([1])                       # asks for the preamble again


def test_any_timebase_write_voids_the_cached_preamble():
    exchanges = [(":WAVeform:SOURce CHANnel1;PREamble?", PRE.to_text()),
                 (":WAVeform:DATA?", word_block([32768] * 4)),
                 (":TIMebase:RANGe 0.02", None), OK,
                 (":WAVeform:SOURce CHANnel1;PREamble?", PRE.to_text()),
                 (":WAVeform:DATA?", word_block([32768] * 4))]
    with expected_protocol(Digitizer, exchanges) as scope:
        scope.fetch([1])
        scope.timebase_range = 0.02
        scope.fetch([1])


def test_segmented_record_is_one_transfer_per_channel_split_into_segments():
    two = Preamble(**{**PRE.__dict__, "points": 2})
    exchanges = [(":ACQuire:MODE SEGMented;:ACQuire:SEGMented:COUNt 2;:WAVeform:SEGMented:ALL ON",
                  None), OK, (":TIMebase:POSition 0.004", None),
                 (":WAVeform:SOURce CHANnel1;PREamble?", two.to_text()),
                 (":WAVeform:DATA?", word_block([32768, 32778, 32758, 0xFF00])),
                 (":ACQuire:MODE RTIMe", None), OK]
    with expected_protocol(Digitizer, exchanges) as scope:
        scope.set_segments(2)
        scope.set_trigger_delay(0.004)
        cap = scope.fetch([1])
        np.testing.assert_allclose(cap.volts[1], [[0.0, 1e-3], [-1e-3, cap.volts[1][1][1]]])
        first, second = cap.segment(0), cap.segment(1)
        np.testing.assert_allclose(first.volts[1], [0.0, 1e-3])
        assert first.overload[1] is False and second.overload[1] is True
        assert scope.trigger_delay_s == 0.004
        scope.set_segments(None)
        assert scope.segments == 1
        with pytest.raises(LimitError, match="segment count"):
            scope.set_segments(1001)
