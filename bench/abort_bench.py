"""How long from an operator's Abort of a multisine to the generator's output off.

    python -m bench.abort_bench        # writes docs/bench/abort.md

The tests check that an Abort stops a multisine with the output read back off (window, CLI,
campaign); this measures how long it takes on the real-time simulated rig with the emulators'
``realistic`` timing: the multisine of the tests (1-6 kHz, default options) is started on a
thread as the window's worker runs it (``execute`` hands over its run) and aborted at spread
times after its drive came on. Per abort: the wall time until the emulated generator's output
is off (polled every 2 ms), and until the measurement returned with its run file written. An
abort that came after the last record (the run completed) is counted apart.
"""

from __future__ import annotations

import datetime
import statistics
import tempfile
import threading
import time
from pathlib import Path

from effmass.app.commands.wiring import open_rig
from effmass.app.multisine_sweep import MultisineOptions, measure_multisine
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.storage.reader import read_run
from effmass.app.storage.sample import Sample
from effmass.simulators.launcher import SimulatedRig

OUT = Path(__file__).resolve().parent.parent / "docs" / "bench" / "abort.md"
BAND = FrequencyPlan(start_hz=1000.0, stop_hz=6000.0)
DELAYS_S = (0.1, 0.4, 0.8, 1.2, 1.6, 2.0, 2.4, 2.8)
POLL_S = 0.002
HANG_S = 60.0


def one_abort(folder: Path, delay_s: float) -> tuple[float, float, str]:
    """(abort -> output off, abort -> returned, file status) of one multisine aborted
    ``delay_s`` after its drive came on."""
    with SimulatedRig(preset="tungsten", fast=False, seed=0, timing="realistic") as sim, \
            open_rig(sim.write_config(folder / "rig")) as rig:
        box: dict = {}

        def execute(run, start_index, metadata):
            box["run"] = run
            return run.run(start_index, metadata)

        def work():
            try:
                box["result"] = measure_multisine(
                    rig, folder / "ms.h5", BAND, SweepSettings(), MultisineOptions(),
                    sample=Sample("tungsten", sim.plant.sample.static_mass_kg),
                    cup_mass=sim.plant.cup_mass_kg, execute=execute)
            except BaseException as exc:  # reported by the caller
                box["result"] = exc

        worker = threading.Thread(target=work, name="abort-bench")
        worker.start()
        deadline = time.monotonic() + HANG_S
        while not sim.generator.output_on and time.monotonic() < deadline:
            time.sleep(POLL_S)
        time.sleep(delay_s)
        t_abort = time.monotonic()
        box["run"].abort("bench")
        while sim.generator.output_on and time.monotonic() < deadline:
            time.sleep(POLL_S)
        off_s = time.monotonic() - t_abort
        worker.join(HANG_S)
        returned_s = time.monotonic() - t_abort
        if isinstance(box.get("result"), BaseException):
            raise box["result"]
        return off_s, returned_s, read_run(folder / "ms.h5").status


def main() -> None:
    rows, completed = [], 0
    for delay in DELAYS_S:
        with tempfile.TemporaryDirectory() as tmp:
            off_s, returned_s, status = one_abort(Path(tmp), delay)
        if status == "completed":
            completed += 1
            continue
        rows.append((delay, off_s, returned_s))
        print(f"abort {delay:.1f} s after drive on: output off {1e3 * off_s:.0f} ms, "
              f"returned {1e3 * returned_s:.0f} ms")
    off = [r[1] for r in rows]
    back = [r[2] for r in rows]
    lines = [
        "# Abort of a multisine: time to the output off",
        "",
        f"Written by `python -m bench.abort_bench` (bench/abort_bench.py) on "
        f"{datetime.date.today().isoformat()}: the real-time simulated rig, `realistic` "
        f"instrument timing, shared machine; {len(rows)} aborts at "
        f"{DELAYS_S[0]:g}-{DELAYS_S[-1]:g} s after the drive came on "
        f"({completed} came after the last record: the run completed).",
        "",
        "| abort after drive on (s) | abort -> output off (ms) | abort -> measurement returned, "
        "file written (ms) |",
        "|---|---|---|",
        *(f"| {d:.1f} | {1e3 * o:.0f} | {1e3 * b:.0f} |" for d, o, b in rows),
        "",
        f"Median (max) abort -> output off: {1e3 * statistics.median(off):.0f} "
        f"({1e3 * max(off):.0f}) ms; abort -> returned: {1e3 * statistics.median(back):.0f} "
        f"({1e3 * max(back):.0f}) ms. The drive goes off at once through the reply guard "
        "during a record's wait; the measurement returns once the scope's reply to that "
        "record came (the record is not used), then makes the rig safe (ramp, off, read back) "
        "and writes the file `aborted`. Before commit 7e2b1df the Abort reached a multisine "
        "only at its end: the output stayed on for the rest of the measurement (3-4 s for "
        "this one).",
        "",
    ]
    OUT.write_text("\n".join(lines))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
