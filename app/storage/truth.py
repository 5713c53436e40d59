"""The simulator's exact poles beside a simulated run: ``<run>.truth.json`` (a sidecar).

The run file's layout stays as it is (docs/runfile.md); a run measured on the simulated rig
gets a sidecar with what the simulated sample really is at the run's stress, written by the
composition root from the simulator's control port (``SAMPle:POLes?``). Format::

    {"format": "effmass-truth", "version": 1, "stress_pa": ...,
     "poles_rad_s": [[re, im], ...], "residues_kg_rad_s": [[re, im], ...],
     "omega_star_rad_s": [re, im] | null}

Poles in rad/s with ``Im < 0``, one per mirrored pair (docs/ARCHITECTURE.md, pole expansion);
residues in kg rad/s.
"""

from __future__ import annotations

import json
from pathlib import Path

from effmass.app.errors import StorageError

FORMAT = "effmass-truth"
VERSION = 1


def truth_path(run_path) -> Path:
    """``run_03_52000Pa.h5`` -> ``run_03_52000Pa.truth.json``."""
    p = Path(run_path)
    return p.with_name(p.stem + ".truth.json")


def write_truth(run_path, truth: dict) -> Path:
    """Write the sidecar of ``run_path`` from a ``SAMPle:POLes?`` answer."""
    doc = {"format": FORMAT, "version": VERSION, **truth}
    path = truth_path(run_path)
    try:
        path.write_text(json.dumps(doc) + "\n")
    except OSError as exc:
        raise StorageError(f"cannot write {path} ({exc.strerror}); check the campaign folder") from None
    return path


def read_truth(run_path) -> dict | None:
    """The sidecar of ``run_path`` (poles and residues as complex lists), or None if it has none.

    Returns
    -------
    dict or None
        ``stress_pa`` (float), ``poles`` and ``residues`` (lists of complex), ``omega_star``
        (complex or None).
    """
    path = truth_path(run_path)
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text())
        if doc.get("format") != FORMAT or doc.get("version") != VERSION:
            raise ValueError("not an effmass-truth version 1 document")
        star = doc["omega_star_rad_s"]
        return {"stress_pa": float(doc["stress_pa"]),
                "poles": [complex(*p) for p in doc["poles_rad_s"]],
                "residues": [complex(*a) for a in doc["residues_kg_rad_s"]],
                "omega_star": None if star is None else complex(*star)}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise StorageError(f"{path} is not a readable truth sidecar ({exc}); delete it or write it again") from None
