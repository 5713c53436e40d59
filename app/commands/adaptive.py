"""``effmass sweep --mode adaptive|multisine|combined``: the adaptive stepped sine into a run
file (or finish an interrupted one from its stages), one multisine measurement, or a multisine
confirmed by the stepped sine where it is distorted."""

from __future__ import annotations

from effmass.app.adaptive_sweep import AdaptiveSweep, load_request, stage_folder
from effmass.app.combined_sweep import measure_combined
from effmass.app.commands.common import sweep_executor, writable_new_file
from effmass.app.commands.wiring import open_rig
from effmass.app.errors import UsageError
from effmass.app.multisine_sweep import measure_multisine
from effmass.app.progress import ProgressBar
from effmass.app.storage.reader import read_run
from effmass.app.storage.sample import LoadState, Sample


def run(args, cup, plan, settings, options) -> int:
    """``plan``/``settings``/``options`` from the command line, or None with ``--resume``
    (then those stored beside the stages)."""
    folder = stage_folder(args.out)
    if args.resume:
        plan, settings, options = load_request(folder)
        first = read_run(sorted(folder.glob("stage_*.h5"))[0])
        sample = Sample(**{k: v for k, v in first.sample.items()
                           if k in ("material", "static_mass_kg")})
        load = LoadState(stress_pa=first.sample.get("stress_pa"))
    else:
        if folder.exists():
            raise UsageError(f"{folder} holds the stages of an earlier adaptive sweep; resume "
                             "it with --resume or choose another --out")
        writable_new_file(args.out)
        sample = Sample(material=args.material, static_mass_kg=args.static_mass_kg)
        load = LoadState(stress_pa=args.stress_pa)
    with open_rig(args.rig, watchdog=True) as rig:
        result = AdaptiveSweep(rig, args.out, plan, settings, options, sample=sample,
                               load=load, cup_mass=cup.mass_at, calibrations=(cup.record,),
                               progress=ProgressBar(), execute=sweep_executor(args)).run()
    std = (f", |f*| {result.f_star_hz:.1f} Hz, std(|omega*|)/|omega*| {result.rel_std:.3g}"
           if result.status == "completed" else "")
    print(f"{args.out}: adaptive {result.status}, {result.n_points} points in "
          f"{len(result.stages)} stages, {result.sweep_s:.1f} s of sweep{std} "
          f"({result.reason}; final check: {result.check})")
    return 0 if result.status == "completed" else 1


def run_multisine(args, cup, plan, settings, options) -> int:
    """One multisine over ``plan``'s band into ``--out`` (``options``: MultisineOptions)."""
    out = writable_new_file(args.out)
    sample = Sample(material=args.material, static_mass_kg=args.static_mass_kg)
    with open_rig(args.rig, watchdog=True) as rig:
        result = measure_multisine(rig, out, plan, settings, options, sample=sample,
                                   load=LoadState(stress_pa=args.stress_pa),
                                   cup_mass=cup.mass_at, calibrations=(cup.record,))
    flagged = [f"{lo:.0f}-{hi:.0f} Hz" for lo, hi, bad in
               zip(result.band_edges_hz[:-1], result.band_edges_hz[1:], result.distortion_flagged)
               if bad]
    print(f"{args.out}: multisine {result.status}, {result.n_lines} lines in {result.sweep_s:.1f} s of "
          f"measurement at {result.drive_vpp:.3g} Vpp (crest factor {result.crest_factor:.2f}); "
          f"distortion above the noise in {', '.join(flagged) if flagged else 'no band'}"
          f"{_target(options, result)}")
    return 0 if result.status == "completed" else 1


def _target(options, result) -> str:
    """What a target uncertainty reached, for the closing line ('' without one)."""
    if not options.target_rel_std:
        return ""
    achieved = ("no fit" if result.achieved_rel_std is None
                else f"{result.achieved_rel_std:.3g}")
    # An aborted run stopped before the target could say why no more periods were taken.
    ended = (f"with {result.periods} periods ({result.target_stop})" if result.target_stop
             else f"{result.status} after {result.periods} periods")
    return f"; std(|omega*|)/|omega*| {achieved} for target {options.target_rel_std:g} {ended}"


def run_combined(args, cup, plan, settings, options) -> int:
    """A multisine (``options``), then the stepped sine in its strongly distorted bands,
    into ``--out``."""
    sample = Sample(material=args.material, static_mass_kg=args.static_mass_kg)
    with open_rig(args.rig, watchdog=True) as rig:
        result = measure_combined(rig, args.out, plan, settings, sample=sample,
                                  load=LoadState(stress_pa=args.stress_pa), cup_mass=cup.mass_at,
                                  calibrations=(cup.record,), options=options,
                                  progress=ProgressBar(),
                                  execute=sweep_executor(args))
    bands = ", ".join(f"{lo:.0f}-{hi:.0f} Hz" for lo, hi in result.confirmed_bands_hz) or "none"
    print(f"{args.out}: combined {result.status}, {result.multisine_lines} multisine lines and "
          f"{result.stepped_points} stepped-sine points in {result.sweep_s:.1f} s (stepped sine "
          f"in: {bands})")
    return 0 if result.status == "completed" else 1
