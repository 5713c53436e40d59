"""Round-trip times of the emulators through the real pyvisa-py client (prints a table).

    python -m bench.emulator_bench

Medians over repeated calls against a fast-mode SimulatedRig on localhost: one SCPI query,
a setting followed by ``SYST:ERR?``, ``:DIGitize`` of three channels (including the plant's
``acquire``) and ``:WAVeform:DATA?`` transfers of 4096 and 65536 points. Not part of the
test suite.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import pyvisa

from effmass.simulators.launcher import SimulatedRig


def median_s(call, repeat: int) -> float:
    """Median wall time of ``call()`` over ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    with SimulatedRig(preset="tungsten", fast=True) as rig:
        rm = pyvisa.ResourceManager("@py")
        options = {"read_termination": "\n", "write_termination": "\n", "timeout": 10000}
        gen = rm.open_resource(rig.resources["generator"], **options)
        scope = rm.open_resource(rig.resources["digitizer"], **options)
        rows = [("*IDN? query", median_s(lambda: gen.query("*IDN?"), 300)),
                ("FREQ <f>;:SYST:ERR? query",
                 median_s(lambda: gen.query("FREQ 1234;:SYST:ERR?"), 300))]
        gen.write("OUTP:LOAD INF;FREQ 1000;VOLT 0.5;OUTP ON")
        for points in (4096, 65536):
            scope.write(f":TIMebase:RANGe 0.02;:WAVeform:POINts {points};:CHANnel1:RANGe 2;"
                        ":WAVeform:SOURce CHANnel1")
            rows.append((f":DIGitize 3 channels + *OPC?, {points} points",
                         median_s(lambda: scope.query(":DIGitize CHANnel1,CHANnel2,CHANnel3;"
                                                      "*OPC?"), 10)))
            for fmt, datatype in (("WORD", "H"), ("BYTE", "B")):
                scope.write(f":WAVeform:FORMat {fmt}")
                rows.append((f":WAVeform:DATA? {fmt}, {points} points", median_s(
                    lambda datatype=datatype: scope.query_binary_values(":WAVeform:DATA?", datatype=datatype,
                                                      is_big_endian=True, container=np.array),
                    20)))
        gen.close()
        scope.close()
        rm.close()
    width = max(len(name) for name, _ in rows)
    for name, seconds in rows:
        print(f"{name:{width}s}  {1e3 * seconds:8.3f} ms")


if __name__ == "__main__":
    main()
