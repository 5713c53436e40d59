"""How long failures and real-time waits take on the wall clock.

    python -m bench.latency_bench        # writes docs/bench/latency.md

The tests check what happens (a refused port raises ConnectionFailed without waiting for the
instrument timeout, a silent peer raises InstrumentTimeout, a real-time record is over when
digitize returns); this measures how long it takes, as medians of a few repeats:

- opening a VISA socket resource and a pyserial ``socket://`` URL where nothing listens, with a
  60 s instrument timeout (the time is the refusal's, not the timeout's);
- opening a VISA resource on a listener that never answers, with a 0.3 s timeout;
- the overshoot of the real-mode simulated clock: ``SimClock(fast=False).advance(0.02)``;
- a 50 ms record on the real-time simulated rig: wall time of ``digitize``, with the emulators'
  ``ideal`` timing profile (the record alone) and the ``realistic`` one (arm and completion
  times of the instrument, `simulators.timing`).
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from effmass.drivers.digitizer import Digitizer
from effmass.drivers.errors import ConnectionFailed, InstrumentTimeout
from effmass.drivers.press import Press
from effmass.drivers.waveform_generator import WaveformGenerator
from effmass.simulators.clock import SimClock
from effmass.simulators.launcher import SimulatedRig
from tests.drivers.peers import free_port, silent_listener

OUT = Path(__file__).resolve().parent.parent / "docs" / "bench" / "latency.md"
REPEATS = 5
SILENT_TIMEOUT_S = 0.3
ADVANCE_S = 0.02
RECORD_S = 0.05
TIMING_PROFILES = ("ideal", "realistic")


def wall_s(call, expected: type[Exception] | None = None) -> float:
    """Wall time of ``call()``, which must raise ``expected`` when given."""
    start = time.perf_counter()
    try:
        call()
    except Exception as exc:
        if expected is None or not isinstance(exc, expected):
            raise
    else:
        if expected is not None:
            raise RuntimeError(f"{call} did not raise {expected.__name__}")
    return time.perf_counter() - start


def median_s(call, expected=None) -> float:
    return statistics.median(wall_s(call, expected) for _ in range(REPEATS))


def main() -> None:
    refused_visa = median_s(lambda: WaveformGenerator.open(f"TCPIP0::127.0.0.1::{free_port()}::SOCKET",
                                                           timeout_s=60.0), ConnectionFailed)
    refused_serial = median_s(lambda: Press.open(f"socket://127.0.0.1:{free_port()}", timeout_s=60.0),
                              ConnectionFailed)
    with silent_listener() as (port, _):
        silent = median_s(lambda: WaveformGenerator.open(f"TCPIP0::127.0.0.1::{port}::SOCKET",
                                                         timeout_s=SILENT_TIMEOUT_S), InstrumentTimeout)
    clock = SimClock(fast=False)
    advance = median_s(lambda: clock.advance(ADVANCE_S))
    records = {}
    for timing in TIMING_PROFILES:
        with SimulatedRig(fast=False, timing=timing) as rig, Digitizer.open(rig.resources["digitizer"]) as scope:
            scope.set_record(RECORD_S, 1000)
            records[timing] = median_s(lambda scope=scope: scope.digitize([1]))
    rows = [("VISA open, nothing listening (60 s timeout) -> ConnectionFailed", refused_visa),
            ("pyserial socket:// open, nothing listening (60 s timeout) -> ConnectionFailed", refused_serial),
            (f"VISA open, silent listener ({SILENT_TIMEOUT_S:g} s timeout) -> InstrumentTimeout", silent),
            (f"SimClock(fast=False).advance({ADVANCE_S:g})", advance),
            *((f"digitize of a {RECORD_S * 1e3:g} ms record, real-time simulated rig, {timing} timing", s)
              for timing, s in records.items())]
    lines = ["# Wall-clock latency of failures and real-time waits", "",
             f"Written by `python -m bench.latency_bench` (bench/latency_bench.py): medians of {REPEATS} "
             "repeats on localhost, shared machine.", "",
             "| operation | median wall time (ms) |", "|---|---|"]
    lines += [f"| {name} | {seconds * 1e3:.1f} |" for name, seconds in rows]
    OUT.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
