"""Import a legacy text/CSV spectrum (f in Hz, M1 and M2 in kg) into a run file.

The text format is the analysis's (``analysis.textio``), the run file storage's; this adapter
sits above both and adds what a run file needs: the sample (its static mass may come from the
file or the caller), the stress (required, from the file's ``# stress_pa:`` line or the
caller) and the provenance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from effmass.analysis.errors import AnalysisError
from effmass.analysis.textio import read_spectrum_text
from effmass.app.errors import StorageError
from effmass.app.storage import layout
from effmass.app.storage.builder import RunHeader, write_complete_run
from effmass.app.storage.sample import LoadState, Sample
from effmass.common.stress_path import LoadBranch


def import_text(text_path, run_path, stress_pa: float | None = None, sample: Sample | None = None,
                branch: LoadBranch | None = None) -> Path:
    """Convert a spectrum text file into a run file.

    Parameters
    ----------
    text_path : path-like
        Text/CSV in the ``analysis.textio`` format.
    run_path : path-like
        The run file to create (must not exist).
    stress_pa : float, optional
        Stress of the run in Pa; overrides the file's ``stress_pa`` (one of them is required).
    sample : Sample, optional
        Overrides the file's ``material`` / ``static_mass_kg`` metadata.
    branch : LoadBranch, optional
        Stress-path branch; default the file's (its ``# direction:`` line, up or down).

    Returns
    -------
    Path
        The run file written (status "completed").

    Raises
    ------
    StorageError
        If the text cannot be parsed, the stress or static mass is unknown, or the run
        file cannot be written.
    """
    try:
        spectrum = read_spectrum_text(text_path)
    except AnalysisError as exc:
        raise StorageError(f"cannot import {text_path}: {exc}") from None
    meta = dict(spectrum.metadata)
    stress = stress_pa if stress_pa is not None else spectrum.stress_pa
    if stress is None:
        raise StorageError(f"{text_path} gives no stress; pass stress_pa (Pa) or add a "
                           "'# stress_pa: <Pa>' line")
    if sample is None:
        if spectrum.static_mass_kg is None:
            raise StorageError(f"{text_path} gives no static mass; pass a Sample with "
                               "static_mass_kg or add a '# static_mass_kg: <kg>' line")
        sample = Sample(material=meta.pop("material", "unknown"),
                        static_mass_kg=spectrum.static_mass_kg)
    load = LoadState(stress_pa=stress, branch=branch or spectrum.branch)
    order = np.argsort(spectrum.f_hz, kind="stable")
    f = spectrum.f_hz[order]
    std = (np.full(f.size, np.nan) if spectrum.mass_std is None else spectrum.mass_std[order])
    header = RunHeader(run_id=f"import:{Path(text_path).name}", frequencies_hz=f,
                       plan={"source": "imported"}, settings={}, level_kind="",
                       instruments={}, metadata={"imported_from": str(text_path), **meta},
                       records=[])
    points = {layout.FREQUENCY.path: f, layout.M1.path: spectrum.mass.real[order],
              layout.M2.path: spectrum.mass.imag[order], layout.M_STD.path: std}
    return write_complete_run(run_path, header, sample, load, points)
