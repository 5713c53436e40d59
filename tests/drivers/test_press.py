"""Mark-10 ESM303 press against recorded serial exchanges; unit parsing."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.drivers.errors import (
    IdentityMismatch,
    InstrumentReportedError,
    InstrumentTimeout,
    LimitError,
    MalformedReply,
)
from effmass.drivers.press import Press, parse_quantity
from effmass.drivers.units import FORCE_TO_N, LENGTH_TO_M
from tests.drivers.protocol import SILENT, expected_protocol

IDENTIFY = [("p", "SC"), ("/?\\", "-18.78 lbF")]


def test_identify_checks_status_and_gauge():
    with expected_protocol(Press, IDENTIFY, connect=True) as press:
        assert press.identity == ("Mark-10 ESM303 stand + force gauge (status SC: stopped, "
                                  "PC control; gauge in lbF)")


@pytest.mark.parametrize("exchanges, error", [
    ([("p", "Agilent Technologies,33522B")], IdentityMismatch),
    ([("p", "SC"), ("/?\\", "*10")], IdentityMismatch),
    ([("p", "SC"), ("/?\\", "hello")], IdentityMismatch),
    ([("p", "SC"), ("/?\\", "")], IdentityMismatch),
    ([("p", SILENT)], InstrumentTimeout),
])
def test_wrong_or_silent_device_is_rejected(exchanges, error):
    with pytest.raises(error) as err:
        with expected_protocol(Press, exchanges, connect=True):
            pass
    assert err.value.instrument == "press"


@pytest.mark.parametrize("reply, meaning", [("", "''"), ("*10", "'*10'")])
def test_gauge_without_a_reading_is_an_identity_mismatch_naming_the_reply(reply, meaning):
    with pytest.raises(IdentityMismatch) as err:
        with expected_protocol(Press, [("p", "SC"), ("/?\\", reply)], connect=True):
            pass
    assert err.value.answered == reply
    assert f"with {meaning} instead of a force reading" in err.value.message
    assert "force gauge is connected" in err.value.message


def test_read_travel_force_in_si():
    exchanges = [("n", "12.345 mm,-18.78 lbF"), ("x", "0.5 in"), ("/?\\", "2.5 kN")]
    with expected_protocol(Press, exchanges) as press:
        travel, force = press.read_travel_force()
        assert travel == pytest.approx(12.345e-3)
        assert force == pytest.approx(-18.78 * 4.4482216152605)
        assert press.read_travel() == pytest.approx(0.0127)
        assert press.read_force() == 2500.0


def test_move_stop_zero_limits():
    exchanges = [("e10.00", "R"), ("d", "R"), ("s", "R"), ("z", "R"),
                 ("g5.00", "R"), ("h80.00", "R"), ("p", "DC")]
    with expected_protocol(Press, exchanges) as press:
        press.move("down", 10)
        press.stop()
        press.zero()
        press.set_travel_limits(0.005, 0.08)
        assert press.status() == "DC"


def test_refusals_send_nothing():
    with expected_protocol(Press, []) as press:
        with pytest.raises(LimitError, match="speed 2000 mm/min"):
            press.move("up", 2000)
        with pytest.raises(LimitError, match="direction"):
            press.move("sideways", 10)
        with pytest.raises(LimitError, match="must be below"):
            press.set_travel_limits(0.05, 0.01)


def test_instrument_error_code_and_bad_acknowledgement():
    with expected_protocol(Press, [("e10.00", "*10"), ("s", "?"), ("n", "12 mm")]) as press:
        with pytest.raises(InstrumentReportedError, match="invalid command") as err:
            press.move("up", 10)
        assert err.value.code == 10 and err.value.command == "e10.00"
        with pytest.raises(MalformedReply, match="acknowledgement"):
            press.stop()
        with pytest.raises(MalformedReply, match="<travel> <unit>,<force> <unit>"):
            press.read_travel_force()


def test_safe_stops_on_exit():
    with expected_protocol(Press, IDENTIFY + [("s", "R")], connect=True) as press:
        with press:
            pass


def test_unknown_unit_rejected():
    with pytest.raises(ValueError, match="not a force unit"):
        parse_quantity("3.0 mm", "force")
    with pytest.raises(ValueError, match="not '<number> <unit>'"):
        parse_quantity("3.0", "length")


@settings(max_examples=80, deadline=None)
@given(st.floats(min_value=-1e5, max_value=1e5, allow_nan=False),
       st.sampled_from(["N", "kN", "lbF", "kgF", "gF", "ozF", "LBF", "n"]),
       st.sampled_from(["{:.3f}", "{:+.6g}", "{:.4e}"]), st.sampled_from([" ", "  ", ""]))
def test_force_parse_converts_to_newton(value, unit, fmt, space):
    text = fmt.format(value)
    assert parse_quantity(f"{text}{space}{unit}", "force") == pytest.approx(
        float(text) * FORCE_TO_N[unit.lower()], rel=1e-12, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.floats(min_value=-1e3, max_value=1e3, allow_nan=False), st.sampled_from(["mm", "in"]))
def test_length_parse_converts_to_metre(value, unit):
    assert parse_quantity(f"{value:.4f} {unit}", "length") == pytest.approx(
        round(value, 4) * LENGTH_TO_M[unit], rel=1e-9, abs=1e-12)
