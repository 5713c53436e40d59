"""The 33500B's arbitrary-waveform commands in the emulator, byte for byte, with the arb
memory and sample-rate limits, and the waveform played through the plant's lines."""

from __future__ import annotations

import numpy as np
import pytest

from tests.simulators.test_instrument_commands import rig  # noqa: F401  (fixture)


def _ramp(n):
    return ",".join(f"{v:.6f}" for v in np.linspace(-1, 1, n, endpoint=False))


def test_load_select_and_play_an_arb(rig):  # noqa: F811
    gen, source = rig["generator"], rig["source"]
    gen.write("SOURce1:DATA:ARBitrary RAMP1," + _ramp(1000))
    gen.write("FUNC:ARB ramp1;:FUNC:ARB:SRAT 1e5;:VOLT 2;:OUTP ON;:FUNCtion ARB")
    assert gen.ask("FUNCtion?;FUNC:ARB?;FUNC:ARB:SRAT?;FUNC:ARB:POIN?") == \
        b'ARB;"RAMP1";+1.00000000000000E+05;+1000'
    assert gen.ask("DATA:VOLatile:CATalog?;:DATA:VOL:FREE?") == b'"RAMP1";+999000'
    assert gen.ask("SYSTem:ERRor?") == b'+0,"No error"'
    f0, vpp, _, on, _ = source.drive_changes[-1]
    assert f0 == pytest.approx(100.0) and vpp == pytest.approx(4.0) and on   # EMF into 50 ohm
    k = np.array([h[0] for h in source.harmonics])
    c = np.array([h[1] for h in source.harmonics])
    # A ramp from -1 to +1: c_k = conj(2/N DFT) of the samples: |c_k| ~ 2/(pi k).
    assert k[0] == 1 and abs(c[0]) == pytest.approx(2 / np.pi, rel=1e-2)
    gen.write("APPLy:SINusoid 1000,1,0")
    assert gen.ask("FUNCtion?;FREQ?") == b"SIN;+1.00000000000000E+03"


def test_the_dac_form_and_its_full_scale(rig):  # noqa: F811
    gen = rig["generator"]
    codes = ",".join(str(v) for v in (0, 32767, 0, -32767) * 4)
    gen.write("DATA:ARBitrary:DAC SQ," + codes)
    assert gen.ask("SYST:ERR?") == b'+0,"No error"'
    gen.write("DATA:ARB:DAC BAD,0,0,0,0,0,0,0,40000")
    assert gen.ask("SYST:ERR?") == \
        b'-222,"Data out of range; arbitrary waveform points must lie in -32767..32767"'


def test_what_the_arb_memory_and_rate_refuse(rig):  # noqa: F811
    gen = rig["generator"]
    gen.write("DATA:ARB SHORT,0,1,0,-1,0,1,0")
    assert gen.ask("SYST:ERR?") == \
        b'-222,"Data out of range; an arbitrary waveform needs at least 8 points, got 7"'
    gen.write("DATA:ARB 1BAD," + _ramp(8))
    assert gen.ask("SYST:ERR?").startswith(b"-224,")
    gen.write("FUNC:ARB NONE")
    assert gen.ask("SYST:ERR?") == \
        b'-224,"Illegal parameter value; no arbitrary waveform NONE in volatile memory"'
    gen.write("FUNC ARB")
    assert gen.ask("SYST:ERR?").startswith(b'-221,"Settings conflict; FUNCtion ARB: no arbitrary')
    gen.write("FUNC:ARB:SRAT 1e9")
    assert gen.ask("FUNC:ARB:SRAT?;:SYST:ERR?") == (
        b'+2.50000000000000E+08;-222,"Data out of range; arb sample rate (Sa/s) clipped to '
        b'upper limit 2.5e+08"')


def test_an_arb_beyond_the_memory_is_too_much_data(start_simulated_rig):
    """On the launched rig, whose generator takes a whole arb memory as one ASCII line."""
    from tests.simulators.test_instrument_commands import Client

    sim = start_simulated_rig(preset="tungsten", fast=True)
    gen = Client(int(sim.resources["generator"].split("::")[2]))
    gen.write("DATA:ARB:DAC BIG," + ",".join(["1"] * 600_000))
    gen.write("DATA:ARB:DAC BIG2," + ",".join(["1"] * 500_000))
    assert gen.ask("SYST:ERR?") == (
        b'-223,"Too much data; 500000 points do not fit in the arb memory (400000 of 1000000 '
        b'free); DATA:VOLatile:CLEar first"')
    gen.write("DATA:VOLatile:CLEar")
    assert gen.ask("DATA:VOL:FREE?;CAT?") == b'+1000000;""'
    gen.close()


def _launched_generator(start_simulated_rig):
    from tests.simulators.test_instrument_commands import Client

    sim = start_simulated_rig(preset="tungsten", fast=True)
    return sim, Client(int(sim.resources["generator"].split("::")[2]))


def test_an_arb_as_a_binary_block_whose_bytes_hold_terminators_and_separators(
        start_simulated_rig):
    """``DATA:ARB:DAC <name>,#<N><length><bytes>``: big-endian 16-bit codes (FORM:BORD NORM)
    whose bytes include the terminator, ``;``, ``,``, ``"`` and a ``#1`` that looks like a
    block header, sent in pieces cut inside the block: the line ends after the block."""
    sim, gen = _launched_generator(start_simulated_rig)
    codes = np.array([0x0A3B, 0x2C22, 0x230A, -32767, 32767, 0, 0x0A0A, -2, 0x2331])
    payload = codes.astype(">i2").tobytes()
    message = (b"FORM:BORD NORM;:DATA:ARB:DAC BIN1,#218" + payload + b";:FUNC:ARB BIN1\n")
    for piece in (message[:20], message[20:41], message[41:]):
        gen.sock.sendall(piece)
    assert gen.ask("FUNC:ARB?;:FUNC:ARB:POIN?;:SYST:ERR?") == b'"BIN1";+9;+0,"No error"'
    np.testing.assert_array_equal(sim.generator.arbs["BIN1"], codes / 32767)
    gen.close()


def test_a_float_block_in_swapped_byte_order_and_a_block_of_half_points(start_simulated_rig):
    sim, gen = _launched_generator(start_simulated_rig)
    values = np.linspace(-1, 1, 16).astype("<f4")
    gen.sock.sendall(b"FORM:BORD SWAP;:DATA:ARB FL1,#264" + values.tobytes() + b"\n")
    assert gen.ask("FORM:BORD?;:SYST:ERR?") == b'SWAP;+0,"No error"'
    np.testing.assert_array_equal(sim.generator.arbs["FL1"], values.astype(float))
    gen.sock.sendall(b"DATA:ARB:DAC ODD,#217" + bytes(17) + b"\n")
    assert gen.ask("SYST:ERR?") == \
        b'-104,"Data type error; a block of 17 bytes is not whole 16-bit points"'
    gen.write("*RST")
    assert gen.ask("FORM:BORD?") == b"NORM"
    gen.close()
