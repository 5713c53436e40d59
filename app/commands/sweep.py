"""``effmass sweep``: one stepped-sine sweep into a run file (or finish an interrupted one)."""

from __future__ import annotations

from pathlib import Path

from effmass.app.commands.arguments import (
    mode_options_from_args,
    plan_option_names,
    refuse_given,
    sweep_from_args,
)
from effmass.app.commands.common import cup_mass_record, plan_and_settings_of, sweep_executor, writable_new_file
from effmass.app.commands.wiring import open_rig
from effmass.app.errors import UsageError
from effmass.app.progress import ProgressBar
from effmass.app.recording import sweep_to_file
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample


def _changed_cup(stored, cup, allowed: bool) -> tuple:
    """``(cup.record,)`` if it is not the cup-mass record the run file's last points used
    (and the operator allowed the change), ``()`` if it is the same one."""
    before = stored.calibration_in_force("cup_mass")
    if before is None or before.id == cup.record.id:
        return ()
    if not allowed:
        raise UsageError(f"{stored.path} was measured with cup mass {before.id[:8]} "
                         f"(M_c = {before.number('mass_kg') * 1e3:.4g} g), --cup-mass gives "
                         f"{cup.record.id[:8]} (M_c = {cup.mass_kg * 1e3:.4g} g): the two parts would "
                         "mix calibrations; give the run's own record, or --allow-calibration-change "
                         "to record both with the point where they change")
    return (cup.record,)


def _other_mode(args, cup, options) -> int:
    """``--mode adaptive|multisine|combined``."""
    # Imported here: a standard sweep starts without these modes' design and analysis.
    from effmass.app.commands import adaptive

    if args.mode == "combined":
        # A resume is the same call: the parts measured already are taken from its stages.
        return adaptive.run_combined(args, cup, *sweep_from_args(args), options)
    if args.mode == "multisine":
        if args.resume:
            raise UsageError("--resume: a multisine is one record; measure it again instead")
        return adaptive.run_multisine(args, cup, *sweep_from_args(args), options)
    if args.resume:
        refuse_given(args, plan_option_names() + ("stress_pa", "static_mass_kg", "material"),
                     "--resume continues with what the adaptive sweep stored beside its "
                     "stages")
        return adaptive.run(args, cup, None, None, None)
    return adaptive.run(args, cup, *sweep_from_args(args), options)


def resume_command(args) -> str | None:
    """The command that goes on with the points kept after an instrument dropped out
    mid-sweep (None for a multisine, measured again whole, and before anything was stored)."""
    from effmass.app.adaptive_sweep import stage_folder

    kept = {"standard": Path(args.out), "adaptive": stage_folder(args.out)}.get(args.mode)
    if kept is None or not kept.exists():
        return None
    mode = "" if args.mode == "standard" else f" --mode {args.mode}"
    return (f"effmass sweep --resume --rig {args.rig} --cup-mass {args.cup_mass} "
            f"--out {args.out}{mode}")


def run(args) -> int:
    if args.resume and args.mode == "adaptive":
        refuse_given(args, ("target_uncertainty", "time_budget_s"),
                     "--resume continues with the target and budget stored beside the stages")
        options = None
    else:
        # A resumed combined run is the same call: its multisine part takes them again.
        options = mode_options_from_args(args)
    cup = cup_mass_record(args.cup_mass)
    if args.mode != "standard":
        return _other_mode(args, cup, options)
    if args.resume:
        refuse_given(args, plan_option_names() + ("stress_pa", "static_mass_kg", "material"),
                     "--resume continues with the plan, settings and sample stored in the run file")
        stored = read_run(args.out)
        plan, settings = plan_and_settings_of(stored)
        changed = _changed_cup(stored, cup, args.allow_calibration_change)
        sample_mass = stored.sample.get("static_mass_kg")
    else:
        if args.allow_calibration_change:
            raise UsageError("--allow-calibration-change: only a resumed run can change its "
                             "calibration; give it with --resume")
        plan, settings = sweep_from_args(args)
        out = writable_new_file(args.out)
        sample_mass = args.static_mass_kg
    # The instruments answer first, so a wrong address leaves no empty run file behind.
    with open_rig(args.rig, watchdog=True) as rig:
        if args.resume:
            writer = RunFileWriter.resume(args.out, plan.frequencies(), new_calibrations=changed)
        else:
            writer = RunFileWriter(out, Sample(material=args.material,
                                               static_mass_kg=args.static_mass_kg),
                                   LoadState(stress_pa=args.stress_pa), calibrations=(cup.record,))
        summary = sweep_to_file(rig, writer, plan, settings, cup_mass=cup.mass_at,
                                start_index=writer.resume_index if args.resume else 0,
                                calibrations=(cup.record,), progress=ProgressBar(),
                                execute=sweep_executor(args), sample_mass_kg=sample_mass)
    print(f"{args.out}: {summary.status}, {summary.n_points} points measured ({summary.reason})")
    return 0 if summary.status == "completed" else 1
