"""Boundary checks shared by the plant modules: turn bad numbers into PlantParameterError."""

from __future__ import annotations

import math

import numpy as np

from effmass.simulators.plant.errors import PlantParameterError


def _finite(value, name: str, unit: str, zero_ok: bool) -> float:
    x = finite(value, name, unit)
    if x < 0.0 or (x == 0.0 and not zero_ok):
        bound = ">= 0" if zero_ok else "positive"
        raise PlantParameterError(f"{name} = {value!r} {unit} must be finite and {bound}")
    return x


def finite(value, name: str, unit: str) -> float:
    """Return ``value`` as a float if it is finite, else raise PlantParameterError."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise PlantParameterError(f"{name} = {value!r} is not a number; give it in {unit}") from None
    if not math.isfinite(x):
        raise PlantParameterError(f"{name} = {value!r} is not finite; give a number in {unit}")
    return x


def positive(value, name: str, unit: str) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise PlantParameterError."""
    return _finite(value, name, unit, zero_ok=False)


def non_negative(value, name: str, unit: str) -> float:
    """Return ``value`` as a float if it is finite and >= 0, else raise PlantParameterError."""
    return _finite(value, name, unit, zero_ok=True)


def finite_frequencies(f_hz) -> np.ndarray:
    """Return ``f_hz`` as a float array, raising PlantParameterError on NaN/inf/complex input."""
    f = np.asarray(f_hz)
    if np.iscomplexobj(f) or not np.issubdtype(f.dtype, np.number):
        raise PlantParameterError("frequencies must be real numbers in Hz")
    f = f.astype(float)
    if not np.all(np.isfinite(f)):
        raise PlantParameterError("frequencies contain NaN or infinity; pass finite values in Hz")
    return f
