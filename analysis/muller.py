"""Muller's method for a complex root, with the guards the paper's pole search needs.

Muller's method fits a parabola through the last three iterates of ``f`` and steps to the
parabola's root nearest the newest iterate (Numerical Recipes §9.5).  It needs no
derivative and walks off the real axis on its own, which is why the paper uses it on
``1/M_RF(omega)`` (Eq. complexPoles).

Failure modes and their guards (each raises :class:`~analysis.errors.FitError`):

* divergence: an iterate leaves the disc ``|z - z_start| <= max_distance``, or ``f`` is
  not finite there (the interpolant is meaningless far from its nodes);
* cycling: an iterate lands within a tenth of its own step of an earlier iterate without
  a smaller ``|f|`` than there (a converging sequence always improves);
* no convergence within ``max_iterations`` steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.analysis.errors import FitError


@dataclass(frozen=True)
class MullerResult:
    """A converged root.

    Attributes
    ----------
    root : complex
        The root, in the unit of the abscissa (rad/s in the pole search).
    value : complex
        ``f(root)``.
    iterations : int
        Number of Muller steps taken.
    last_step : float
        Magnitude of the last step (a bound on the root's numerical error).
    """

    root: complex
    value: complex
    iterations: int
    last_step: float


def muller(
    f,
    z0,
    z1,
    z2,
    *,
    xtol=1e-12,
    max_iterations=50,
    max_distance=None,
):
    """Find a root of ``f`` near the three starting points by Muller's method.

    Parameters
    ----------
    f : callable
        ``f(z: complex) -> complex``.
    z0, z1, z2 : complex
        Three distinct starting points.
    xtol : float
        Relative step tolerance: stop when ``|dz| <= xtol * max(|z|, scale)`` with
        ``scale`` the spread of the starting points.
    max_iterations : int
        Bound on the number of steps.
    max_distance : float or None
        Radius of the disc around ``z2`` the iterates must stay in; default 100 times the
        spread of the starting points.

    Returns
    -------
    MullerResult

    Raises
    ------
    FitError
        On divergence, cycling, a non-finite ``f`` or no convergence.
    """
    pts = [complex(z0), complex(z1), complex(z2)]
    spread = max(abs(pts[2] - pts[0]), abs(pts[2] - pts[1]), abs(pts[1] - pts[0]))
    if spread == 0.0:
        raise FitError("Muller's method needs three distinct starting points")
    radius = 100.0 * spread if max_distance is None else float(max_distance)
    start = pts[2]
    vals = [_checked(f, z) for z in pts]
    history = list(zip(pts, (abs(v) for v in vals)))
    for it in range(1, max_iterations + 1):
        dz = _muller_step(pts, vals, spread)
        znew = pts[2] + dz
        if abs(znew - start) > radius:
            raise FitError(
                f"Muller's method diverged: iterate {znew:.6g} left the search disc of radius "
                f"{radius:.3g} around {start:.6g}; the interpolant has no pole near the start "
                "(start nearer a peak, or use a wider node window)"
            )
        fnew = _checked(f, znew)
        if fnew == 0.0 or abs(dz) <= xtol * max(abs(znew), spread):
            return MullerResult(znew, fnew, it, abs(dz))
        # A converging iterate improves on every earlier one; landing next to an earlier
        # iterate (closer than a tenth of the step) without improving on it is a cycle.
        if any(abs(znew - z) < 0.1 * abs(dz) and abs(fnew) >= 0.9 * fz for z, fz in history):
            raise FitError(
                f"Muller's method is cycling near {znew:.6g} (step {abs(dz):.3g} does not shrink); "
                "the interpolant is too noisy there: use fewer or wider-spaced nodes"
            )
        history.append((znew, abs(fnew)))
        pts = [pts[1], pts[2], znew]
        vals = [vals[1], vals[2], fnew]
    raise FitError(
        f"Muller's method did not converge in {max_iterations} iterations (last iterate "
        f"{pts[2]:.6g}); the pole search is ill-conditioned: smooth the data or move the start"
    )


def _checked(f, z):
    value = complex(f(z))
    if not np.isfinite(value):
        raise FitError(
            f"the function searched by Muller's method is not finite at {z:.6g}; "
            "the interpolant broke down there (check the data for NaN or repeated frequencies)"
        )
    return value


def _muller_step(pts, vals, spread):
    (x0, x1, x2), (f0, f1, f2) = pts, vals
    h1, h2 = x1 - x0, x2 - x1
    d1, d2 = (f1 - f0) / h1, (f2 - f1) / h2
    a = (d2 - d1) / (h2 + h1)
    b = a * h2 + d2
    disc = np.sqrt(b * b - 4.0 * f2 * a)
    den = b + disc if abs(b + disc) >= abs(b - disc) else b - disc
    if den == 0.0:
        # Flat parabola: no root information, so nudge instead of dividing by zero.
        return complex(spread * 1e-3, 0.0)
    return -2.0 * f2 / den
