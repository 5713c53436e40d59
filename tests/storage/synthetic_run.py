"""Synthetic runner events for the storage tests, and a writer process to kill.

As a script: ``python -m tests.storage.synthetic_run PATH N_POINTS DELAY_S [resume]`` writes
a run of ``N_POINTS`` through :class:`RunFileWriter`, printing ``started`` once the file
exists and ``point <i>`` after each point is stored, so a test can kill it at a known point.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.events import PointMeasured, PointQuality, RunStart, RunStop
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.recording import RunRecorder
from effmass.app.records import CalibrationRecord
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample
from effmass.common.stress_path import LoadBranch

SAMPLE = Sample(material="tungsten", static_mass_kg=0.1, size_m=150e-6, shape="irregular",
                coating="PDMS 894 cP")
LOAD = LoadState(stress_pa=44.8e3, branch=LoadBranch.LOAD, cap_turns=1.5)
CUP = CalibrationRecord(kind="cup_mass", values={"mass_kg": 0.05, "std_kg": 1e-4},
                        units={"mass_kg": "kg", "std_kg": "kg"}, source="synthetic")


def plan(n_points: int) -> FrequencyPlan:
    return FrequencyPlan(start_hz=100.0, stop_hz=100.0 + 10.0 * (n_points - 1), step_hz=10.0)


def run_start(n_points: int, resume_index: int = 0) -> RunStart:
    return RunStart(run_id="synthetic-1", plan=plan(n_points), settings=SweepSettings(),
                    metadata={"operator": "test"},
                    instruments={"generator": "Agilent Technologies,33522B,SIM,1.0"},
                    calibrations={"cup_mass": CUP}, resume_index=resume_index)


def mass_at(f_hz: float) -> complex:
    """A one-mode effective mass in kg, so every point's value is known."""
    return 0.1 * 5000.0**2 / (5000.0**2 - f_hz**2 - 1j * f_hz * 600.0)


def point(i: int) -> PointMeasured:
    f = 100.0 + 10.0 * i
    a1, a2 = complex(10.0, 0.1 * i), complex(10.2, -0.1)
    mass = mass_at(f)
    quality = PointQuality(
        snr_db={c: 60.0 + k for k, c in enumerate(SIGNAL_ROLES)},
        thd={c: 1e-3 * (k + 1) for k, c in enumerate(SIGNAL_ROLES)},
        overload={c: (c == "accel2" and i % 3 == 0) for c in SIGNAL_ROLES},
        accel_ratio=abs(a2 / a1), accel_phase_rad=float(np.angle(a2 / a1)), drive_vpp=0.2,
        level_error_db=0.1, retries=i % 2, settle_s=0.01)
    return PointMeasured(index=i, frequency_hz=f, time_s=0.5 * i, force=(mass + 0.05) * (a1 + a2) / 2,
                         accel1=a1, accel2=a2, drive=complex(0.1, 0.0), mass=mass,
                         mass_std=1e-4, quality=quality)


def write_run(writer, n_points: int, start: int = 0, stop_status: str | None = "completed",
              delay_s: float = 0.0, report=None) -> None:
    """Feed ``writer`` a run, each point flushed as at the pace of a live sweep; ``report``
    gets "started", then "point <i>" once the point is stored."""
    report = report or (lambda message: None)
    record = RunRecorder(writer)
    record(run_start(n_points, resume_index=start))
    report("started")
    for i in range(start, n_points):
        record(point(i))
        writer.flush()
        report(f"point {i}")
        time.sleep(delay_s)
    if stop_status is not None:
        record(RunStop(status=stop_status, reason="", n_points=n_points))


def _main(argv) -> None:
    path, n_points, delay_s = argv[0], int(argv[1]), float(argv[2])
    if len(argv) > 3 and argv[3] == "resume":
        writer = RunFileWriter.resume(path, plan(n_points).frequencies())
        start = writer.resume_index
    else:
        writer, start = RunFileWriter(path, SAMPLE, LOAD), 0
    write_run(writer, n_points, start=start, delay_s=delay_s,
              report=lambda message: print(message, flush=True))


if __name__ == "__main__":
    _main(sys.argv[1:])
