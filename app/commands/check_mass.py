"""``effmass check-mass``: a weighed solid mass in the cup must read as that mass, flat in f."""

from __future__ import annotations

from dataclasses import replace

from effmass.app.calibration.sensor_check import check_known_mass
from effmass.app.commands.arguments import sweep_from_args
from effmass.app.commands.common import cup_mass_record, writable_new_file
from effmass.app.commands.wiring import open_rig, simulated_operator
from effmass.app.errors import UsageError
from effmass.app.plan import check_plan
from effmass.app.progress import ProgressBar
from effmass.app.recording import calibration_sweep


def run(args) -> int:
    if not 0 < args.mass_kg < float("inf"):
        raise UsageError(f"--mass-kg {args.mass_kg}: give the weighed mass in kg, a positive "
                         "finite number (e.g. 0.1)")
    cup = cup_mass_record(args.cup_mass)
    plan, settings = sweep_from_args(args)
    out = writable_new_file(args.out)
    with open_rig(args.rig, watchdog=True) as rig:
        # The cup carries the known mass: the force it needs is checked before it goes in.
        check_plan(plan, settings, replace(rig.limits(), moving_mass_kg=cup.mass_kg + args.mass_kg))
        with simulated_operator(rig) as hands:
            if hands is not None:
                hands.load_solid_mass(args.mass_kg)
            run_data = calibration_sweep(rig, out, "solid mass", plan,
                                         settings, cup_mass=cup.mass_at,
                                         calibrations=(cup.record,),
                                         static_mass_kg=args.mass_kg,
                                         progress=ProgressBar())
            if hands is not None:
                hands.load_preset_sample()
    check = check_known_mass(run_data.f_hz, run_data.mass, args.mass_kg, source=str(out))
    check.record.save(out.with_suffix(".json"))
    print(f"known mass {args.mass_kg * 1e3:g} g reads {check.mean_kg * 1e3:.3f} g on average; "
          f"worst {check.max_relative_error:.2%} at {check.worst_frequency_hz:g} Hz "
          f"({'passed' if check.passed else 'FAILED'}); sweep {out}")
    check.require()
    return 0
