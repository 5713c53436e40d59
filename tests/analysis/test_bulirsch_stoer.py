"""Bulirsch–Stoer rational interpolation: exactness on rational data, guards, node windows."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.analysis.bulirsch_stoer import nearest_nodes, rational_interpolate
from effmass.analysis.errors import InvalidSpectrumError
from effmass.analysis.model import oscillator_pole, pole_expansion


def _two_modes():
    p1, a1 = oscillator_pole(0.08, 5800.0, 7.8)
    p2, a2 = oscillator_pole(0.015, 9000.0, 5.0)
    return [p1, p2], [a1, a2]


def test_reproduces_a_rational_function_off_the_real_axis():
    poles, residues = _two_modes()
    x = 2 * np.pi * np.linspace(4000.0, 11000.0, 21)
    z = np.array([poles[0] + 300.0 + 200.0j, poles[1] - 100.0, 2 * np.pi * 7000.0 - 4000.0j])
    value, err = rational_interpolate(x, pole_expansion(x, poles, residues), z)
    np.testing.assert_allclose(value, pole_expansion(z, poles, residues), rtol=1e-9)
    assert np.all(err < 1e-6 * np.abs(value))


def test_value_at_a_node_is_the_data_and_error_zero():
    x = np.array([1.0, 2.0, 3.5, 5.0])
    y = np.array([1 + 1j, -2.0, 0.5j, 4.0])
    value, err = rational_interpolate(x, y, x[2])
    assert value == y[2]
    assert err == 0.0


def test_pole_at_the_evaluation_point_is_infinite():
    # y = 1/(x - 2) sampled away from 2; the interpolant must have its pole at exactly 2.
    x = np.array([0.0, 1.0, 3.0, 4.0, 5.0])
    value, _ = rational_interpolate(x, 1.0 / (x - 2.0), np.array([2.0 + 0j, 2.5 + 0j]))
    assert np.isinf(value[0]) or abs(value[0]) > 1e12
    assert value[1] == pytest.approx(2.0)


def test_zero_data_do_not_produce_nan():
    # Zeros next to equal values are the 0/0 case the tiny-number guard exists for.
    x = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([0.0, 0.0, 1.0, 1.0], dtype=complex)
    value, _ = rational_interpolate(x, y, np.array([0.5 + 0.1j, 2.5]))
    assert np.all(np.isfinite(value))


@pytest.mark.parametrize(
    ("x", "y", "word"),
    [
        ([1.0, 2.0], [1.0], "same"),
        ([1.0, np.nan], [1.0, 2.0], "NaN"),
        ([1.0, 1.0], [1.0, 2.0], "repeated"),
    ],
)
def test_bad_nodes_raise_a_typed_error(x, y, word):
    with pytest.raises(InvalidSpectrumError, match=word):
        rational_interpolate(x, y, 0.5)


@settings(max_examples=40, deadline=None)
@given(
    centre=st.floats(min_value=-100.0, max_value=100.0),
    count=st.integers(min_value=2, max_value=30),
    stride=st.integers(min_value=1, max_value=7),
)
def test_nearest_nodes_are_strided_and_nearest(centre, count, stride):
    x = np.linspace(-50.0, 50.0, 101)
    idx = nearest_nodes(x, centre, count, stride)
    assert idx.size == min(count, len(range(idx[0] % stride, 101, stride)))
    assert np.all(np.diff(idx) % stride == 0)
    nearest = int(np.argmin(np.abs(x - centre)))
    assert (nearest - idx[0]) % stride == 0
    outside = np.setdiff1d(np.arange(idx[0] % stride, 101, stride), idx)
    if outside.size:
        assert np.min(np.abs(x[outside] - centre)) >= np.max(np.abs(x[idx] - centre)) - 1e-12


def test_nearest_nodes_all_points_and_bad_arguments():
    x = np.arange(10.0)
    np.testing.assert_array_equal(nearest_nodes(x, 3.0, None, 1), np.arange(10))
    with pytest.raises(InvalidSpectrumError, match="stride"):
        nearest_nodes(x, 3.0, 4, 0)
    with pytest.raises(InvalidSpectrumError, match="at least 2"):
        nearest_nodes(x, 3.0, 1, 1)
