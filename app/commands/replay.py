"""``effmass replay``: a recorded M(f) measured again through the simulated rig.

The recording (a run file, or an ``f_hz,M1_kg,M2_kg`` text spectrum) becomes the cup's
contents in the simulator; the replay calibrates the simulated cup, then sweeps the
recording's frequencies through the real drivers with fresh noise into a new run file.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from effmass.analysis.textio import read_spectrum_text
from effmass.app.commands.common import calibrate_cup, plan_and_settings_of, writable_new_file
from effmass.app.commands.wiring import simulated_session
from effmass.app.errors import PlanError
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.progress import ProgressBar
from effmass.app.recording import sweep_to_file
from effmass.app.spectra import spectrum_of
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample


def _plan_of_text(spectrum) -> FrequencyPlan:
    f = np.sort(spectrum.f_hz)
    steps = np.diff(f)
    if f.size < 2 or np.ptp(steps) > 1e-6 * steps.mean():
        raise PlanError(f"{spectrum.source}: the frequencies are not evenly spaced, so they are "
                        "no stepped-sine plan to replay; resample it to a uniform grid")
    return FrequencyPlan(start_hz=float(f[0]), stop_hz=float(f[-1]), step_hz=float(steps.mean()))


def _recording(path):
    if Path(path).suffix.lower() in (".h5", ".hdf5"):
        run = read_run(path)
        return spectrum_of(run), *plan_and_settings_of(run)
    spectrum = read_spectrum_text(path)
    return spectrum, _plan_of_text(spectrum), SweepSettings()


def run(args) -> int:
    out = writable_new_file(args.out)
    spectrum, plan, settings = _recording(args.input)
    metadata = spectrum.metadata
    sample = Sample(material=str(metadata.get("material", "replay")),
                    static_mass_kg=spectrum.static_mass_kg)
    with tempfile.TemporaryDirectory() as scratch, \
            simulated_session(scratch, process=args.rig_process, replay=spectrum,
                              fast=not args.realtime, seed=args.seed) as (sim, hands, rig):
        print("replay: calibrating the simulated cup", file=sys.stderr)
        hands.load_empty_cup()
        cup = calibrate_cup(rig, Path(scratch) / "cup.h5",
                            FrequencyPlan(plan.start_hz, plan.stop_hz, 100.0), settings)
        hands.load_preset_sample()
        writer = RunFileWriter(out, sample, LoadState(stress_pa=spectrum.stress_pa),
                               calibrations=(cup.record,))
        summary = sweep_to_file(rig, writer, plan, settings, cup_mass=cup.mass_at,
                                calibrations=(cup.record,), progress=ProgressBar(),
                                metadata={"replay_of": str(args.input)})
    print(f"{args.input} replayed -> {out}: {summary.status}, {summary.n_points} points")
    return 0
