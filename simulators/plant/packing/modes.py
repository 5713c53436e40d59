"""Normal modes of a packing and the poles and residues they give (paper Eqs. quadNorm, omega).

With ``B = tau K`` the modes of ``K phi = lambda M phi`` (M-orthonormal) decouple the damped
system (Interpretation section): mode ``n`` solves ``-omega^2 - i tau lambda_n omega +
lambda_n = 0``, ``omega_n = -i tau lambda_n / 2 +- sqrt(lambda_n - tau^2 lambda_n^2 / 4)``, and
contributes ``c_n^2 lambda_n (1 - i omega tau) / (lambda_n (1 - i omega tau) - omega^2)`` to
``M(omega)`` with weight ``c_n^2 = (phi_n^T M 1_z)^2`` (the weights add up to ``M0``). ``tau`` is
the SI dashpot time, ``xi / (2 pi)`` for the paper's ``xi`` read in Hz (materials.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy import sparse
from scipy.sparse.linalg import eigsh

from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.packing.dynamics import LinearSystem


def pole_pairs(lam, weight, tau_s):
    """Poles and residues, in ``analysis.model.pole_expansion``'s convention, of modes.

    Parameters
    ----------
    lam : array_like
        Undamped eigenvalues ``lambda_n = omega_n0^2`` (rad^2/s^2, > 0).
    weight : array_like
        Weights ``c_n^2`` (kg).
    tau_s : float
        Dashpot time constant (s).

    Returns
    -------
    (ndarray, ndarray)
        Poles (rad/s, ``Im < 0``) and residues (kg rad/s). An underdamped mode is one mirrored
        pair ``p = w_d - i tau lambda / 2`` with ``A = -c^2 lambda (1 - i p tau) / (2 w_d)``; an
        overdamped one (``tau^2 lambda > 4``) gives its two relaxation poles ``-i mu`` each with
        half its residue (``pole_expansion`` counts a pole on the imaginary axis twice).
    """
    lam = np.asarray(lam, dtype=float)
    w = np.asarray(weight, dtype=float)
    disc = lam - 0.25 * tau_s**2 * lam**2
    under = disc > 0.0
    wd = np.sqrt(disc[under])
    p = wd - 0.5j * tau_s * lam[under]
    a = -w[under] * lam[under] * (1.0 - 1j * p * tau_s) / (2.0 * wd)
    lo, wo = lam[~under], w[~under]
    root = np.sqrt(-disc[~under])
    poles, residues = [p], [a]
    for sign in (1.0, -1.0):
        pk = -1j * (0.5 * tau_s * lo + sign * root)
        other = -1j * (0.5 * tau_s * lo - sign * root)
        poles.append(pk)
        residues.append(-0.5 * wo * lo * (1.0 - 1j * pk * tau_s) / (pk - other))
    return np.concatenate(poles), np.concatenate(residues)


def modal_effective_mass(omega, lam, weight, tau_s):
    """``M(omega) = sum_n c_n^2 lambda_n (1 - i omega tau) / (lambda_n (1 - i omega tau) - omega^2)``, kg."""
    w = np.asarray(omega, dtype=complex)[..., None]
    s = (1.0 - 1j * w * tau_s) * np.asarray(lam, dtype=float)
    return np.sum(np.asarray(weight, dtype=float) * s / (s - w**2), axis=-1)


@dataclass(frozen=True, eq=False)
class Modes:
    """Undamped modes (eigenvalues ``lam`` in rad^2/s^2, ascending) and weights (kg)."""

    lam: np.ndarray
    weight: np.ndarray
    tau_s: float

    def __post_init__(self):
        for a in (self.lam, self.weight):
            a.setflags(write=False)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Undamped frequencies ``sqrt(lambda) / 2 pi``, Hz (paper Eq. omega0: ``|f_n|``)."""
        return np.sqrt(self.lam) / (2.0 * np.pi)

    def poles_residues(self):
        """``pole_pairs`` of these modes."""
        return pole_pairs(self.lam, self.weight, self.tau_s)


def scaled_stiffness(system: LinearSystem) -> sparse.csc_matrix:
    """``M^-1/2 K M^-1/2`` (symmetric; its eigenvalues are the ``lambda_n``)."""
    d = sparse.diags(1.0 / np.sqrt(system.mass))
    return (d @ system.stiffness @ d).tocsc()


def all_modes(system: LinearSystem) -> Modes:
    """Every mode, by a dense symmetric eigensolver (small packings: the tests' reference)."""
    lam, phi = scipy.linalg.eigh(scaled_stiffness(system).toarray())
    c = phi.T @ (np.sqrt(system.mass) * system.rigid_z)
    return Modes(lam, c**2, system.tau_s)


def band_modes(system: LinearSystem, f_max_hz: float, start: int = 40) -> Modes:
    """Every mode with ``f_n0 <= f_max_hz``, by shift-invert Lanczos (ARPACK) about 0.

    The number of modes asked for doubles until the highest one found lies above ``f_max``.
    """
    k_hat = scaled_stiffness(system)
    n = k_hat.shape[0]
    target = (2.0 * np.pi * f_max_hz) ** 2
    k = min(start, n - 2)
    while True:
        # A fixed start vector: ARPACK's random one makes the modes differ run to run in rounding.
        lam, phi = eigsh(k_hat, k=k, sigma=0.0, which="LM", v0=np.ones(n))
        order = np.argsort(lam)
        lam, phi = lam[order], phi[:, order]
        if lam[-1] > target or k >= n - 2:
            break
        k = min(2 * k, n - 2)
    if lam[0] <= 0.0:
        raise PlantParameterError("the packing's stiffness is singular (a floppy mode); remove its rattlers")
    keep = lam <= target
    c = phi[:, keep].T @ (np.sqrt(system.mass) * system.rigid_z)
    return Modes(lam[keep], c**2, system.tau_s)
