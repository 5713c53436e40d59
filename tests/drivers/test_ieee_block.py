"""IEEE 488.2 blocks, preamble parsing and scaling (pure functions)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.drivers.errors import MalformedReply
from effmass.drivers.ieee_block import (
    FORMAT_BYTE,
    FORMAT_WORD,
    VALID_CODES,
    Preamble,
    codes_to_volts,
    encode_block,
    parse_block,
    sample_times,
    special_codes,
)

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
positive = st.floats(min_value=1e-12, max_value=1e3, allow_nan=False)
preambles = st.builds(
    Preamble, format=st.sampled_from([0, 1, 4]), type=st.integers(0, 3),
    points=st.integers(1, 10**7), count=st.integers(1, 1000), x_increment=positive,
    x_origin=finite, x_reference=st.integers(0, 1000).map(float), y_increment=positive,
    y_origin=finite, y_reference=st.integers(0, 65535).map(float))


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=3000), st.sampled_from([b"", b"\n", b"\r\n"]))
def test_block_round_trip(payload, terminator):
    assert parse_block(encode_block(payload) + terminator) == payload


@settings(max_examples=40, deadline=None)
@given(st.binary(min_size=1, max_size=200), st.integers(1, 50))
def test_short_payload_is_malformed(payload, missing):
    block = encode_block(payload)
    with pytest.raises(MalformedReply, match="only"):
        parse_block(block[:max(len(block) - missing, len(block) - len(payload))])


@pytest.mark.parametrize("data, match", [
    (b"", "does not start"), (b"3,4,5", "does not start"), (b"#", "no length digit"),
    (b"#0abc", "no length digit"), (b"#x12", "no length digit"),
    (b"#3", "missing or not digits"), (b"#21a", "missing or not digits"),
    (b"#13abcdef", "unexpected bytes"),
])
def test_bad_headers(data, match):
    with pytest.raises(MalformedReply, match=match) as err:
        parse_block(data)
    assert err.value.instrument == "digitizer"


@settings(max_examples=60, deadline=None)
@given(preambles)
def test_preamble_text_round_trip(preamble):
    parsed = Preamble.parse(preamble.to_text())
    for name, value in preamble.__dict__.items():
        assert getattr(parsed, name) == pytest.approx(value, rel=1e-9, abs=1e-300)


def test_preamble_parses_instrument_text():
    text = ("+1,+0,+1000,+1,+1.00000000E-06,-5.00000000E-04,+0,+3.05175781E-05,"
            "+0.00000000E+00,+32768\n")
    pre = Preamble.parse(text)
    assert (pre.format, pre.points, pre.y_reference) == (1, 1000, 32768)
    assert pre.t0 == -5e-4


@pytest.mark.parametrize("text, match", [
    ("1,0,1000,1,1e-6,0,0,1e-3,0", "9 fields"),
    ("1,0,1000,1,1e-6,0,0,1e-3,0,abc", "yreference is 'abc'"),
    ("1,0,10.5,1,1e-6,0,0,1e-3,0,0", "points is '10.5', not an integer"),
    ("1,0,1000,1,nan,0,0,1e-3,0,0", "not finite"),
    ("7,0,1000,1,1e-6,0,0,1e-3,0,0", "format 7"),
    ("1,0,0,1,1e-6,0,0,1e-3,0,0", "must be positive"),
])
def test_bad_preambles(text, match):
    with pytest.raises(MalformedReply, match=match):
        Preamble.parse(text)


@settings(max_examples=60, deadline=None)
@given(preambles, st.lists(st.integers(0, 65535), min_size=1, max_size=50))
def test_scaling_formulas(preamble, codes):
    volts = codes_to_volts(np.array(codes, dtype=np.uint16), preamble)
    expected = [(c - preamble.y_reference) * preamble.y_increment + preamble.y_origin
                for c in codes]
    np.testing.assert_allclose(volts, expected, rtol=1e-12, atol=1e-9)
    times = sample_times(len(codes), preamble)
    np.testing.assert_allclose(
        times, [(i - preamble.x_reference) * preamble.x_increment + preamble.x_origin
                for i in range(len(codes))], rtol=1e-12, atol=1e-9)
    assert times[0] == pytest.approx(preamble.t0)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([FORMAT_BYTE, FORMAT_WORD]), st.data())
def test_valid_codes_are_never_special(fmt, data):
    low, high = VALID_CODES[fmt]
    code = data.draw(st.integers(low, high))
    assert not any(mask.any() for mask in special_codes(np.array([code]), fmt))


def test_special_codes_by_top_byte_in_word():
    hole, low, high = special_codes(np.array([0x0000, 0x00FF, 0x0100, 0x01FF, 0xFF00, 0xFFFF,
                                              0x8000]), FORMAT_WORD)
    assert hole.tolist() == [True, True, False, False, False, False, False]
    assert low.tolist() == [False, False, True, True, False, False, False]
    assert high.tolist() == [False, False, False, False, True, True, False]
    with pytest.raises(MalformedReply):
        special_codes(np.array([1]), 4)
