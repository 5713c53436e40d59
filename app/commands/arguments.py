"""Command-line options shared by several subcommands, and the plan and settings they mean.

``app.cli`` adds them to its parser; the subcommands read them back with
:func:`plan_from_args` and :func:`settings_from_args`.
"""

from __future__ import annotations

import argparse

from effmass.analysis.damping_models import (
    DAMPING_MODELS,
    HIDDEN_MODES,
    damping_fit_options,
    uncertainty_fit_options,
)
from effmass.app.errors import PlanError, UsageError
from effmass.app.plan import MODE_OPTIONS, MODES, FrequencyPlan, SweepSettings, check_workload

#: Defaults of the plan and settings options (to tell which ones an operator gave).
_PLAN_DEFAULTS = {
    "start_hz": FrequencyPlan.start_hz, "stop_hz": FrequencyPlan.stop_hz, "step_hz": None,
    "points_per_decade": None, "down": False,
    "settle_cycles": SweepSettings.settle_cycles, "settle_min_s": SweepSettings.settle_min_s,
    "measure_cycles": SweepSettings.measure_cycles, "measure_min_s": SweepSettings.measure_min_s,
    "adaptive_settle": SweepSettings.adaptive_settle, "monitor_drive": SweepSettings.monitor_drive,
    "accel_ms2": None, "displacement_m": None, "max_drive_vpp": SweepSettings.max_drive_vpp,
    "acquisition": SweepSettings.acquisition,
}
#: Defaults of the other options that some modes ignore.
_DEFAULTS = {**_PLAN_DEFAULTS, "stress_pa": None, "static_mass_kg": None, "material": "unknown",
             "max_force_n": None, "speed_mm_min": None}


#: The largest value an option can mean on this kind of rig (by option dest, in its SI unit):
#: a larger one is a typing slip, refused before anything is opened. The rig's own limits
#: (dry check) and the plan's size checks come on top.
PLAUSIBLE_MAX = {
    "step_hz": 30e6,            # the 33500B's sine bandwidth
    "max_drive_vpp": 20.0,      # the 33500B's largest EMF
    "accel_ms2": 1e6, "displacement_m": 1.0,   # as the shaker limits (drivers.shaker_limits)
    "stress_pa": 1e10,          # 10 GPa: no granular packing in a cup holds more
    "static_mass_kg": 1e3, "mass_kg": 1e3,     # a tonne in a shaker's cup
    "turns": 1e4, "pitch_m": 1.0,              # of the cap's thread
    "max_force_n": 1e6, "speed_mm_min": 1e4,   # a test stand
}


def plan_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("frequency plan (Hz)")
    group.add_argument("--start-hz", type=float, default=FrequencyPlan.start_hz)
    group.add_argument("--stop-hz", type=float, default=FrequencyPlan.stop_hz)
    group.add_argument("--step-hz", type=float, default=None,
                       help=f"linear step (default {FrequencyPlan.step_hz:g} Hz)")
    group.add_argument("--points-per-decade", type=float, default=None,
                       help="log spacing with this many points per decade instead of --step-hz")
    group.add_argument("--down", action="store_true", help="sweep from stop to start")
    group = parser.add_argument_group("per-step settings")
    group.add_argument("--settle-cycles", type=float, default=SweepSettings.settle_cycles)
    group.add_argument("--settle-min-s", type=float, default=SweepSettings.settle_min_s)
    group.add_argument("--measure-cycles", type=float, default=SweepSettings.measure_cycles)
    group.add_argument("--measure-min-s", type=float, default=SweepSettings.measure_min_s)
    group.add_argument("--adaptive-settle", action=argparse.BooleanOptionalAction,
                       default=SweepSettings.adaptive_settle,
                       help="re-measure a step until its record is settled, bounded wait "
                            "(default: %(default)s)")
    group.add_argument("--monitor-drive", action=argparse.BooleanOptionalAction,
                       default=SweepSettings.monitor_drive,
                       help="record the generator output on the drive channel "
                            "(default: %(default)s)")
    group.add_argument("--acquisition", choices=("block", "step"),
                       default=SweepSettings.acquisition,
                       help="block: the generator steps runs of neighbouring points on its own "
                            "clock, one scope segment each; step: one point at a time "
                            "(default: %(default)s)")
    group.add_argument("--raw-records", action="store_true",
                       default=SweepSettings.keep_raw_records,
                       help="also keep each step's raw record (every channel's samples, "
                            "compressed) in the run file, for the scope view of a stored run")
    group.add_argument("--accel-ms2", type=float, default=None,
                       help="hold the cup acceleration amplitude at this level (m/s^2)")
    group.add_argument("--displacement-m", type=float, default=None,
                       help="hold the cup displacement amplitude at this level (m) instead")
    group.add_argument("--max-drive-vpp", type=float, default=SweepSettings.max_drive_vpp,
                       help="hard maximum generator amplitude (V peak-to-peak)")


def _uses(dest: str) -> str:
    """What ``dest`` bounds in each mode that takes it (``MODE_OPTIONS``), for its help."""
    return "; ".join(f"{mode}: {options[dest]}" for mode, options in MODE_OPTIONS.items()
                     if dest in options)


def mode_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("sweep mode")
    group.add_argument("--mode", choices=MODES, default="standard",
                       help="; ".join(f"{name}: {what}" for name, what in MODES.items())
                       + " (default: %(default)s)")
    group.add_argument("--target-uncertainty", type=float, default=None,
                       help="relative std of |omega*| (e.g. 0.001); "
                            + _uses("target_uncertainty"))
    group.add_argument("--time-budget-s", type=float, default=None,
                       help="sweep time (instrument clock), s; " + _uses("time_budget_s"))


def mode_options_from_args(args):
    """The design options of the mode the operator asked for: ``AdaptiveOptions`` for
    ``--mode adaptive``, ``MultisineOptions`` for multisine and combined (the combined mode's
    multisine part), None for the standard plan. A mode refuses the options it does not
    take (``MODE_OPTIONS``).

    Raises
    ------
    UsageError
        An option given with a mode that does not take it.
    PlanError
        A value the mode cannot use (e.g. a target outside 0..1).
    """
    mode = getattr(args, "mode", "standard")
    takes = MODE_OPTIONS[mode]
    given = [name for name in ("target_uncertainty", "time_budget_s")
             if getattr(args, name, None) is not None]
    refused = [name for name in given if name not in takes]
    if refused:
        options = ", ".join("--" + n.replace("_", "-") for n in refused)
        modes = " or ".join(f"--mode {m}" for m, o in MODE_OPTIONS.items()
                            if all(n in o for n in refused))
        raise UsageError(f"{options}: not used by --mode {mode}, only with {modes}; leave "
                         "it out or choose such a mode")
    if mode == "standard":
        return None
    # Imported here: the parser and the standard sweep start without these modes' design (and
    # the analysis it loads).
    from effmass.app.mode_options import mode_options

    return mode_options(mode, args.target_uncertainty, getattr(args, "time_budget_s", None))


def turn_options(args) -> dict:
    """The mode and its options (:func:`mode_options_from_args`) as the keywords of
    ``Campaign.run_turn``."""
    return {"mode": args.mode, "options": mode_options_from_args(args)}


def gui_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--gui", action="store_true",
                        help="show the sweep live (M1, M2, quality) with Pause/Resume/Abort; "
                             "closing the window aborts the sweep safely")


def plan_from_args(args) -> FrequencyPlan:
    """The frequency plan the operator asked for on the command line.

    Raises
    ------
    PlanError
        Both a linear step and a log density given (one of them would be ignored).
    """
    log = args.points_per_decade is not None
    if log and args.step_hz is not None:
        raise PlanError("give either --step-hz (linear plan) or --points-per-decade (log plan), "
                        "not both")
    step = FrequencyPlan.step_hz if args.step_hz is None else args.step_hz
    return FrequencyPlan(start_hz=args.start_hz, stop_hz=args.stop_hz, step_hz=step,
                         spacing="log" if log else "lin",
                         points_per_decade=args.points_per_decade,
                         direction="down" if args.down else "up")


def sweep_from_args(args) -> tuple[FrequencyPlan, SweepSettings]:
    """The plan and settings of the command line, checked for a bounded workload (before
    any instrument is opened)."""
    plan, settings = plan_from_args(args), settings_from_args(args)
    check_workload(plan, settings)
    return plan, settings


def refuse_given(args, names, why: str) -> None:
    """Refuse options in ``names`` (argparse dests) that were given with a value other than
    their default: ``why`` says why they would be ignored (e.g. "--resume uses the plan
    stored in the run file").

    Raises
    ------
    UsageError
        Listing the options given.
    """
    given = [name for name in names if getattr(args, name, None) != _DEFAULTS.get(name)]
    if given:
        options = ", ".join("--" + name.replace("_", "-") for name in given)
        raise UsageError(f"{options}: not used here ({why}); leave them out")


def plan_option_names() -> tuple[str, ...]:
    """The dests of every plan and per-step settings option."""
    return tuple(_PLAN_DEFAULTS)


def settings_from_args(args) -> SweepSettings:
    """The per-step settings the operator asked for on the command line."""
    if args.accel_ms2 is not None and args.displacement_m is not None:
        raise PlanError("give either --accel-ms2 or --displacement-m as the level target, not both")
    level = {}
    if args.accel_ms2 is not None:
        level = {"level_kind": "acceleration", "level_value": args.accel_ms2}
    elif args.displacement_m is not None:
        level = {"level_kind": "displacement", "level_value": args.displacement_m}
    return SweepSettings(settle_cycles=args.settle_cycles, settle_min_s=args.settle_min_s,
                         measure_cycles=args.measure_cycles, measure_min_s=args.measure_min_s,
                         adaptive_settle=args.adaptive_settle, monitor_drive=args.monitor_drive,
                         max_drive_vpp=args.max_drive_vpp, acquisition=args.acquisition,
                         keep_raw_records=args.raw_records, **level)


def uncertainty_arguments(parser: argparse.ArgumentParser) -> None:
    """``--damping`` and ``--hidden-modes``: what the sample is, as the stated std assumes it."""
    parser.add_argument("--damping", choices=DAMPING_MODELS, default="free",
                        help="the damping model of the std of omega*: "
                             + "; ".join(f"'{name}': {what}" for name, what in DAMPING_MODELS.items())
                             + " (default: %(default)s)")
    parser.add_argument("--hidden-modes", action="store_true",
                        help=f"state that {HIDDEN_MODES} (README, 'What the _std fields mean')")


def fit_options_from_args(args) -> dict:
    """The pole fit's options ``--damping``, ``--hidden-modes`` and ``--method`` mean
    (``analysis.command.analyze``)."""
    method = getattr(args, "method", "default")
    if method != "default":
        for given, flag in ((damping_fit_options(args.damping), f"--damping {args.damping}"),
                            (args.hidden_modes, "--hidden-modes")):
            if given:
                raise UsageError(f"{flag} is an option of --method default; leave it out with --method {method}")
    return uncertainty_fit_options(args.damping, args.hidden_modes)
