"""Bulirsch–Stoer rational interpolation of complex data, as the paper uses it (Section rf).

The interpolant through ``(x_i, y_i), ..., (x_{i+m}, y_{i+m})`` is the diagonal rational
function of Eq. (RF), built with the Stoer–Bulirsch recurrence (Numerical Recipes §3.4)

    R_{i..i+m} = R_{i+1..i+m} + (R_{i+1..i+m} - R_{i..i+m-1}) /
                 [ (x - x_i)/(x - x_{i+m}) * (1 - (R_{i+1..i+m} - R_{i..i+m-1})
                                                 / (R_{i+1..i+m} - R_{i+1..i+m-1})) - 1 ]

with ``R_i = y_i`` and ``R_{i+1..i} = 0``.  (The paper prints the correction term only; the
leading ``R_{i+1..i+m}`` and the ``- 1`` are part of the standard recurrence.)  The
recurrence is carried in the differences ``C`` and ``D`` between tableau columns, in
complex arithmetic, and evaluated at complex ``x`` off the real axis, which is what the
pole search needs.

Where it breaks down and what guards it
---------------------------------------
* 0/0 in the recurrence: when the data make two tableau entries equal (a data value of
  zero next to an exact degeneracy) the denominator ``D`` and the numerator vanish
  together.  As in Numerical Recipes, every ``D`` starts as ``y_i`` plus a tiny number
  (``1e-25`` times the data scale), which turns the rare 0/0 into a finite answer.
* A true pole at the evaluation point makes a denominator exactly zero; the value there
  (like any non-finite tableau result) is returned as complex infinity (``1/M_RF = 0`` is then
  an exact root for Muller's method).
* Noise: the interpolant passes *through* every node, so data noise is reproduced, and
  continued into the complex plane it is amplified roughly like the Lebesgue constant of
  the node set, which grows quickly with the number of nodes.  Through all 2981 points of
  a noisy spectrum the interpolant grows spurious pole–zero pairs (Froissart doublets)
  next to the real axis; that is why :func:`nearest_nodes` selects a small window.
"""

from __future__ import annotations

import numpy as np

from effmass.analysis.errors import InvalidSpectrumError

_TINY = 1.0e-25


def rational_interpolate(x_nodes, y_nodes, z):
    """Evaluate the diagonal rational interpolant of ``(x_nodes, y_nodes)`` at ``z``.

    Implements the Bulirsch–Stoer recurrence of the paper's Section rf (Eq. RF).

    Parameters
    ----------
    x_nodes : array_like of float or complex, shape (n,)
        Distinct abscissae (here angular frequencies in rad/s on the real axis).
    y_nodes : array_like of complex, shape (n,)
        Values at the nodes (here the effective mass in kg).
    z : array_like of complex
        Evaluation points, any shape (complex frequencies in rad/s).

    Returns
    -------
    value : ndarray of complex
        ``R(z)``, the shape of ``z``; complex infinity where ``z`` sits on a pole.
    error : ndarray of float
        Magnitude of the last tableau correction, an estimate of the interpolation error
        (zero where ``z`` coincides with a node).
    """
    xa = np.asarray(x_nodes, dtype=complex).ravel()
    ya = np.asarray(y_nodes, dtype=complex).ravel()
    if xa.size != ya.size or xa.size == 0:
        raise InvalidSpectrumError(
            f"rational interpolation needs as many values as nodes (got {xa.size} nodes and "
            f"{ya.size} values); pass two arrays of the same non-zero length"
        )
    if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
        raise InvalidSpectrumError(
            "rational interpolation got NaN or infinite nodes or values; remove or repair "
            "those points before the fit"
        )
    if np.unique(xa).size != xa.size:
        raise InvalidSpectrumError(
            "rational interpolation got repeated nodes; each frequency must appear once"
        )
    zz = np.asarray(z, dtype=complex)
    shape = zz.shape
    zf = zz.ravel()
    n = xa.size

    dist = np.abs(zf[None, :] - xa[:, None])
    nearest = np.argmin(dist, axis=0)
    cols = np.arange(zf.size)
    on_node = dist[nearest, cols] == 0.0

    tiny = _TINY * max(float(np.max(np.abs(ya))), 1.0)
    c = np.repeat(ya[:, None], zf.size, axis=1)
    d = c + tiny
    y = ya[nearest].copy()
    dy = np.zeros(zf.size, dtype=complex)
    # Walk the tableau along the path nearest the centre (Numerical Recipes), which keeps
    # the corrections small; the apex does not depend on the path.
    ns = nearest - 1
    with np.errstate(divide="ignore", invalid="ignore"):
        for m in range(1, n):
            w = c[1 : n - m + 1] - d[: n - m]
            h = xa[m:n, None] - zf[None, :]
            t = (xa[: n - m, None] - zf[None, :]) * d[: n - m] / h
            dd = t - c[1 : n - m + 1]
            dd = w / dd
            d = c[1 : n - m + 1] * dd
            c = t * dd
            take_c = 2 * (ns + 1) < (n - m)
            rows = n - m
            pick_c = c[np.clip(ns + 1, 0, rows - 1), cols]
            pick_d = d[np.clip(ns, 0, rows - 1), cols]
            dy = np.where(take_c, pick_c, pick_d)
            ns = np.where(take_c, ns, ns - 1)
            y = y + dy
    # A zero denominator (a pole at z, or a degeneracy the tiny guard did not catch)
    # leaves inf/nan in the tableau; both are reported as a pole.
    y = np.where(np.isfinite(y), y, complex(np.inf, 0.0))
    y = np.where(on_node, ya[nearest], y)
    err = np.where(on_node, 0.0, np.abs(dy))
    return y.reshape(shape), err.reshape(shape)


def nearest_nodes(x, centre, count=None, stride=1):
    """Indices of the nodes that enter an evaluation near ``centre``.

    The rule (documented for the reference method): take every ``stride``-th point of the
    grid, on a lattice that contains the point nearest to ``Re(centre)``, and keep the
    ``count`` of them nearest to ``Re(centre)``.  ``count=None`` keeps all points (with
    ``stride=1`` all 2981 of a standard reflected spectrum).

    Parameters
    ----------
    x : array_like of float, shape (n,)
        Sorted real node positions (rad/s).
    centre : complex or float
        Where the interpolant will be evaluated (only its real part matters).
    count : int or None
        Number of nodes to keep; ``None`` for all of the strided lattice.
    stride : int
        Keep every ``stride``-th node, so that ``count`` nodes span ``count*stride`` grid
        steps (a resonance several hundred hertz wide needs a wide window).

    Returns
    -------
    ndarray of int
        Sorted indices into ``x``.
    """
    xs = np.asarray(x, dtype=float).ravel()
    if stride < 1:
        raise InvalidSpectrumError(f"node stride must be a positive integer, got {stride}")
    anchor = int(np.argmin(np.abs(xs - np.real(centre))))
    lattice = np.arange(anchor % stride, xs.size, stride)
    if count is None or count >= lattice.size:
        return lattice
    if count < 2:
        raise InvalidSpectrumError(f"a rational interpolant needs at least 2 nodes, got {count}")
    order = np.argsort(np.abs(xs[lattice] - np.real(centre)), kind="stable")
    return np.sort(lattice[order[:count]])
