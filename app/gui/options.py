"""Checks of the options a window takes (refresh rates, timeouts)."""

from __future__ import annotations

import math

from effmass.app.errors import ConfigError


def checked_positive(name: str, value, unit: str) -> float:
    """``value`` as a float if it is a finite positive number, else a ConfigError."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if not math.isfinite(number) or number <= 0:
        raise ConfigError(f"window option {name} = {value!r} must be a positive number "
                          f"of {unit}")
    return number
