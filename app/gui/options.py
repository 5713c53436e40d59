"""Checks of the options a window takes (refresh rates, timeouts)."""

from __future__ import annotations

from effmass.app.errors import ConfigError
from effmass.common.checks import positive


def checked_positive(name: str, value, unit: str) -> float:
    """``value`` as a float if it is a finite positive number, else a ConfigError."""
    return positive(value, f"window option {name}", ConfigError, unit=unit)
