"""Compiled kernels of the pole model: the weighted basis of the residues and the pole
derivatives, one pass over the grid each.

The fits spend their time building these matrices (a few thousand grid points by a few
tens of poles) dozens of times per spectrum; in numpy each of the ~25 elementwise steps is
a pass over memory, and the whole costs several times what one fused loop does
(docs/bench/notes.md). The matrices are returned
transposed, one row per parameter, in the stacked layout of ``analysis.refine._stack``:
the weighted real parts of the model at every grid point, then the weighted imaginary
parts at the first ``rows - m`` points (``M(0)`` is real and comes last in the grid).

With ``g = 1/(w - p) = x1 + i y1`` and ``h = 1/(w + p*) = x2 + i y2`` (paper Eq. pd,
mirrored), the residue columns are ``dM/dRe A = g - h``, ``dM/dIm A = i (g + h)`` and the
pole columns ``dM/dRe p = A g^2 + A* h^2``, ``dM/dIm p = i (A g^2 - A* h^2)``.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _entry(w, a, c, ar, ai, derivative):  # pragma: no cover - compiled
    """Real and imaginary parts of the two rows of one pole at one frequency."""
    wm, wp = w - a, w + a
    u1 = 1.0 / (wm * wm + c * c)
    u2 = 1.0 / (wp * wp + c * c)
    x1, x2, y1, y2 = wm * u1, wp * u2, c * u1, c * u2
    if not derivative:
        return x1 - x2, -(y1 + y2), y1 - y2, x1 + x2
    g_re, g_im = x1 * x1 - y1 * y1, 2.0 * x1 * y1
    h_re, h_im = x2 * x2 - y2 * y2, 2.0 * x2 * y2
    s_re, d_re = g_re + h_re, g_re - h_re
    s_im, d_im = g_im + h_im, g_im - h_im
    return ar * s_re - ai * d_im, -(ar * d_im + ai * s_re), ar * s_im + ai * d_re, ar * d_re - ai * s_im


@numba.njit(cache=True)
def _rows(w, wt, pr, pi, ar, ai, rows, derivative, out):  # pragma: no cover - compiled
    """Residue rows (``derivative`` false, ``ar``/``ai`` unused) or pole rows into ``out``."""
    m = w.size
    im_rows = rows - m
    for k in range(pr.size):
        # Branch-free inner loops (the points with an imaginary row, then the rest), so that
        # they vectorise.
        for j in range(im_rows):
            re0, re1, im0, im1 = _entry(w[j], pr[k], pi[k], ar[k], ai[k], derivative)
            out[2 * k, j] = re0 * wt[j]
            out[2 * k + 1, j] = re1 * wt[j]
            out[2 * k, m + j] = im0 * wt[j]
            out[2 * k + 1, m + j] = im1 * wt[j]
        for j in range(im_rows, m):
            re0, re1, im0, im1 = _entry(w[j], pr[k], pi[k], ar[k], ai[k], derivative)
            out[2 * k, j] = re0 * wt[j]
            out[2 * k + 1, j] = re1 * wt[j]


def residue_rows(w, wt, poles, rows, extra=0):
    """Weighted stacked rows of ``dM/dRe A_n``, ``dM/dIm A_n`` (interleaved per pole).

    Parameters
    ----------
    w, wt : ndarray of float, shape (m,)
        Grid (rad/s) and weights of its points.
    poles : ndarray of complex, shape (n,)
        Poles, rad/s.
    rows : int
        Length of the stacked vector (``m`` real parts, then ``rows - m`` imaginary parts).
    extra : int
        Rows left for the caller after the ``2 n`` (uninitialised).

    Returns
    -------
    ndarray of float, shape (2 n + extra, rows)
    """
    out = np.empty((2 * poles.size + extra, rows))
    pr, pi = np.ascontiguousarray(poles.real), np.ascontiguousarray(poles.imag)
    _rows(w, wt, pr, pi, pr, pi, rows, False, out)
    return out


def pole_rows(w, wt, poles, residues, rows):
    """Weighted stacked rows of ``dM/dRe p_n``, ``dM/dIm p_n`` at fixed residues (interleaved).

    Parameters
    ----------
    w, wt : ndarray of float, shape (m,)
        Grid (rad/s) and weights of its points.
    poles, residues : ndarray of complex, shape (n,)
        Poles (rad/s) and residues (kg rad/s).
    rows : int
        Length of the stacked vector.

    Returns
    -------
    ndarray of float, shape (2 n, rows)
    """
    out = np.empty((2 * poles.size, rows))
    _rows(w, wt, np.ascontiguousarray(poles.real), np.ascontiguousarray(poles.imag),
          np.ascontiguousarray(residues.real), np.ascontiguousarray(residues.imag), rows, True, out)
    return out
