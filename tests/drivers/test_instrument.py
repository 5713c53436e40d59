"""The control descriptor, the context manager and the recorded-exchange harness itself."""

import logging

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.drivers.errors import InstrumentReportedError, InstrumentTimeout, LimitError, MalformedReply
from effmass.drivers.instrument import ScpiInstrument, control, in_range
from tests.drivers.protocol import SILENT, expected_protocol


class Thing(ScpiInstrument):
    NAME = "test instrument"

    level = control("LEV?", "LEV {:g}", "Level, V.", validator=in_range(0, 5, "V", "level"))
    mode = control("MODE?", "MODE {}", "Mode.", map_values={"fast": "FAST", "slow": "SLOW"})
    serial = control("SER?", None, "Serial number.", parse=str)
    trigger = control(None, "TRIG {:d}", "Write-only trigger count.", parse=int,
                      check_errors=False)

    def safe(self):
        self.write("SAFE")
        self.check_errors("SAFE")


OK = ("SYST:ERR?", '+0,"No error"')


def test_set_get_map_and_cache():
    exchanges = [("LEV 2.5", None), OK, ("MODE?", "SLOW"), ("MODE FAST", None), OK,
                 ("SER?", "AB12"), ("TRIG 3", None)]
    with expected_protocol(Thing, exchanges) as thing:
        thing.level = 2.5
        assert Thing.level.last(thing) == 2.5       # no round trip
        assert thing.mode == "slow"
        thing.mode = "fast"
        assert thing.serial == "AB12"
        thing.trigger = 3
        assert Thing.level.__doc__ == "Level, V."


def test_refusals_and_access_errors_send_nothing():
    with expected_protocol(Thing, []) as thing:
        with pytest.raises(LimitError, match="level 7 V is outside the range of the test "
                                             "instrument \\(0 to 5 V\\)"):
            thing.level = 7
        with pytest.raises(LimitError, match="must be a number"):
            thing.level = "high"
        with pytest.raises(LimitError, match="mode of the test instrument cannot be 'medium'"):
            thing.mode = "medium"
        with pytest.raises(AttributeError, match="read-only"):
            thing.serial = "X"
        with pytest.raises(AttributeError, match="write-only"):
            _ = thing.trigger


def test_unparsable_reply_is_malformed():
    with expected_protocol(Thing, [("LEV?", "high"), ("MODE?", "MEDIUM")]) as thing:
        with pytest.raises(MalformedReply, match="'LEV\\?' with 'high'"):
            _ = thing.level
        with pytest.raises(MalformedReply, match="none of"):
            _ = thing.mode


def test_exit_after_an_error_logs_a_failing_safe_and_keeps_the_original(caplog):
    with caplog.at_level(logging.ERROR, logger="effmass.drivers.instrument"):
        with pytest.raises(RuntimeError, match="original"):
            with expected_protocol(Thing, [("SAFE", None), ("SYST:ERR?", SILENT)]) as thing:
                with thing:
                    raise RuntimeError("original")
    assert "safe() failed" in caplog.text
    assert thing.fake.closed


def test_clean_exit_with_failing_safe_raises():
    with pytest.raises(InstrumentTimeout):
        with expected_protocol(Thing, [("SAFE", None), ("SYST:ERR?", SILENT)]) as thing:
            with thing:
                pass


def test_harness_rejects_unexpected_wrong_kind_and_leftover_exchanges():
    with pytest.raises(AssertionError, match="expected command 'LEV 1', got 'LEV 2'"):
        with expected_protocol(Thing, [("LEV 1", None)]) as thing:
            thing.level = 2
    with pytest.raises(AssertionError, match="sent as a write but is recorded with reply"):
        with expected_protocol(Thing, [("TRIG 1", "1")]) as thing:
            thing.trigger = 1
    with pytest.raises(AssertionError, match="sent as a query but is recorded as a write"):
        with expected_protocol(Thing, [("SER?", None)]) as thing:
            _ = thing.serial
    with pytest.raises(AssertionError, match="exchanges never sent"):
        with expected_protocol(Thing, [("TRIG 1", None), ("TRIG 2", None)]) as thing:
            thing.trigger = 1
    with pytest.raises(AssertionError, match="the protocol is finished"):
        with expected_protocol(Thing, []) as thing:
            thing.trigger = 1


def test_a_value_the_instrument_refuses_is_not_remembered():
    exchanges = [("LEV 4", None), ("SYST:ERR?", '-222,"Data out of range"'), OK,
                 ("LEV?", "+3.0")]
    with expected_protocol(Thing, exchanges) as thing:
        with pytest.raises(InstrumentReportedError, match="Data out of range"):
            thing.level = 4
        assert Thing.level.last(thing) == 3.0       # asked again, not the refused 4


@settings(max_examples=60, deadline=None)
@given(st.integers(-999, 999).filter(lambda c: c != 0),
       st.text(alphabet=st.characters(blacklist_characters='"\r\n', codec="ascii"),
               min_size=1, max_size=40).map(str.strip).filter(bool))
def test_error_queue_entries_parse_back(code, text):
    exchanges = [("SYST:ERR?", f'{code:+d},"{text}"'), OK]
    with expected_protocol(Thing, exchanges) as thing:
        with pytest.raises(InstrumentReportedError) as err:
            thing.check_errors("X")
    assert err.value.code == code
    assert err.value.instrument_message == f"{code},{text}"
