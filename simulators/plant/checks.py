"""Boundary checks shared by the plant modules: turn bad numbers into PlantParameterError."""

from __future__ import annotations

import numpy as np

from effmass.common import checks
from effmass.simulators.plant.errors import PlantParameterError


def finite(value, name: str, unit: str) -> float:
    """Return ``value`` as a float if it is finite, else raise PlantParameterError."""
    return checks.finite(value, name, PlantParameterError, unit=unit)


def positive(value, name: str, unit: str) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise PlantParameterError."""
    return checks.positive(value, name, PlantParameterError, unit=unit)


def non_negative(value, name: str, unit: str) -> float:
    """Return ``value`` as a float if it is finite and >= 0, else raise PlantParameterError."""
    return checks.non_negative(value, name, PlantParameterError, unit=unit)


def finite_frequencies(f_hz) -> np.ndarray:
    """Return ``f_hz`` as a float array, raising PlantParameterError on NaN/inf/complex input."""
    f = np.asarray(f_hz)
    if np.iscomplexobj(f) or not np.issubdtype(f.dtype, np.number):
        raise PlantParameterError("frequencies must be real numbers in Hz")
    f = f.astype(float)
    if not np.all(np.isfinite(f)):
        raise PlantParameterError("frequencies contain NaN or infinity; pass finite values in Hz")
    return f
