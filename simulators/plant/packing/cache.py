"""Packings on disk, keyed by everything that determines them, so a stress series reuses them.

One ``.npz`` per packing in the cache folder: ``$EFFMASS_PACKING_CACHE`` if set, else
``~/.cache/effmass/packings``. The name is a hash of the packing's key (the specification,
the protocol version, the preparation stress and the stress); a file that cannot be read is
computed again and replaced.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from effmass.simulators.plant.packing.geometry import Packing, PackingSpec

PROTOCOL = 2      # bump when compress.py changes what a key produces


def default_folder() -> Path:
    """``$EFFMASS_PACKING_CACHE`` or ``~/.cache/effmass/packings``."""
    env = os.environ.get("EFFMASS_PACKING_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "effmass" / "packings"


class PackingCache:
    """A folder of packings. ``folder=None``: ``default_folder()``."""

    def __init__(self, folder: str | Path | None = None):
        self.folder = Path(folder) if folder is not None else default_folder()

    def _path(self, spec: PackingSpec, base_stress_pa: float, stress_pa: float) -> Path:
        key = repr((PROTOCOL, spec.key(), float(base_stress_pa), float(stress_pa)))
        return self.folder / f"packing-{hashlib.sha256(key.encode()).hexdigest()[:24]}.npz"

    def load(self, spec: PackingSpec, base_stress_pa: float, stress_pa: float) -> Packing | None:
        """The stored packing, or None if there is none (or it is unreadable)."""
        path = self._path(spec, base_stress_pa, stress_pa)
        try:
            with np.load(path) as f:
                return Packing(spec, float(f["stress_pa"]), f["positions_m"].copy(), float(f["cap_height_m"]),
                               f["active"].copy(), int(f["iterations"]))
        except (OSError, KeyError, ValueError):
            return None

    def store(self, packing: Packing, base_stress_pa: float) -> Path:
        """Write ``packing`` atomically (a temporary file renamed into place)."""
        path = self._path(packing.spec, base_stress_pa, packing.stress_pa)
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.folder, suffix=".npz.tmp")
        try:
            with os.fdopen(fd, "wb") as out:
                np.savez(out, stress_pa=packing.stress_pa, positions_m=packing.positions_m,
                         cap_height_m=packing.cap_height_m, active=packing.active,
                         iterations=packing.iterations)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return path
