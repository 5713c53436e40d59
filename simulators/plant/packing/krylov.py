"""M(omega) of a packing from a shift-invert Lanczos run started from ``b`` (Gauss quadrature).

``M(omega) = M0 + omega^2 b^T H(omega)^-1 b`` is the quadratic form ``b_hat^T f(A) b_hat`` of
``A = K_hat^-1`` (``K_hat = M^-1/2 K M^-1/2``, ``b_hat = M^1/2 1_z``) with
``f(nu) = (1 - i omega tau) / ((1 - i omega tau) - omega^2 nu)``. ``k`` Lanczos steps on ``A``
from ``b_hat`` give the tridiagonal ``T_k`` whose eigenpairs are the nodes ``nu_j`` and weights
``M0 s_1j^2`` of the Gauss rule for that form: the model ``M_k(omega) = sum_j w_j lambda_j
(1 - i omega tau) / (lambda_j (1 - i omega tau) - omega^2)``, ``lambda_j = 1 / nu_j``, is itself a
sum of damped modes (poles by ``modes.pole_pairs``), has ``M_k(0) = sum w_j = M0`` exactly, and
its low nodes converge to the packing's modes in the band while the high ones lump the rest of
the spectrum where ``f`` is smooth. Steps are added until ``M_k`` stops changing on the band.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh_tridiagonal
from scipy.sparse.linalg import splu

from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.packing.dynamics import LinearSystem
from effmass.simulators.plant.packing.modes import Modes, modal_effective_mass, scaled_stiffness

CHECK_EVERY = 8


@dataclass(frozen=True, eq=False)
class KrylovModel:
    """The Gauss-quadrature model of M(omega): nodes as modes (``modes``) and its run."""

    modes: Modes
    steps: int
    change: float
    bound: np.ndarray

    def band(self, f_top_hz: float) -> Modes:
        """The nodes up to ``f_top_hz``: the packing's modes there, each within ``bound``.

        A node with a small bound is an eigenvalue of ``K phi = lambda M phi`` to that relative
        accuracy (Bauer-Fike: ``|delta nu| <= beta_k |s_kj|`` for ``nu = 1/lambda``); nodes in
        the band converge first (shift-invert about 0), those that show in M fully.
        """
        m = self.modes
        keep = m.lam <= (2.0 * np.pi * f_top_hz) ** 2
        return Modes(m.lam[keep], m.weight[keep], m.tau_s)

    def effective_mass(self, omega) -> np.ndarray:
        """``M_k(omega)``, kg, at angular frequencies ``omega`` (rad/s)."""
        m = self.modes
        return modal_effective_mass(omega, m.lam, m.weight, m.tau_s)

    def poles_residues(self):
        """Poles (rad/s) and residues (kg rad/s) of the model, ``pole_expansion`` convention."""
        return self.modes.poles_residues()


def krylov_model(system: LinearSystem, f_max_hz: float = 20e3, tolerance: float = 1e-14,
                 max_steps: int = 400) -> KrylovModel:
    """Run Lanczos on ``K_hat^-1`` from ``b_hat`` until ``M_k`` converges on ``[0, f_max]``.

    Parameters
    ----------
    system : LinearSystem
    f_max_hz : float
        Top of the band where ``M_k`` must converge (the check grid is 4000 points on it).
    tolerance : float
        Stop when ``M_k`` moved by less than ``tolerance * max |M_k|`` over the last 8 steps
        (full re-orthogonalisation keeps the Lanczos basis orthonormal to rounding).
    max_steps : int
        Give up (PlantParameterError) after this many steps.

    Returns
    -------
    KrylovModel
    """
    # K_hat is symmetric positive definite: no pivoting, the symmetric ordering kept (SuperLU's
    # symmetric mode factors 2.8x and solves 1.7x faster at N = 1000, with the same fill).
    lu = splu(scaled_stiffness(system), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    b = np.sqrt(system.mass) * system.rigid_z
    m0 = float(b @ b)
    n = b.size
    steps_max = min(max_steps, n)
    basis = np.empty((steps_max, n))
    alpha, beta = [], []
    v = b / np.sqrt(m0)
    omega = np.linspace(0.0, 2.0 * np.pi * f_max_hz, 4000)
    previous = None
    change = np.inf
    for j in range(steps_max):
        basis[j] = v
        w = lu.solve(v)
        alpha.append(float(v @ w))
        for _ in range(2):
            w -= basis[: j + 1].T @ (basis[: j + 1] @ w)
        bj = float(np.linalg.norm(w))
        breakdown = bj <= 1e-13 * abs(alpha[-1])      # an invariant subspace: the rule is exact
        if breakdown or (j + 1) % CHECK_EVERY == 0:
            model = _model(alpha, beta, m0, system.tau_s, bj)
            if breakdown:
                return KrylovModel(model.modes, j + 1, 0.0, model.bound)
            mk = model.effective_mass(omega)
            if previous is not None:
                change = float(np.max(np.abs(mk - previous)) / np.max(np.abs(mk)))
                if change < tolerance:
                    return KrylovModel(model.modes, j + 1, change, model.bound)
            previous = mk
        beta.append(bj)
        v = w / bj
    raise PlantParameterError(f"Lanczos did not converge in {steps_max} steps (last change {change:.2g}); "
                              "raise max_steps")


def _model(alpha, beta, m0, tau_s, beta_next) -> KrylovModel:
    nu, s = eigh_tridiagonal(np.array(alpha), np.array(beta[: len(alpha) - 1]))
    if nu[0] <= 0.0:
        raise PlantParameterError("the packing's stiffness is not positive definite (a floppy mode)")
    order = np.argsort(-nu)               # ascending lambda = 1 / nu
    lam = 1.0 / nu[order]
    weight = m0 * s[0, order] ** 2
    bound = beta_next * np.abs(s[-1, order]) / nu[order]
    return KrylovModel(Modes(lam, weight, tau_s), len(alpha), np.inf, bound)
