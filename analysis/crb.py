"""Cramer-Rao bound of the poles and residues of the mirrored pole expansion.

For complex Gaussian noise with ``E|n_k|^2 = sigma_k^2`` the Fisher information of the real
parameters ``theta`` of ``M(omega; theta)`` (paper Eq. pd) is

    J_F = sum_k (2 / sigma_k^2) Re[ conj(dM_k/dtheta) (dM_k/dtheta)^T ] = J^T J,

with ``J`` the Jacobian of the weighted residual used by ``analysis.refine``. The bound is
``cov >= J_F^-1``. Poles not listed as free (the paper's many small remainder modes, the
background) are treated as known: they shift ``M`` but not its derivatives, so they do not
enter ``J_F`` (with all of them free ``J_F`` would be singular).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.analysis.errors import AnalysisError
from effmass.analysis.refine import covariance_from_jacobian, physical_jacobian
from effmass.analysis.result import PARAMS_PER_POLE


@dataclass(frozen=True)
class CramerRao:
    """The bound for one pole set.

    Attributes
    ----------
    covariance : ndarray of float, shape (4 n, 4 n)
        ``J_F^-1`` for ``(Re p, Im p, Re A, Im A)`` per free pole, in the given order.
    pole_std, residue_std : ndarray of complex
        Bounds on the std of ``Re``/``Im`` (real/imaginary part), rad/s and kg rad/s.
    """

    covariance: np.ndarray
    pole_std: np.ndarray
    residue_std: np.ndarray

    def star(self, index):
        """``(pole_std, residue_std)`` of pole ``index`` (complex encoding)."""
        return complex(self.pole_std[index]), complex(self.residue_std[index])


def cramer_rao(prepared, poles, residues, *, constant=False):
    """Cramer-Rao bound for the free poles ``poles`` on the grid and noise of ``prepared``.

    Parameters
    ----------
    prepared : analysis.prepare.Prepared
        Grid (positive frequencies and ``M(0)`` when ``M0`` is known) and noise ``sigma``;
        the spectrum must carry ``mass_std`` (the bound needs the true noise).
    poles, residues : array_like of complex
        True values of the free pairs (rad/s, kg rad/s).
    constant : bool
        Whether a real constant term is also free (it is marginalised out).

    Returns
    -------
    CramerRao

    Raises
    ------
    AnalysisError
        The spectrum has no ``mass_std``.
    """
    if not prepared.noise_known:
        raise AnalysisError("the Cramer-Rao bound needs the noise: give the spectrum a mass_std")
    p = np.asarray(poles, dtype=complex).ravel()
    a = np.asarray(residues, dtype=complex).ravel()
    cov = covariance_from_jacobian(physical_jacobian(prepared, p, a, constant))
    n4 = PARAMS_PER_POLE * p.size
    cov = cov[:n4, :n4]
    sd = np.sqrt(np.diag(cov)).reshape(p.size, PARAMS_PER_POLE)
    return CramerRao(
        covariance=cov,
        pole_std=sd[:, 0] + 1j * sd[:, 1],
        residue_std=sd[:, 2] + 1j * sd[:, 3],
    )
