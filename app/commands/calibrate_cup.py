"""``effmass calibrate-cup``: sweep the empty cup, store M_c (constant or a table over f).

The sweep itself is stored beside the record (``<out>.h5``) so the calibration can be
checked later; with M = 0 in the cup, F/a is M_c.
"""

from __future__ import annotations

import sys

from effmass.app.commands.arguments import sweep_from_args
from effmass.app.commands.common import calibrate_cup, writable_new_file
from effmass.app.commands.wiring import open_rig, simulated_operator


def run(args) -> int:
    out = writable_new_file(args.out)
    sweep_path = writable_new_file(out.with_suffix(".h5"))
    plan, settings = sweep_from_args(args)
    print(f"empty-cup sweep: {plan.n_points} points; make sure the cup is empty and capped",
          file=sys.stderr)
    with open_rig(args.rig, watchdog=True) as rig:
        with simulated_operator(rig) as hands:
            if hands is not None:
                hands.load_empty_cup()
            calibration = calibrate_cup(rig, sweep_path, plan, settings,
                                        form="table" if args.table else "constant")
            if hands is not None:
                hands.load_preset_sample()
    calibration.record.save(out)
    print(f"M_c = {calibration.mass_kg * 1e3:.3f} +- {calibration.std_kg * 1e3:.3f} g "
          f"({'table over frequency' if args.table else 'constant'}); record {out}, "
          f"sweep {sweep_path}")
    return 0
