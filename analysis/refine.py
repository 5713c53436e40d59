"""Weighted nonlinear least squares of poles and residues against a prepared spectrum.

The model is the mirrored pole expansion (paper Eq. pd) plus an optional real constant
``c0`` (the in-band value of modes far above the band, ``-2 sum Re(A/p)``). The mirror
symmetry is in the parametrisation: each parameter set ``(omega_n, A_n)`` is one pair, so
the fit runs on the positive frequencies and ``M(0) = M0`` only (the reflected half repeats
the same data).

The residual is ``r = sqrt(2) (d - m) / sigma`` split into real and imaginary parts, so that
with complex noise ``E|n|^2 = sigma^2`` each component has unit variance and
``cov = (J^T J)^-1`` with ``J`` the Jacobian of ``r`` (Gauss-Markov; the Fisher information
of the same model, see ``analysis.crb``).

The residues and ``c0`` enter linearly, so the minimisation is over the poles only
(variable projection, Golub & Pereyra 1973, with Kaufman's Jacobian), by Levenberg-Marquardt
steps; this converges in a handful of iterations where a joint fit of all parameters needs
tens.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dpocon, dpotrf, dpotri, dpotrs

from effmass.analysis.errors import DegenerateModelError, FitError
from effmass.analysis.kernels import pole_rows, residue_rows

CHI2_TOL = 0.02
"""Decrease of chi^2 (in units of the noise variance) that ends the refinement. Gauss-Newton
converges linearly on noisy data; what is left then moves the parameters by ~0.1 std."""

MAX_CONDITION = 1e13
"""Largest condition number of ``J^T J`` accepted for a covariance (beyond: degenerate model)."""


def mode_jacobian(omega, poles, residues):
    """Derivatives of ``M(omega)`` (paper Eq. pd, mirrored) with respect to each pole pair.

    Parameters
    ----------
    omega : ndarray of float
        Angular frequencies, rad/s, shape (m,).
    poles, residues : ndarray of complex
        ``omega_n`` (rad/s) and ``A_n`` (kg rad/s), shape (n,).

    Returns
    -------
    ndarray of complex, shape (m, 4 n)
        Columns ``dM/dRe(omega_n), dM/dIm(omega_n), dM/dRe(A_n), dM/dIm(A_n)`` per pair, with
        ``dM/dRe p = A/(w-p)^2 + A*/(w+p*)^2``, ``dM/dIm p = i [A/(w-p)^2 - A*/(w+p*)^2]``,
        ``dM/dRe A = 1/(w-p) - 1/(w+p*)``, ``dM/dIm A = i [1/(w-p) + 1/(w+p*)]``.
    """
    w = np.asarray(omega, dtype=float)[:, None]
    p = np.asarray(poles, dtype=complex)[None, :]
    a = np.asarray(residues, dtype=complex)[None, :]
    g = 1.0 / (w - p)
    h = 1.0 / (w + np.conj(p))
    ag = a * (g * g)
    ah = np.conj(a) * (h * h)
    jac = np.empty((w.shape[0], p.shape[1], 4), dtype=complex)
    jac[..., 0] = ag + ah
    jac[..., 1] = 1j * (ag - ah)
    jac[..., 2] = g - h
    jac[..., 3] = 1j * (g + h)
    return jac.reshape(w.shape[0], -1)


def _weighted(prepared):
    """Grid of the fit (positive half, then 0 when M0 is known), its data and real weights."""
    w = prepared.omega_pos
    d = prepared.mass_pos
    wt = np.sqrt(2.0) / prepared.sigma_pos
    if prepared.static_mass_kg is None:
        return w, d, wt, False
    return (
        np.append(w, 0.0),
        np.append(d, prepared.static_mass_kg),
        np.append(wt, np.sqrt(2.0) / prepared.sigma_zero),
        True,
    )


def _stack(z, weights, has_zero):
    """Real residual vector: weighted real parts, then imaginary parts (none at omega = 0)."""
    zw = z * (weights if z.ndim == 1 else weights[:, None])
    imag = zw[:-1].imag if has_zero else zw.imag
    return np.concatenate([zw.real, imag])


def physical_jacobian(prepared, poles, residues, constant):
    """Jacobian of the weighted residual w.r.t. ``(Re p, Im p, Re A, Im A)*n [, c0]``.

    Parameters
    ----------
    prepared : analysis.prepare.Prepared
        Grid and noise.
    poles, residues : ndarray of complex
        Point of evaluation (rad/s, kg rad/s).
    constant : bool
        Whether the real constant is a parameter (last column).

    Returns
    -------
    ndarray of float, shape (2 m [- 1], 4 n [+ 1])
        ``d r / d theta`` with ``r = sqrt(2) (d - M) / sigma`` stacked (real, imaginary); the
        columns are those of :func:`mode_jacobian`, built by ``analysis.kernels``.
    """
    return _Problem(prepared, constant).jacobian(np.asarray(poles, dtype=complex).ravel(),
                                                 np.asarray(residues, dtype=complex).ravel())


def covariance_from_jacobian(jac, scale=1.0):
    """``scale^2 (J^T J)^-1`` of a Jacobian ``jac`` (m, k) of the unit-variance residual:
    :func:`covariance_from_fisher` of ``J^T J``, with its parameters and errors."""
    return covariance_from_fisher(jac.T @ jac, scale)


def covariance_from_fisher(fisher, scale=1.0):
    """``scale^2 F^-1`` of a Fisher matrix ``F = J^T J``, through the Cholesky factor of ``F``
    scaled to unit diagonal, whose condition number is estimated (LAPACK ``dpocon``).

    Parameters
    ----------
    fisher : ndarray of float, shape (k, k)
        ``J^T J`` of the unit-variance residual vector.
    scale : float
        Noise scale factor (1 when the weights are the true noise).

    Returns
    -------
    ndarray of float, shape (k, k)

    Raises
    ------
    FitError
        A parameter without influence, or two parameters with the same one (degenerate model:
        estimated condition above ``MAX_CONDITION``).
    """
    if fisher.shape[0] == 0:
        return np.zeros((0, 0))
    norms = np.sqrt(np.diag(fisher))
    if np.any(norms == 0) or not np.all(np.isfinite(fisher)):
        raise FitError("a fitted parameter has no influence on the data (degenerate model); drop that pole")
    scaled = fisher / np.outer(norms, norms)
    factor, info = dpotrf(scaled, lower=False, clean=True)
    rcond = dpocon(factor, np.max(np.sum(np.abs(scaled), axis=0)))[0] if info == 0 else 0.0
    if not rcond * MAX_CONDITION >= 1.0:
        raise FitError(
            f"the pole model is degenerate (condition {1.0 / max(rcond, 1e-300):.2g} of "
            "J^T J): two poles describe the same feature; fewer poles are needed"
        )
    inv = dpotri(factor, lower=False)[0]
    inv = np.triu(inv) + np.triu(inv, 1).T
    return scale**2 * inv / np.outer(norms, norms)


class _Problem:
    """The weighted data and the linear basis of the residues for given poles.

    Matrices are held transposed, one row per parameter (``*_t``), as ``analysis.kernels``
    builds them.
    """

    def __init__(self, prepared, constant):
        self.w, d, self.wt, self.has_zero = _weighted(prepared)
        self.y = _stack(d, self.wt, self.has_zero)
        self.constant = constant
        self.rows = self.y.size

    def basis_t(self, poles):
        """Weighted real rows of ``Re A_n``, ``Im A_n`` (and ``c0``): ``M = basis_t.T @ beta``."""
        out = residue_rows(self.w, self.wt, poles, self.rows, extra=int(self.constant))
        if self.constant:
            m = self.w.size
            out[-1, :m] = self.wt
            out[-1, m:] = 0.0
        return out

    def project(self, poles):
        """Linear coefficients, residual, and what ``normal_equations`` needs.

        Normal equations of ``B`` with its columns scaled to unit norm (the condition of
        ``B^T B`` checked), which for the few tens of columns here is several times faster
        than a QR of ``B``; the scaling is applied to the Gram matrix, not to ``B``.
        """
        basis_t = self.basis_t(poles)
        gram = basis_t @ basis_t.T
        norms = np.sqrt(np.diag(gram))
        if not np.all(np.isfinite(norms)) or np.any(norms == 0):
            raise FitError("a pole left the data's reach (no influence on the band); fewer poles are needed")
        factor, info = dpotrf(gram / np.outer(norms, norms), lower=False, clean=False)
        if info != 0:
            raise FitError("two poles coincide; fewer poles are needed")
        diag = np.diag(factor)
        if diag.min() ** 2 <= diag.max() ** 2 / MAX_CONDITION:
            raise FitError("two poles coincide or nearly; fewer poles are needed")
        beta = dpotrs(factor, (basis_t @ self.y) / norms)[0] / norms
        return beta, self.y - beta @ basis_t, (basis_t, factor, norms)

    @staticmethod
    def normal_equations(projection, rows_t, residual):
        """``J J^T`` and ``J r`` of ``J = rows_t (I - P)``, the rows with their least-squares
        projection on the basis removed, without forming ``J``.

        ``J J^T = D D^T - (B D^T)^T G^-1 (B D^T)`` with ``G = B B^T``, and ``J r = D r`` since
        the residual of the projection is orthogonal to the basis: two products over the
        grid instead of three.
        """
        basis_t, factor, norms = projection
        cross = basis_t @ rows_t.T
        coef = dpotrs(factor, cross / norms[:, None])[0] / norms[:, None]
        return rows_t @ rows_t.T - cross.T @ coef, rows_t @ residual

    def unpack(self, poles, beta):
        n = poles.size
        residues = beta[: 2 * n : 2] + 1j * beta[1 : 2 * n : 2]
        return residues, float(beta[2 * n]) if self.constant else 0.0

    def pole_rows(self, poles, residues):
        """Weighted rows of ``dM/dRe p_n``, ``dM/dIm p_n`` at fixed residues (interleaved)."""
        return pole_rows(self.w, self.wt, poles, residues, self.rows)

    def jacobian(self, poles, residues):
        """:func:`physical_jacobian` on this problem's grid and weights."""
        basis_t = self.basis_t(poles)
        n = poles.size
        d_t = self.pole_rows(poles, residues)
        jac_t = np.empty((4 * n + int(self.constant), self.rows))
        jac_t[0 : 4 * n : 4], jac_t[1 : 4 * n : 4] = d_t[0::2], d_t[1::2]
        jac_t[2 : 4 * n : 4], jac_t[3 : 4 * n : 4] = basis_t[0 : 2 * n : 2], basis_t[1 : 2 * n : 2]
        if self.constant:
            jac_t[-1] = basis_t[-1]
        return np.negative(jac_t, out=jac_t).T


def degenerate_pole(prepared, poles, constant=False):
    """Index of the pole most involved in the model's degeneracy.

    The right singular vector of the column-normalised Jacobian with the smallest singular
    value (the least eigenvector of its ``J^T J``) is the parameter combination the data
    cannot see; the pole whose four parameters carry most of it is the one to drop. Residues are
    the linear least-squares ones for the given poles; if even those cannot be solved (coinciding
    poles), the pole nearest another.

    Parameters
    ----------
    prepared : analysis.prepare.Prepared
        The data.
    poles : array_like of complex
        Poles, rad/s (at least two).
    constant : bool
        Whether a real constant is part of the model.

    Returns
    -------
    int
    """
    p = np.asarray(poles, dtype=complex).ravel()
    problem = _Problem(prepared, constant)
    try:
        beta, _, _ = problem.project(p)
    except FitError:
        gaps = np.abs(p[:, None] - p[None, :]) + np.diag(np.full(p.size, np.inf))
        return int(np.argmin(gaps.min(axis=1)))
    residues, _ = problem.unpack(p, beta)
    jac = problem.jacobian(p, residues)
    fisher = jac.T @ jac
    norms = np.sqrt(np.diag(fisher))
    norms[norms == 0] = 1.0
    # The eigenvector of the scaled J^T J with the least eigenvalue: only which pole carries
    # it matters, which squaring the condition does not blur, and it is far cheaper than an
    # SVD of J (docs/bench/notes.md).
    null = np.linalg.eigh(fisher / np.outer(norms, norms))[1][:, 0]
    share = np.sum(null[: 4 * p.size].reshape(p.size, 4) ** 2, axis=1)
    return int(np.argmax(share))


@dataclass(frozen=True)
class Refined:
    """Outcome of :func:`refine`.

    Attributes
    ----------
    poles, residues : ndarray of complex
        Fitted pairs (rad/s, kg rad/s), in the input order.
    constant : float
        Fitted real constant ``c0`` in kg (0 when not fitted).
    covariance : ndarray of float
        Covariance of ``(Re p, Im p, Re A, Im A)*n [, c0]`` in absolute units.
    chi2 : float
        Sum of squared weighted residuals (with the prepared ``sigma``).
    dof : int
        Real residuals minus parameters.
    noise_scale : float
        ``sqrt(chi2/dof)`` when the noise is estimated, else 1; multiplies ``sigma``.
    noise_known : bool
        Whether ``sigma`` is the data's given noise (else relative weights).
    n_iterations : int
        Levenberg-Marquardt iterations used.
    """

    poles: np.ndarray
    residues: np.ndarray
    constant: float
    covariance: np.ndarray
    chi2: float
    dof: int
    noise_scale: float
    noise_known: bool
    n_iterations: int

    @property
    def n_params(self):
        """Number of real parameters fitted."""
        return self.covariance.shape[0]


def refine(prepared, poles, *, constant=False, max_iter=30):
    """Weighted nonlinear least squares of poles, residues and a constant (variable projection).

    Minimises ``sum_k 2 |d_k - M(omega_k)|^2 / sigma_k^2`` over the positive frequencies and
    the point ``M(0) = M0``, with ``M`` the mirrored expansion (paper Eq. pd) plus ``c0``. The
    residues are eliminated linearly; the poles take Levenberg-Marquardt steps (Kaufman's
    Jacobian ``-(I - P) dM/dp``), never crossing into the upper half plane.

    Parameters
    ----------
    prepared : analysis.prepare.Prepared
        The data.
    poles : array_like of complex
        Starting poles (rad/s, ``Im < 0``).
    constant : bool
        Whether a real constant ``c0`` is fitted with them.
    max_iter : int
        Bound on the iterations.

    Returns
    -------
    Refined

    Raises
    ------
    DegenerateModelError
        The refinement converged to a degenerate model (carrying where it converged).
    FitError
        Coinciding poles.
    """
    p = np.asarray(poles, dtype=complex).ravel().copy()
    if p.size == 0 or np.any(p.imag >= 0) or not np.all(np.isfinite(p)):
        raise FitError("refine() needs at least one finite damped starting pole (Im < 0)")
    problem = _Problem(prepared, constant)
    beta, r, proj = problem.project(p)
    cost = float(r @ r)
    lam, grow = 1e-3, 2.0
    iterations = 0
    for iterations in range(1, max_iter + 1):  # noqa: B007 (the count is reported after the loop)
        residues, _ = problem.unpack(p, beta)
        jtj, grad = problem.normal_equations(proj, problem.pole_rows(p, residues), r)
        # Scaled to unit columns (Marquardt's scaling), applied to the products.
        scale = np.sqrt(np.maximum(np.diag(jtj), 0.0))
        scale[scale == 0] = 1.0
        jtj /= np.outer(scale, scale)
        grad /= scale
        improved = False
        while lam < 1e8:
            try:
                scaled_step = np.linalg.solve(jtj + lam * np.diag(np.diag(jtj)), grad)
            except np.linalg.LinAlgError:
                scaled_step = np.full(grad.size, np.nan)
            step = scaled_step / scale
            trial = p + step[0::2] + 1j * step[1::2]
            if np.all(trial.imag < 0):
                try:
                    t_beta, t_r, t_proj = problem.project(trial)
                except FitError:
                    t_r = None
                if t_r is not None and float(t_r @ t_r) < cost:
                    improved = True
                    break
            lam *= grow
            grow *= 2.0
        if not improved:
            break
        decrease = cost - float(t_r @ t_r)
        # Damping as Nielsen (1999): shrink it as far as the linear model predicted the
        # decrease well, never below a third. Dividing by 10 after every success would make
        # each iteration of a long valley pay a rejected undamped step.
        predicted = float(scaled_step @ (2.0 * grad - jtj @ scaled_step))
        rho = decrease / predicted if predicted > 0 else 0.0
        lam = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), 1e-7)
        grow = 2.0
        p, beta, r, proj, cost = trial, t_beta, t_r, t_proj, float(t_r @ t_r)
        if decrease <= CHI2_TOL * cost / max(r.size - 4 * p.size, 1):
            break
    residues, c0 = problem.unpack(p, beta)
    # A pair whose pole drifted to Re < 0 is the same pair written from its mirror image.
    flip = p.real < 0
    p = np.where(flip, -np.conj(p), p)
    residues = np.where(flip, -np.conj(residues), residues)
    dof = max(r.size - 4 * p.size - int(constant), 1)
    noise_scale = 1.0 if prepared.noise_known else float(np.sqrt(cost / dof))
    try:
        cov = covariance_from_jacobian(problem.jacobian(p, residues), noise_scale)
    except FitError as exc:
        raise DegenerateModelError(str(exc), p) from None
    return Refined(
        poles=p, residues=residues, constant=c0, covariance=cov, chi2=cost, dof=dof,
        noise_scale=noise_scale, noise_known=prepared.noise_known, n_iterations=iterations,
    )
