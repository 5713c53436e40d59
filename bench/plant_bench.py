"""The simulated plant measured against its own truth, and the cost of one record.

    python -m bench.plant_bench          # writes docs/bench/plant.md

1. Settling: the relative error of M = F/a - M_c after a 10 Hz step onto the tungsten main
   resonance (5760 -> 5770 Hz), with a phase jump or phase-continuous, after a short and a
   long settle (8192-sample record at 1 MSa/s, default sensor noise). The same measurement
   `tests/simulators/test_plant.py` bounds.
2. Steady-state F/a against ``plant.true_mass`` at three frequencies and noise floors, with the
   5-sigma bound of the least-squares phasors the test checks it against.
3. Synthesis cost: CPU time of ``Plant.acquire`` for a 65536-sample record of the glass preset
   2 ms after a frequency step (the transients of every sample pole are live), least and
   largest of 5 (``time.process_time``: the machine is shared).
"""

from __future__ import annotations

import time
from pathlib import Path

from effmass.simulators.plant.sample import SampleModel
from tests.simulators.plant_cases import DT, N, force_over_acceleration_error, make_plant, settle_error

OUT = Path(__file__).resolve().parent.parent / "docs" / "bench" / "plant.md"
SETTLES = ((0.2e-3, False), (0.2e-3, True), (50e-3, False))
FREQUENCIES_HZ = (300.0, 5770.0, 12000.0)
NOISE_SCALES = (0.0, 1.0, 10.0)


def acquire_times_s(repeats: int = 5) -> tuple[list[float], int]:
    """CPU times of ``repeats`` records 2 ms after a step, and the number of sample poles."""
    glass = SampleModel.preset("glass")
    plant, clock = make_plant(glass)
    plant.set_generator(5000.0, 1.0, 0.0, True)
    clock.advance(0.05)
    plant.acquire(clock.now(), N, DT)               # compiles and warms the synthesis kernels
    times = []
    for k in range(repeats):
        plant.set_generator(5000.0 + 10 * (k + 1), 1.0, 0.0, True)
        clock.advance(2e-3)
        start = time.process_time()
        plant.acquire(clock.now(), N, DT)
        times.append(time.process_time() - start)
    return times, glass.frequency_ratio.size


def main() -> None:
    lines = ["# Simulated plant against its truth", "",
             "Written by `python -m bench.plant_bench` (bench/plant_bench.py); the measurements are "
             "those of `tests/simulators/plant_cases.py`.", "",
             "## 1. Settling after a 10 Hz step onto the main resonance (tungsten, 5760 -> 5770 Hz)", "",
             "| step | settle | relative error of M |", "|---|---|---|"]
    for settle_s, continuous in SETTLES:
        step = "phase-continuous" if continuous else "phase jump"
        lines.append(f"| {step} | {settle_s * 1e3:g} ms | {settle_error(settle_s, continuous):.1e} |")
    lines += ["", "## 2. Steady-state F/a against the truth (tungsten, 65536 samples at 1 MSa/s)", "",
              "| f (Hz) | noise (x default) | abs(M - M_true) (kg) | 5-sigma bound (kg) | abs(M_true) (kg) |",
              "|---|---|---|---|---|"]
    for f_hz in FREQUENCIES_HZ:
        for noise in NOISE_SCALES:
            err, bound, truth = force_over_acceleration_error(noise, f_hz)
            lines.append(f"| {f_hz:.0f} | {noise:g} | {err:.2e} | {bound:.1e} | {truth:.3f} |")
    times, n_poles = acquire_times_s()
    lines += ["", "## 3. Cost of one record", "",
              f"`Plant.acquire`, 65536 samples, glass preset ({n_poles} sample poles), 2 ms after a step: "
              f"CPU time least {1e3 * min(times):.1f} ms, largest {1e3 * max(times):.1f} ms of {len(times)}.", ""]
    OUT.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
