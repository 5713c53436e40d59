"""``effmass analyze``: normal modes from run files, campaign folders or text spectra.

alpha (for Omega and delta) comes from ``--press``, else from the press calibration the run
files carry when they all carry the same one. ``--damping proportional`` states the std for a
sample whose damping is proportional to its stiffness (a packing: the fit option
``proportional_damping``); ``--hidden-modes`` states that it hides modes closer than the data
separate (the fit option ``hidden_modes``: a resolution floor on every pole's std).
``--scheduler ADDRESS|local`` fits the runs as tasks on a Dask cluster (``app.task_map``); the
output is the same as without it.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

from effmass.analysis.command import analyze, load_inputs
from effmass.analysis.report import incompleteness, summary_table, to_json
from effmass.app.commands.arguments import fit_options_from_args
from effmass.app.errors import StorageError, UsageError
from effmass.app.task_map import dask_map


class _RunFiles:
    """Reads run files for the analysis and keeps the press calibrations they embed."""

    def __init__(self):
        self.press_records = {}

    def __call__(self, path):
        from effmass.app.spectra import spectrum_of
        from effmass.app.storage.reader import read_run

        run = read_run(path)
        for record in run.calibrations:
            if record.kind == "press":
                self.press_records[record.id] = record
        return spectrum_of(run)


def _press_alpha(path, embedded):
    from effmass.app.calibration.press import PressCalibration
    from effmass.app.records import CalibrationRecord

    if path is not None:
        record = CalibrationRecord.load(path)
    elif len(embedded) == 1:
        (record,) = embedded.values()
    else:
        return None, None
    calibration = PressCalibration.from_record(record)
    return calibration.alpha, calibration.alpha_std


EXIT_UNEXPLAINED = 1


def _refuse_incomplete(spectra) -> None:
    """An interrupted run's poles come from part of the band: analysed only when asked for."""
    gaps = [(s.source, incompleteness(s)) for s in spectra if incompleteness(s) is not None]
    if gaps:
        source, gap = gaps[0]
        more = f" (and {len(gaps) - 1} more)" if len(gaps) > 1 else ""
        raise UsageError(f"{source}{more} is incomplete: {gap['completed_points']} of "
                         f"{gap['planned_points']} points, status {gap['status']!r}; resume it "
                         "('effmass sweep --resume' or 'effmass campaign resume'), leave it out, or "
                         "give --allow-incomplete to analyse it with a warning")


def run(args) -> int:
    fit_options = fit_options_from_args(args)
    overrides = {k: getattr(args, k) for k in ("stress_pa", "static_mass_kg")
                 if getattr(args, k) is not None}
    runs = _RunFiles()
    spectra = load_inputs(args.inputs, reader_for_h5=runs, overrides=overrides)
    if not args.allow_incomplete:
        _refuse_incomplete(spectra)
    alpha, alpha_std = _press_alpha(args.press, runs.press_records)
    with contextlib.ExitStack() as stack:
        mapper = map if args.scheduler is None else stack.enter_context(dask_map(args.scheduler))
        result = analyze(spectra, press_alpha=alpha, press_alpha_std=alpha_std, method=args.method,
                         fit_options=fit_options, mapper=mapper)
    print(summary_table(result))
    if args.json:
        out = Path(args.json)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(to_json(result), indent=2, allow_nan=False) + "\n")
        except OSError as exc:
            raise StorageError(f"cannot write the JSON output {out} ({exc.strerror}); "
                               "choose a writable path") from None
        print(f"JSON written to {out}")
    # Results the fit could not explain are flagged in the table and the JSON, and the exit
    # code says so: a script must not take them for a clean analysis.
    return EXIT_UNEXPLAINED if any(r.unexplained for r in result.runs) else 0
