"""Checks of scalar numbers at a layer's boundary, raising that layer's own error.

``error`` is the exception type of the caller's layer, or any callable ``message -> exception``
(``PlanError``, ``InvalidSpectrumError``, ``lambda m: LimitError(NAME, m)``), so each layer
keeps its typed errors while the rule and the wording live here once. Messages name the
quantity, the value given and its unit; ``hint`` says what to do instead of the default
"give a <kind> number in <unit>".
"""

from __future__ import annotations

import math
from collections.abc import Callable

ErrorFactory = Callable[[str], Exception]


def _number(value, what: str, error: ErrorFactory, unit: str, hint: str, kind: str) -> float:
    advice = hint or f"give a {kind} number" + (f" in {unit}" if unit else "")
    # float() takes True and "5" too, but neither is a quantity given as a number.
    if isinstance(value, bool | str | bytes):
        raise error(f"{what} = {value!r} is not a number; {advice}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise error(f"{what} = {value!r} is not a number; {advice}") from None
    if not math.isfinite(number):
        raise error(f"{what} = {value!r} is not finite; {advice}")
    if (kind == "positive" and number <= 0) or (kind == "non-negative" and number < 0):
        units = f" {unit}" if unit else ""
        raise error(f"{what} = {value!r}{units} must be a {kind} number" + (f"; {hint}" if hint else ""))
    return number


def finite(value, what: str, error: ErrorFactory, *, unit: str = "", hint: str = "") -> float:
    """``float(value)``, or ``error(message)`` unless it is a finite real number.

    Parameters
    ----------
    value : object
        What was given: a real number (numpy scalars too; not a bool or a string).
    what : str
        Its name as the operator knows it (``"start_hz"``, ``"shaker limit max_force_n"``).
    error : callable
        ``error(message) -> Exception`` of the caller's layer.
    unit : str
        SI unit of the value, named in the message.
    hint : str
        What to do about a bad value.

    Returns
    -------
    float
    """
    return _number(value, what, error, unit, hint, "finite")


def positive(value, what: str, error: ErrorFactory, *, unit: str = "", hint: str = "") -> float:
    """``float(value)``, or ``error(message)`` unless it is finite and > 0 (parameters of :func:`finite`)."""
    return _number(value, what, error, unit, hint, "positive")


def non_negative(value, what: str, error: ErrorFactory, *, unit: str = "", hint: str = "") -> float:
    """``float(value)``, or ``error(message)`` unless it is finite and >= 0 (parameters of :func:`finite`)."""
    return _number(value, what, error, unit, hint, "non-negative")
