"""WaveformGenerator against recorded exchanges."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.drivers.errors import (
    ConnectionFailed,
    IdentityMismatch,
    InstrumentReportedError,
    InstrumentTimeout,
    LimitError,
    MalformedReply,
)
from effmass.drivers.transport import VisaTransport
from effmass.drivers.waveform_generator import WaveformGenerator, amplitude_range_vpp, load_scale, vpp_in_unit
from tests.drivers.protocol import FAKE_RESOURCE, SILENT, FakeVisaResource, expected_protocol

IDN = "Keysight Technologies,33522B,MY12345678,4.03-1.19-2.00-52-00"
OK = ("SYST:ERR?", '+0,"No error"')
KNOWN_STATE = [("*IDN?", IDN)]


def test_identity_accepted_and_model_bandwidth():
    with expected_protocol(WaveformGenerator, KNOWN_STATE, connect=True) as gen:
        assert gen.identity == IDN
        assert gen.max_frequency_hz == 30e6


def test_agilent_identity_accepted():
    idn = "Agilent Technologies,33511B,MY5,3.05"
    with expected_protocol(WaveformGenerator, [("*IDN?", idn)], connect=True) as gen:
        assert gen.max_frequency_hz == 20e6


def test_identity_mismatch_names_answer_and_expectation():
    other = "KEYSIGHT TECHNOLOGIES,DSOX3024T,MY1,07.50"
    with pytest.raises(IdentityMismatch) as err:
        with expected_protocol(WaveformGenerator, [("*IDN?", other)], connect=True):
            pass
    assert err.value.answered == other
    assert "waveform generator" in str(err.value) and "33500B" in str(err.value)
    assert err.value.instrument == "waveform generator"


def test_query_after_a_timeout_first_discards_late_replies():
    with expected_protocol(WaveformGenerator, [("FREQ?", SILENT), ("FREQ?", "+1.0E+03")]) as gen:
        with pytest.raises(InstrumentTimeout):
            _ = gen.frequency
        assert gen.fake.clears == 0
        assert gen.frequency == 1000.0
        assert gen.fake.clears == 1


def test_silent_instrument_times_out_naming_command():
    with pytest.raises(InstrumentTimeout) as err:
        with expected_protocol(WaveformGenerator, [("*IDN?", SILENT)], connect=True):
            pass
    assert err.value.command == "*IDN?"
    assert "waveform generator" in str(err.value) and "'*IDN?'" in str(err.value)


def test_refused_connection_before_first_reply_is_an_opening_failure():
    with pytest.raises(ConnectionFailed, match="could not open .* for the waveform generator"):
        with expected_protocol(WaveformGenerator, [("*IDN?", ConnectionRefusedError(111, "refused"))],
                               connect=True):
            pass


def test_frequency_set_checks_error_queue_and_reads_back():
    exchanges = [("FREQ 1234.5", None), OK, ("FREQ?", "+1.234500000000000E+03")]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        gen.frequency = 1234.5
        assert gen.frequency == 1234.5


def test_fast_frequency_path_is_one_write():
    with expected_protocol(WaveformGenerator, [("FREQ 100", None)]) as gen:
        gen.set_frequency(100.0)


def test_frequency_beyond_bandwidth_refused_before_sending():
    with expected_protocol(WaveformGenerator, [("*IDN?", IDN)], connect=True) as gen:
        with pytest.raises(LimitError, match="frequency 3.1e"):
            gen.set_frequency(31e6)
        with pytest.raises(LimitError):
            gen.frequency = math.nan


def test_error_queue_read_until_empty_and_raised_with_instrument_text():
    exchanges = [("PHAS 90", None),
                 ("SYST:ERR?", '-222,"Data out of range"'),
                 ("SYST:ERR?", '-221,"Settings conflict"'),
                 OK]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        with pytest.raises(InstrumentReportedError) as err:
            gen.phase_deg = 90
    assert err.value.code == -222
    assert "Data out of range" in err.value.instrument_message
    assert "Settings conflict" in str(err.value)
    assert err.value.command == "PHAS 90"


def test_error_queue_loop_is_bounded():
    exchanges = [("OUTP ON", None)] + [("SYST:ERR?", '-350,"Queue overflow"')] * 32
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        with pytest.raises(InstrumentReportedError, match="still not empty"):
            gen.output = True


def test_garbled_error_queue_reply_is_malformed():
    with expected_protocol(WaveformGenerator, [("*CLS", None), ("SYST:ERR?", "garbage")]) as gen:
        gen.clear_status()
        with pytest.raises(MalformedReply, match="SYST:ERR"):
            gen.check_errors()


def test_amplitude_range_follows_load_and_unit():
    exchanges = [("OUTP:LOAD?", "+9.900000000000000E+37"), ("VOLT:UNIT?", "VPP"),
                 ("VOLT 15", None), OK]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        gen.amplitude = 15.0          # allowed into high impedance (20 Vpp max)
        with pytest.raises(LimitError, match="amplitude 25 VPP"):
            gen.amplitude = 25.0


def test_amplitude_into_50_ohm_is_half():
    exchanges = [("OUTP:LOAD 50", None), OK, ("VOLT:UNIT VRMS", None), OK]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        gen.load = 50
        gen.amplitude_unit = "VRMS"
        with pytest.raises(LimitError):
            gen.amplitude = 3.6       # > 10 Vpp / (2 sqrt 2) = 3.54 Vrms


def test_output_reply_numeric_boolean_and_bad_reply():
    with expected_protocol(WaveformGenerator, [("OUTP?", "1"), ("OUTP?", "maybe")]) as gen:
        assert gen.output is True
        with pytest.raises(MalformedReply, match="OUTP"):
            _ = gen.output


def test_apply_sine_single_command_then_error_check():
    exchanges = [("*IDN?", IDN), ("OUTP:LOAD?", "+5.000000000000000E+01"), ("VOLT:UNIT?", "VPP"),
                 ("APPL:SIN 1000,0.5,0", None), OK]
    with expected_protocol(WaveformGenerator, exchanges, connect=True) as gen:
        gen.apply_sine(1000.0, 0.5, 0.0)
        assert WaveformGenerator.output.last(gen) is True


def test_reset_waits_for_completion():
    with expected_protocol(WaveformGenerator, [("*RST", None), ("*OPC?", "1")]) as gen:
        gen.reset()


def test_context_manager_turns_output_off_on_exception():
    exchanges = [("*IDN?", IDN), ("OUTP OFF", None), OK]
    with pytest.raises(KeyboardInterrupt):
        with expected_protocol(WaveformGenerator, exchanges, connect=True) as gen:
            with gen:
                raise KeyboardInterrupt
    assert gen.fake.closed and not gen.fake.pending


def test_load_scale_is_voltage_divider():
    assert load_scale(50.0) == 1.0
    assert load_scale(math.inf) == 2.0
    assert amplitude_range_vpp(math.inf) == (2e-3, 20.0)


def test_vpp_in_units_reference_values():
    assert vpp_in_unit(2.0, "VPP", 50.0) == 2.0
    assert vpp_in_unit(2 * 2 ** 0.5, "VRMS", 50.0) == pytest.approx(1.0)
    # 1 Vrms into 50 ohm is 20 mW = 13.01 dBm
    assert vpp_in_unit(2 * 2 ** 0.5, "DBM", 50.0) == pytest.approx(13.0103, abs=1e-4)


@settings(max_examples=60, deadline=None)
@given(st.floats(min_value=1e-3, max_value=20.0), st.floats(min_value=1.1, max_value=10.0),
       st.floats(min_value=1.0, max_value=1e4))
def test_dbm_grows_20_db_per_decade_of_voltage(vpp, factor, load):
    gain = vpp_in_unit(vpp * factor, "DBM", load) - vpp_in_unit(vpp, "DBM", load)
    assert gain == pytest.approx(20 * math.log10(factor), abs=1e-9)
    assert vpp_in_unit(vpp * factor, "VRMS", load) == pytest.approx(
        factor * vpp_in_unit(vpp, "VRMS", load))


def test_failed_identity_closes_the_link():
    fake = FakeVisaResource([("*IDN?", "Rigol Technologies,DG1022Z,X,1")])
    link = VisaTransport(fake, instrument="waveform generator", resource_name=FAKE_RESOURCE)
    with pytest.raises(IdentityMismatch, match="Rigol"):
        WaveformGenerator.connect(link)
    assert fake.closed


def test_frequency_list_is_one_message_then_one_error_read():
    exchanges = [("FREQ:MODE LIST;LIST:DWEL 0.0125;LIST:FREQ 1000,1010,1020.5;TRIG:SOUR IMM;"
                  "TRIG:DEL 0.05;INIT", None), OK, ("FREQ:MODE CW", None)]
    with expected_protocol(WaveformGenerator, exchanges) as gen:
        gen.run_list([1000.0, 1010.0, 1020.5], dwell_s=0.0125, delay_s=0.05)
        gen.end_list()


def test_frequency_list_beyond_128_points_is_refused_before_sending():
    with expected_protocol(WaveformGenerator, []) as gen:
        with pytest.raises(LimitError, match="1 to 128 points, got 129"):
            gen.run_list([1000.0 + i for i in range(129)], dwell_s=0.01, delay_s=0.05)


ARB = [0.0, 1.0, -1.0, 0.5, -0.5, 0.25, 1e-5, -3e-5]
# The codes round(v * 32767), big-endian 16-bit: 0, 32767, -32767, 16384 (0.5 rounds up
# to even: 16383.5 -> 16384), -16384, 8192, 0, -1.
ARB_BYTES = bytes.fromhex("0000 7fff 8001 4000 c000 2000 0000 ffff")


def test_an_arbitrary_waveform_goes_as_one_binary_block_of_big_endian_codes():
    head = b"FUNC SIN;:DATA:VOL:CLE;:FORM:BORD NORM;:DATA:ARB:DAC MS1,"
    with expected_protocol(WaveformGenerator, [(head + b"#216" + ARB_BYTES, None), OK]) as gen:
        gen.load_arbitrary("MS1", ARB)


def test_an_arbitrary_waveform_can_go_as_ascii_codes():
    command = "FUNC SIN;:DATA:VOL:CLE;:DATA:ARB:DAC MS1,0,32767,-32767,16384,-16384,8192,0,-1"
    with expected_protocol(WaveformGenerator, [(command, None), OK]) as gen:
        gen.load_arbitrary("MS1", ARB, binary=False)


@pytest.mark.parametrize("name, values, words", [
    ("1BAD", ARB, "arb name"), ("MS1", ARB[:7], "8 to 1000000 points"),
    ("MS1", [*ARB[:7], 1.5], "-1..\\+1"), ("MS1", [*ARB[:7], math.nan], "-1..\\+1"),
    ("MS1", ["a"] * 8, "numbers")])
def test_a_bad_arbitrary_waveform_is_refused_before_anything_is_sent(name, values, words):
    with expected_protocol(WaveformGenerator, []) as gen, pytest.raises(LimitError, match=words):
        gen.load_arbitrary(name, values)
