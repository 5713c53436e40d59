"""A resolution floor on the std of every fitted pole, for samples that hide modes closer than
the data separate (the default method's option ``hidden_modes``, ``effmass analyze
--hidden-modes``).

Why: on packings of 1000 grains exact modes closer than a half-width of ``omega*`` merge into
one pole whose residual is at the noise (chi^2/dof ~ 1), so no model-order term sees them, and
the stated std of ``omega*`` covered its error within 3 std in only 0.67-0.69 of the held-out
cases (docs/bench/packing.md, section coverage-1000-diagnosis). The floor bounds what such a
pair can do to a pole the data describe; it does not measure it: the data cannot tell a clean
mode from a merged pair, so it widens every pole's std alike, and on a clean single-mode
spectrum it makes the std 30-542 times the Cramer-Rao bound. Hence an option by which the user
states that the sample hides modes, never on by itself.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from effmass.analysis.result import PARAMS_PER_POLE

FLOOR_FACTOR = 1.0
"""``c`` of the floor: the least of 0.5, 1 and 2 that met both coverage targets for ``omega*``
(0.99 within 3 std, 0.90 within 2) on the training packings (4 packings of 1000 tungsten grains
x 5 stresses x 3 noise levels; 0.5 gave 0.97 within 3). On the held-out packings it gave
0.983-0.994 within 3 std and 0.97-0.98 within 2 (the secondaries 0.92-1.00 within 3), with the
std 2-8 times the rms error (docs/bench/packing.md, section coverage-1000-diagnosis)."""


def resolution_floor(fit):
    """The variance each pole's ``Re`` and ``Im`` gain from modes the data do not separate.

    For fitted pole ``k`` with half-width ``gamma_k = |Im p_k|`` and residue ``A_k``, and the
    fit's noise per point ``sigma`` (``PoleFit.noise_sigma``)::

        floor_k^2 = (c gamma_k)^2 sigma gamma_k / |A_k|

    (rad/s)^2, ``c = FLOOR_FACTOR``. ``|A_k| / gamma_k`` is the pole's peak height (kg), so
    ``sigma gamma_k / |A_k|`` is the noise over the peak: a pair of modes within a half-width
    of each other that the noise hides shifts the merged pole by up to about ``gamma_k`` times
    the square root of that.

    Parameters
    ----------
    fit : analysis.result.PoleFit

    Returns
    -------
    ndarray of float
        ``floor_k^2`` per pole of ``fit.poles``, (rad/s)^2.
    """
    gamma = np.abs(fit.poles.imag)
    return (FLOOR_FACTOR * gamma) ** 2 * fit.noise_sigma * gamma / np.abs(fit.residues)


def with_resolution_floor(fit):
    """``fit`` with :func:`resolution_floor` added to the variances of every pole's ``Re`` and
    ``Im`` (after the model-order term) and a note saying so; poles and residues unchanged.

    Parameters
    ----------
    fit : analysis.result.PoleFit

    Returns
    -------
    analysis.result.PoleFit
        A new fit, its arrays read-only as the input's.
    """
    floor2 = resolution_floor(fit)
    cov = np.array(fit.covariance)
    i = PARAMS_PER_POLE * np.arange(fit.poles.size)
    cov[i, i] += floor2
    cov[i + 1, i + 1] += floor2
    pole_std = np.sqrt(cov[i, i]) + 1j * np.sqrt(cov[i + 1, i + 1])
    for arr in (cov, pole_std):
        arr.setflags(write=False)
    floor_star = np.sqrt(floor2[fit.star_index])
    note = (f"resolution floor for hidden modes: {floor_star / (2 * np.pi):.3g} Hz added in quadrature "
            f"to the std of omega*'s Re and Im, {FLOOR_FACTOR:g} |Im p| (noise |Im p| / |A|)^1/2 to "
            "every pole's")
    return dataclasses.replace(fit, covariance=cov, pole_std=pole_std,
                               omega_star_std=complex(pole_std[fit.star_index]), notes=fit.notes + (note,))
