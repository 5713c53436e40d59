"""Run files as the analysis takes them: a stored run's points and sample as a Spectrum.

Storage keeps what was measured (``app.storage.reader.RunData``); the analysis works on
``analysis.spectrum.Spectrum``. This adapter sits above both, so neither imports the other.
"""

from __future__ import annotations

import numpy as np

from effmass.analysis.spectrum import Spectrum
from effmass.app.storage.reader import RunData


def spectrum_of(run: RunData) -> Spectrum:
    """The measured effective mass of ``run`` as the analysis takes it (stress and M0 included)."""
    std = run.mass_std if np.any(np.isfinite(run.mass_std)) else None
    keys = ("material", "cap_turns", "size_m", "shape", "coating")
    metadata = {k: run.sample[k] for k in keys if k in run.sample}
    # The columns of the paper's Table, for the analysis' summary.
    if run.sample.get("size_m"):
        metadata["size"] = _size_text(float(run.sample["size_m"]))
    if "coating" in run.sample:
        uncoated = str(run.sample["coating"]).strip().lower() in ("", "none", "no")
        metadata["damping"] = "no coating" if uncoated else "coating"
    metadata.update(run_id=run.run.get("run_id", ""), status=run.status,
                    completed_points=run.completed_points,
                    planned_points=int(run.run.get("planned_points", run.completed_points)))
    return Spectrum(run.f_hz, run.mass, mass_std=std,
                    stress_pa=run.sample.get("stress_pa"),
                    static_mass_kg=run.sample.get("static_mass_kg"),
                    source=run.path, metadata=metadata, branch=run.branch)


def _size_text(size_m: float) -> str:
    return f"{size_m * 1e3:g} mm" if size_m >= 1e-3 else f"{size_m * 1e6:g} um"
