"""Muller's method: convergence to complex roots and the divergence/cycling guards."""

import numpy as np
import pytest

from effmass.analysis.errors import FitError
from effmass.analysis.muller import muller


def test_finds_a_complex_root_of_a_real_polynomial():
    # z^2 + 1 has no real root; Muller walks off the real axis from real starts.
    res = muller(lambda z: z * z + 1.0, 0.5, 1.0, 1.5)
    assert abs(abs(res.root.imag) - 1.0) < 1e-12
    assert abs(res.root.real) < 1e-12
    assert res.iterations < 20


def test_finds_the_pole_of_a_resonance_through_its_reciprocal():
    pole = 36000.0 - 2300.0j
    res = muller(lambda z: (z - pole) * (z + np.conj(pole)) / 1e8, 35000.0, 36500.0, 36000.0 - 1000j)
    assert abs(res.root - pole) < 1e-8 * abs(pole)


def test_divergence_is_reported():
    with pytest.raises(FitError, match="diverged"):
        muller(lambda z: np.exp(z), 0.0, 0.1, 0.2, max_distance=5.0)


def test_cycling_is_reported():
    # A cusp-shaped root (|x|^0.3) throws the parabola step back next to the first start,
    # where |f| is no smaller: the search is going round, not converging.
    def cusp(z):
        return np.sign(z.real) * abs(z.real) ** 0.3 + 1j * np.sign(z.imag) * abs(z.imag) ** 0.3

    with pytest.raises(FitError, match="cycling"):
        muller(cusp, -1.8, 0.2, 4.2 + 0.1j)


def test_non_finite_function_is_reported():
    with pytest.raises(FitError, match="not finite"):
        muller(lambda z: np.nan, 0.0, 1.0, 2.0)


def test_iteration_bound_is_reported():
    with pytest.raises(FitError, match="did not converge"):
        muller(lambda z: np.exp(z) - 2.0, 10.0, 11.0, 12.0, max_iterations=2)


def test_equal_starting_points_rejected():
    with pytest.raises(FitError, match="distinct"):
        muller(lambda z: z, 1.0, 1.0, 1.0)
