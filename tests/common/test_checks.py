"""The shared scalar checks: what they accept, what they refuse, and in whose error type."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from effmass.common.checks import finite, non_negative, positive


class LayerError(Exception):
    """Stands for a layer's own error type."""


class NamedError(Exception):
    def __init__(self, instrument, message):
        super().__init__(message)
        self.instrument = instrument


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_each_check_accepts_exactly_its_numbers(x):
    for check, accepted in ((finite, math.isfinite(x)), (positive, math.isfinite(x) and x > 0),
                            (non_negative, math.isfinite(x) and x >= 0)):
        if accepted:
            assert check(x, "x", LayerError) == x
        else:
            with pytest.raises(LayerError, match=r"^x = "):
                check(x, "x", LayerError)


@pytest.mark.parametrize("value, words", [
    (True, "mass = True is not a number; give a positive number in kg"),
    ("5", "mass = '5' is not a number; give a positive number in kg"),
    (None, "mass = None is not a number; give a positive number in kg"),
    (float("nan"), "mass = nan is not finite; give a positive number in kg"),
    (-2, "mass = -2 kg must be a positive number"),
    (0.0, "mass = 0.0 kg must be a positive number"),
])
def test_refusals_name_the_quantity_value_and_unit(value, words):
    with pytest.raises(LayerError) as err:
        positive(value, "mass", LayerError, unit="kg")
    assert str(err.value) == words


def test_the_hint_replaces_the_default_advice_and_any_error_factory_is_used():
    with pytest.raises(NamedError) as err:
        non_negative(-1.0, "wait", lambda m: NamedError("shaker", m), unit="s", hint="wait 0 s or more")
    assert err.value.instrument == "shaker"
    assert str(err.value) == "wait = -1.0 s must be a non-negative number; wait 0 s or more"
    assert non_negative(0, "wait", LayerError) == 0.0


def test_numpy_scalars_come_back_as_python_floats():
    value = positive(np.float32(2.5), "rate", LayerError)
    assert value == 2.5 and type(value) is float
