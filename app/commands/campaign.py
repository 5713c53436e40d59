"""``effmass campaign new|turn|status|resume``: a stress series, one sweep per cap turn."""

from __future__ import annotations

from effmass.app.campaign import Campaign
from effmass.app.commands.arguments import sweep_from_args, turn_options
from effmass.app.commands.common import cup_mass_record, press_record, sweep_executor
from effmass.app.commands.wiring import open_rig, simulated_operator
from effmass.app.progress import ProgressBar
from effmass.app.storage.sample import Sample
from effmass.app.storage.truth import write_truth


def _new(args) -> None:
    plan, settings = sweep_from_args(args)
    sample = Sample(material=args.material, static_mass_kg=args.static_mass_kg,
                    shape=args.shape, coating=args.coating,
                    size_m=_size_m(args.size) if args.size else None)
    options = {"pitch_m": args.pitch_m} if args.pitch_m is not None else {}
    campaign = Campaign.create(args.folder, sample,
                               (cup_mass_record(args.cup_mass), press_record(args.press)),
                               plan, settings, **options)
    print(f"campaign {campaign.folder}: {sample.material}, M0 = {sample.static_mass_kg * 1e3:g} g;"
          f" cap map 0 to {campaign.cap.max_turns:.3f} turns; next: "
          f"'effmass campaign turn {args.folder} --rig RIG --turns N'")


def _size_m(text: str) -> float:
    from effmass.app.errors import CalibrationError
    units = {"um": 1e-6, "mm": 1e-3, "m": 1.0}
    number, _, unit = text.strip().partition(" ")
    try:
        return float(number) * units[unit.strip() or "m"]
    except (ValueError, KeyError):
        raise CalibrationError(f"grain size {text!r}: give a number and um, mm or m, "
                               "e.g. '150 um'") from None


def _turn(args) -> None:
    options = turn_options(args)
    campaign = Campaign.open(args.folder)
    load = campaign.load_for_turns(args.turns)
    print(f"cap at {args.turns:g} turns -> {load.stress_pa / 1e3:.1f} kPa on the "
          f"{load.branch.value} branch")
    with open_rig(args.rig, watchdog=True) as rig, simulated_operator(rig) as hands:
        if hands is not None:
            hands.cap_turns = args.turns
        entry = campaign.run_turn(rig, args.turns, progress=ProgressBar(),
                                  execute=sweep_executor(args), **options)
        if hands is not None:         # a simulated rig: its sample's exact poles beside the run
            write_truth(campaign.folder / entry.file, hands.sample_poles())
    print(f"run {entry.index}: {entry.file} {entry.status} ({entry.completed_points} points)")


def _status(args) -> None:
    campaign = Campaign.open(args.folder)
    s = campaign.sample
    print(f"campaign {campaign.folder}: {s.material}, M0 = {s.static_mass_kg * 1e3:g} g, "
          f"{campaign.plan.n_points} points per sweep")
    print(f"{'run':>3}  {'turns':>8}  {'stress [kPa]':>12}  {'branch':<6}  {'status':<9}  "
          f"{'points':>6}  file")
    for r in campaign.runs:
        print(f"{r.index:>3}  {r.turns:>8.4f}  {r.stress_pa / 1e3:>12.1f}  {r.branch.value:<6}  "
              f"{r.status:<9}  {r.completed_points:>6}  {r.file}")


def _resume(args) -> None:
    campaign = Campaign.open(args.folder)
    if campaign.incomplete_run() is None:
        print(f"campaign {campaign.folder}: nothing to resume, every run is complete")
        return
    campaign.check_run_file(campaign.incomplete_run())  # before any instrument is opened
    with open_rig(args.rig, watchdog=True) as rig:
        entry = campaign.resume_incomplete(rig, progress=ProgressBar(),
                                           execute=sweep_executor(args))
    print(f"run {entry.index}: {entry.file} {entry.status} ({entry.completed_points} points)")


def resume_command(args) -> str | None:
    """The command that finishes the run an instrument that dropped out left incomplete."""
    if args.action not in ("turn", "resume") or Campaign.open(args.folder).incomplete_run() is None:
        return None
    return f"effmass campaign resume {args.folder} --rig {args.rig}"


def run(args) -> int:
    {"new": _new, "turn": _turn, "status": _status, "resume": _resume}[args.action](args)
    return 0
