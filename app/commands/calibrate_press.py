"""``effmass calibrate-press``: stress-displacement of plug + sample, from the press or a CSV."""

from __future__ import annotations

from effmass.app.calibration.press import calibrate_press
from effmass.app.calibration.press_data import PressProcedure, press_curve_from_csv, record_press_cycle
from effmass.app.commands.arguments import refuse_given
from effmass.app.commands.common import writable_new_file
from effmass.app.commands.wiring import open_rig
from effmass.common.stress_path import LoadBranch


def _procedure(args) -> PressProcedure:
    given = {"force_limit_n": args.max_force_n, "speed_mm_per_min": args.speed_mm_min}
    return PressProcedure(**{k: v for k, v in given.items() if v is not None})


def run(args) -> int:
    if args.csv:
        refuse_given(args, ("max_force_n", "speed_mm_min"),
                     "they drive the press stand; a --csv export is already measured")
    out = writable_new_file(args.out)
    if args.csv:
        curve = press_curve_from_csv(args.csv)
    else:
        procedure = _procedure(args)
        with open_rig(args.rig, watchdog=True) as rig:
            curve = record_press_cycle(rig.press, rig.clock, procedure)
    calibration = calibrate_press(curve)
    calibration.record.save(out)
    low, high = calibration.branch_range_m(LoadBranch.LOAD)
    print(f"alpha = {calibration.alpha:.4f} +- {calibration.alpha_std:.4f} (mean of load and "
          f"unload); load map {low * 1e3:.3f} to {high * 1e3:.3f} mm from first contact, "
          f"up to {float(calibration.stress_at(high)) / 1e3:.1f} kPa; record {out}")
    return 0
