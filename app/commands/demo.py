"""``effmass demo``: a full simulated campaign, from the calibrations to the analysis.

The simulated rig runs in this process (``--rig-process``: in one of its own); everything
else goes the way it goes on the real rig, through the real drivers over localhost sockets:
the cup-mass sweep of the empty cup, a known-mass check, the press load/unload cycle, then
one sweep per cap turn at 13 stresses from 44.8 kPa to 6.39 MPa (the paper's range), each
stored as a run file of the campaign, and the normal-mode analysis of the campaign. The
simulator's control port plays the operator's hands (emptying the cup, putting in a mass,
turning the cap).

Output folder::

    rig/            rig.toml + sensors.toml of the simulated rig
    calibrations/   cup_empty.h5, cup_mass.json, known_mass.h5, known_mass.json, press.json
    campaign/       campaign.json + run_XX_<stress>Pa.h5 (one per stress)
    analysis.json   the analysis' JSON document (format in the README)
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from effmass.analysis.command import analyze
from effmass.analysis.report import summary_table, to_json
from effmass.app.calibration.cap import CapCalibration
from effmass.app.calibration.press import calibrate_press
from effmass.app.calibration.press_data import PressProcedure, record_press_cycle
from effmass.app.calibration.sensor_check import check_known_mass
from effmass.app.campaign import Campaign
from effmass.app.commands.arguments import sweep_from_args, turn_options
from effmass.app.commands.common import calibrate_cup
from effmass.app.commands.wiring import simulated_session
from effmass.app.errors import CalibrationError, StorageError, UsageError
from effmass.app.plan import FrequencyPlan, check_plan
from effmass.app.progress import ProgressBar
from effmass.app.recording import calibration_sweep
from effmass.app.storage.sample import Sample
from effmass.app.storage.truth import write_truth

PAPER_STRESSES_PA = (44.8e3, 6.39e6)
KNOWN_MASS_KG = 0.100
MAX_STRESSES = 100
# The lowest stress sits 34 um past first contact: read the stand every ~2 um so the map
# resolves it (the default 60 mm/min at 20 readings/s steps 50 um).
PRESS_RESOLUTION = {"speed_mm_per_min": 10.0, "sample_interval_s": 0.01}
# The calibration sweeps need M_c to a few 1e-4, not the campaign's resolution in f.
CALIBRATION_STEP_HZ = 100.0


def demo_stresses(count: int) -> np.ndarray:
    """``count`` stresses spaced evenly in log between the paper's 44.8 kPa and 6.39 MPa."""
    return np.geomspace(*PAPER_STRESSES_PA, count)


def turns_for_stress(cap: CapCalibration, stress_pa: float) -> float:
    """The cap turns whose load-branch stress is ``stress_pa`` (what the operator looks up)."""
    top = cap.max_turns * (1 - 1e-9)
    if not stress_pa <= cap.stress_for_turns(top):
        raise CalibrationError(f"{stress_pa / 1e3:.1f} kPa is beyond the press calibration "
                               f"({cap.stress_for_turns(top) / 1e3:.1f} kPa at most); "
                               "calibrate the press to a higher force")
    return float(brentq(lambda t: cap.stress_for_turns(t) - stress_pa, 1e-9, top, xtol=1e-9))


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _prepare_folder(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        if any((out / name).exists() for name in ("campaign", "calibrations")):
            raise StorageError(f"{out} already holds a demo; give an empty or new --out folder")
        (out / "calibrations").mkdir()
    except OSError as exc:
        raise StorageError(f"cannot write the demo folder {out} ({exc.strerror}); "
                           "choose a writable --out folder") from None


def run(args) -> int:
    if not 1 <= args.stresses <= MAX_STRESSES:
        raise UsageError(f"--stresses {args.stresses}: give 1 to {MAX_STRESSES} stresses "
                         "(the paper's series has 13)")
    plan, settings = sweep_from_args(args)
    options = turn_options(args)
    out = Path(args.out)
    _prepare_folder(out)
    calibration_plan = FrequencyPlan(start_hz=plan.start_hz, stop_hz=plan.stop_hz,
                                     step_hz=CALIBRATION_STEP_HZ)
    cal = out / "calibrations"
    started = time.perf_counter()
    with simulated_session(out / "rig", process=args.rig_process, preset=args.preset,
                           fast=not args.realtime, seed=args.seed) as (sim, hands, rig):
        truth = sim.facts
        # The campaign's plan is dry-checked now, not after the calibrations have run.
        check_plan(plan, settings, replace(rig.limits(), moving_mass_kg=truth.static_mass_kg))
        where = f"process {sim.pid}" if args.rig_process else "this process"
        _say(f"simulated rig ({args.preset}, {where}) up; config {rig.config.path}")

        _say("1/4 cup mass: sweep of the empty cup")
        hands.load_empty_cup()
        cup_mass = calibrate_cup(rig, cal / "cup_empty.h5", calibration_plan, settings)
        cup_mass.record.save(cal / "cup_mass.json")
        _say(f"    M_c = {cup_mass.mass_kg * 1e3:.3f} +- {cup_mass.std_kg * 1e3:.3f} g")

        _say(f"2/4 known-mass check: a {KNOWN_MASS_KG * 1e3:g} g solid mass in the cup")
        hands.load_solid_mass(KNOWN_MASS_KG)
        known = calibration_sweep(rig, cal / "known_mass.h5", "solid mass",
                                  calibration_plan, settings, cup_mass=cup_mass.mass_at,
                                  calibrations=(cup_mass.record,),
                                  static_mass_kg=KNOWN_MASS_KG, progress=ProgressBar())
        check = check_known_mass(known.f_hz, known.mass, KNOWN_MASS_KG)
        check.record.save(cal / "known_mass.json")
        check.require()
        _say(f"    worst error {check.max_relative_error * 100:.3f} % (passed)")

        _say("3/4 press: load/unload cycle of plug + sample in the cup")
        hands.load_preset_sample()
        curve = record_press_cycle(rig.press, rig.clock, PressProcedure(
            force_limit_n=_press_force_limit_n(truth), **PRESS_RESOLUTION))
        press = calibrate_press(curve)
        press.record.save(cal / "press.json")
        _say(f"    alpha = {press.alpha:.4f} +- {press.alpha_std:.4f}")

        sample = Sample(material=truth.material, static_mass_kg=truth.static_mass_kg,
                        size_m=truth.size_m, shape=truth.shape, coating=truth.coating)
        campaign = Campaign.create(out / "campaign", sample,
                                   (cup_mass, press, check.record), plan, settings)
        stresses = demo_stresses(args.stresses)
        _say(f"4/4 campaign: {len(stresses)} stresses, {plan.n_points} points each")
        for k, stress in enumerate(stresses, 1):
            turns = turns_for_stress(campaign.cap, stress)
            hands.cap_turns = turns
            _say(f"    [{k}/{len(stresses)}] cap at {turns:.4f} turns -> "
                 f"{campaign.stress_for_turns(turns) / 1e3:.1f} kPa")
            entry = campaign.run_turn(rig, turns, progress=ProgressBar(), **options)
            write_truth(campaign.folder / entry.file, hands.sample_poles())
    acquisition_s = time.perf_counter() - started

    result = analyze(campaign.spectra(), press_alpha=press.alpha, press_alpha_std=press.alpha_std)
    print(summary_table(result))
    (out / "analysis.json").write_text(json.dumps(to_json(result), indent=2, allow_nan=False) + "\n")
    _say(f"demo done: acquisition {acquisition_s:.1f} s, total "
         f"{time.perf_counter() - started:.1f} s; results in {out}")
    return 0


def _press_force_limit_n(facts) -> float:
    # Load a little past the campaign's top stress so every cap setting lies in the map.
    return 1.1 * PAPER_STRESSES_PA[1] * facts.press_area_m2
