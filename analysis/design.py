"""Optimal experiment design for a stepped sine: where to measure next, and for how long.

The fitted pole model (paper Eq. pd) says how much each further point would tell about the
poles. For complex Gaussian noise ``E|n|^2 = sigma^2`` on ``M(omega_k)`` the Fisher
information of the real parameters ``theta = (Re p_n, Im p_n, Re A_n, Im A_n)_n`` is

    F = sum_k r_k^T r_k,    r_k = (sqrt(2) / sigma_k) [Re g_k ; Im g_k],
    g_k = dM(omega_k)/dtheta                                    (analysis.refine.mode_jacobian)

(the same ``J^T J`` as ``analysis.crb``), and the predicted covariance is ``C = F^-1``. The
design minimises

    Phi = sum_n w_n u_n^T C u_n,    u_n = d|p_n|/dtheta / |p_n| = (Re p_n, Im p_n) / |p_n|^2,

the weighted relative variances of the pole magnitudes (``w = 1`` for ``omega*``, a smaller
``secondary_weight`` for the other in-band modes). A candidate point adds the rows ``R``
(2 x P); by the matrix inversion lemma

    C' = C - C R^T S^-1 R C,   S = I_2 + R C R^T,
    Phi - Phi' = sum_n w_n (R C u_n)^T S^-1 (R C u_n),

so every candidate's gain is a 2 x 2 solve. The record length sets the noise: a record of
``T`` seconds has ``sigma^2 = nu(f) / T`` with the noise density ``nu`` measured at the
points already taken (``nu_k = sigma_k^2 T_k``), so ``m`` measure cycles at ``f`` give
``sigma^2 = nu f / m``. Points are chosen greedily by gain per second of sweep (their cost
from the instrument timing, given by the caller), each choice updating ``C``.

The fit's own std of ``omega*`` is usually larger than this prediction: ``analysis.poles``
adds the model-order error (how far ``omega*`` moves across nested models, the structure
of small unresolved modes, ``_order_spread``). :func:`design_stage` therefore calibrates the
prediction on the fit: with ``kappa = max(1, s_fit / s_pred)`` at the measured points the
prediction is ``kappa^2 C`` (the excess is taken to fall with information like noise does:
denser, longer records near the pole resolve the structure that blurs it; the benchmark,
docs/bench/modes.md, checks what it buys).

All functions are pure; the results are immutable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.analysis.errors import AnalysisError, FitError
from effmass.analysis.refine import covariance_from_fisher, mode_jacobian
from effmass.analysis.result import PARAMS_PER_POLE

SECONDARY_WEIGHT = 0.05
"""Weight of each secondary in-band mode's relative variance against ``omega*``'s."""


@dataclass(frozen=True)
class PoleModel:
    """The poles a design is made for (all of them free parameters).

    Attributes
    ----------
    poles, residues : ndarray of complex
        Every pair of the fitted model, modes and background (rad/s, kg rad/s).
    weights : ndarray of float
        Weight of each pole's relative variance of ``|p_n|`` in the objective (0: nuisance).
    star_index : int
        Index of ``omega*`` in ``poles``.
    """

    poles: np.ndarray
    residues: np.ndarray
    weights: np.ndarray
    star_index: int


def pole_model(fit, band_hz, secondary_weight=SECONDARY_WEIGHT) -> PoleModel:
    """The design model of a :class:`~analysis.result.PoleFit`: its modes (``omega*`` weight 1,
    the other resonant modes inside ``band_hz`` ``secondary_weight``) and its background
    terms (weight 0, free: they blur the modes when the data do not pin them)."""
    modes = np.asarray(fit.poles, complex)
    background = np.asarray(fit.background_poles, complex)
    poles = np.concatenate([modes, background])
    residues = np.concatenate([np.asarray(fit.residues, complex),
                               np.asarray(fit.background_residues, complex)])
    lo, hi = (2 * np.pi * float(b) for b in band_hz)
    resonant = (poles.real >= 2 * np.abs(poles.imag)) & (poles.real >= lo) & (poles.real <= hi)
    weights = np.where(resonant, float(secondary_weight), 0.0)
    weights[: modes.size][fit.star_index] = 1.0
    weights[modes.size:] = 0.0
    return PoleModel(poles, residues, weights, int(fit.star_index))


def information_rows(model: PoleModel, omega, sigma) -> np.ndarray:
    """Rows ``r_k`` of the Fisher information of points at ``omega`` (rad/s) with complex
    noise ``sigma`` (kg): shape ``(m, 2, P)``, ``r_k = sqrt(2)/sigma_k [Re g_k; Im g_k]``."""
    g = mode_jacobian(np.asarray(omega, float), model.poles, model.residues)
    scale = (np.sqrt(2.0) / np.asarray(sigma, float))[:, None]
    return np.stack([g.real * scale, g.imag * scale], axis=1)


def _targets(model: PoleModel) -> np.ndarray:
    """``sqrt(w_n) u_n`` as columns, shape (P, n_weighted)."""
    idx = np.flatnonzero(model.weights > 0)
    u = np.zeros((PARAMS_PER_POLE * model.poles.size, idx.size))
    for j, n in enumerate(idx):
        p = model.poles[n]
        u[PARAMS_PER_POLE * n: PARAMS_PER_POLE * n + 2, j] = (
            np.sqrt(model.weights[n]) * np.array([p.real, p.imag]) / abs(p) ** 2)
    return u


def predicted_covariance(model: PoleModel, omega, sigma, static_mass_sigma=None,
                         prior_rel=None) -> np.ndarray:
    """``C = F^-1`` for points at ``omega`` (rad/s) with noise ``sigma`` (kg), plus the real
    point ``M(0) = M0`` with noise ``static_mass_sigma`` when given (as ``analysis.prepare``).

    ``prior_rel`` adds a vague prior: each pole's and residue's real and imaginary part known
    to within ``prior_rel`` times the pole's (residue's) magnitude, independently (the
    information ``1 / (prior_rel |p|)^2`` on the diagonal). It keeps ``C`` finite where the
    points alone leave a pole undetermined (a band whose lines cannot be used), so a design
    can start from there; the points dominate wherever they determine the model.

    Raises
    ------
    AnalysisError
        The points do not determine the model (singular information).
    """
    rows = information_rows(model, omega, sigma).reshape(-1, PARAMS_PER_POLE * model.poles.size)
    fisher = rows.T @ rows
    if static_mass_sigma is not None:
        zero = information_rows(model, [0.0], [static_mass_sigma])[0, 0]
        fisher += np.outer(zero, zero)
    if prior_rel is not None:
        size = np.repeat(np.column_stack([np.abs(model.poles), np.abs(model.residues)]), 2,
                         axis=1).ravel()
        fisher += np.diag(1.0 / (float(prior_rel) * size) ** 2)
    try:
        return covariance_from_fisher(fisher)
    except FitError:
        raise AnalysisError("the measured points do not determine the pole model; measure "
                            "more points before designing") from None


def relative_std(model: PoleModel, covariance: np.ndarray, index: int) -> float:
    """Predicted ``std(|p_index|) / |p_index|`` from a covariance of the model's parameters."""
    p = model.poles[index]
    i = PARAMS_PER_POLE * index
    u = np.array([p.real, p.imag]) / abs(p) ** 2
    return float(np.sqrt(max(u @ covariance[i:i + 2, i:i + 2] @ u, 0.0)))


def noise_density(f_hz, sigma, record_s, window=5):
    """Noise density ``nu_k = sigma_k^2 T_k`` (kg^2 s) at measured points, smoothed by a
    running median over ``window`` neighbours in frequency (an outlier of one point does not
    steer the design). Returns ``(f_sorted, nu_sorted)``."""
    f = np.asarray(f_hz, float)
    nu = np.asarray(sigma, float) ** 2 * np.asarray(record_s, float)
    order = np.argsort(f)
    f, nu = f[order], nu[order]
    half = window // 2
    smooth = np.array([np.median(nu[max(0, k - half): k + half + 1]) for k in range(nu.size)])
    return f, smooth


def noise_at(f_hz, measured_f_hz, measured_nu):
    """Noise density at ``f_hz``, interpolated in log-log from the measured one (constant
    beyond the ends)."""
    return np.exp(np.interp(np.log(np.asarray(f_hz, float)), np.log(measured_f_hz),
                            np.log(measured_nu)))


@dataclass(frozen=True)
class Design:
    """The points chosen for the next stage.

    Attributes
    ----------
    f_hz : ndarray of float
        Chosen frequencies, ascending, Hz.
    measure_cycles : float
        Measure cycles of every chosen point.
    cost_s : float
        Predicted sweep time of the chosen points, s.
    rel_std_before, rel_std_after : float
        Predicted ``std|omega*| / |omega*|`` with the points measured so far and with the
        chosen ones added.
    objective_before, objective_after : float
        ``Phi`` (module docstring) before and after.
    """

    f_hz: np.ndarray
    measure_cycles: float
    cost_s: float
    rel_std_before: float
    rel_std_after: float
    objective_before: float
    objective_after: float


def greedy_points(model: PoleModel, covariance, candidate_rows, costs, *, budget_s,
                  target_rel_std=0.0):
    """Greedy choice of points by objective gain per second (module docstring).

    Parameters
    ----------
    model : PoleModel
    covariance : ndarray, shape (P, P)
        ``C`` of the points measured so far.
    candidate_rows : ndarray, shape (m, 2, P)
        Information rows of each candidate at its planned record length.
    costs : ndarray, shape (m,)
        Sweep time of each candidate, s (positive).
    budget_s : float
        Most time the chosen points may take, s.
    target_rel_std : float
        Stop once the predicted relative std of ``|omega*|`` is at or below it.

    Returns
    -------
    (ndarray of int, ndarray, float)
        Chosen candidate indices (in order of choice), the updated covariance and their cost.
    """
    cov = np.array(covariance, float)
    rows = np.asarray(candidate_rows, float)
    costs = np.asarray(costs, float)
    targets = _targets(model)
    free = np.ones(rows.shape[0], bool)
    chosen, spent = [], 0.0
    eye = np.eye(2)
    rc = np.einsum("kip,pq->kiq", rows, cov)                      # R C, kept up to date
    while np.any(free):
        if relative_std(model, cov, model.star_index) <= target_rel_std:
            break
        s = eye + np.einsum("kiq,kjq->kij", rc, rows)              # I + R C R^T
        v = rc @ targets                                           # R C u  (k, 2, n)
        gain = np.einsum("kin,kin->k", v, np.linalg.solve(s, v))
        ratio = np.where(free & (spent + costs <= budget_s), gain / costs, -np.inf)
        k = int(np.argmax(ratio))
        if not np.isfinite(ratio[k]) or gain[k] <= 0:
            break
        a = rc[k].copy()
        s_inv_a = np.linalg.solve(s[k], a)
        cov = cov - a.T @ s_inv_a
        rc -= np.einsum("kip,jp->kij", rows, a) @ s_inv_a           # R C' = R C - R a^T S^-1 a
        free[k] = False
        chosen.append(k)
        spent += float(costs[k])
    return np.array(chosen, int), cov, spent


def objective(model: PoleModel, covariance) -> float:
    """``Phi = sum_n w_n u_n^T C u_n`` (module docstring)."""
    u = _targets(model)
    return float(np.trace(u.T @ covariance @ u))


def design_stage(model: PoleModel, measured_f_hz, measured_sigma, measured_record_s,
                 candidates_hz, cost_of, *, cycle_options, budget_s, target_rel_std,
                 static_mass_sigma=None, achieved_rel_std=None, noise=None,
                 prior_rel=None) -> Design:
    """The next stage of an adaptive stepped sine: frequencies and one dwell.

    For each measure-cycle option ``m`` the candidates' rows are those of records of ``m``
    cycles (noise from :func:`noise_density` of the measured points), the greedy choice
    (:func:`greedy_points`) runs within ``budget_s``; the option with the largest objective
    gain per second wins (or, if several reach the target, the cheapest of those).

    Parameters
    ----------
    model : PoleModel
    measured_f_hz, measured_sigma, measured_record_s : array_like
        The points measured so far: frequency (Hz), complex noise std of M (kg) and record
        length (s).
    candidates_hz : array_like
        Frequencies that may be measured next (Hz, not yet measured).
    cost_of : callable
        ``cost_of(f_hz, measure_cycles) -> ndarray`` sweep time of each point, s.
    cycle_options : sequence of float
        Measure cycles the stage may use.
    budget_s : float
        Most time the stage may take, s.
    target_rel_std : float
        Predicted relative std of ``|omega*|`` at which to stop.
    static_mass_sigma : float, optional
        Noise of the ``M(0) = M0`` point, kg (None: no such point).
    achieved_rel_std : float, optional
        The fit's own ``std|omega*| / |omega*|``: the prediction is scaled to it (module
        docstring); None: the Fisher prediction as it is.
    noise : (f_hz, sigma, record_s), optional
        Points whose noise density (:func:`noise_density`) predicts the candidates' when the
        measured points were taken otherwise (a multisine's lines, their noise converted to
        a stepped sine's); None: the measured points'.
    prior_rel : float, optional
        The vague prior of :func:`predicted_covariance` (None: none).

    Returns
    -------
    Design

    Raises
    ------
    AnalysisError
        No candidates, no cycle option, or a model the measured points do not determine.
    """
    cand = np.asarray(candidates_hz, float)
    if cand.size == 0 or not len(cycle_options):
        raise AnalysisError("no candidate frequencies or measure-cycle options to design with")
    w = 2 * np.pi * np.asarray(measured_f_hz, float)
    cov0 = predicted_covariance(model, w, measured_sigma, static_mass_sigma, prior_rel)
    kappa = 1.0
    if achieved_rel_std is not None and np.isfinite(achieved_rel_std):
        kappa = max(1.0, float(achieved_rel_std) / relative_std(model, cov0, model.star_index))
    cov0 = kappa**2 * cov0
    phi0 = objective(model, cov0)
    rel0 = relative_std(model, cov0, model.star_index)
    nu_f, nu = noise_density(*(noise or (measured_f_hz, measured_sigma, measured_record_s)))
    density = noise_at(cand, nu_f, nu)
    # Rows of one-cycle records, with the calibrated noise kappa^2 sigma^2.
    unit = information_rows(model, 2 * np.pi * cand, kappa * np.sqrt(density * cand))
    best = None
    for m in cycle_options:
        costs = np.asarray(cost_of(cand, float(m)), float)
        idx, cov, spent = greedy_points(model, cov0, unit * np.sqrt(float(m)), costs,
                                        budget_s=budget_s, target_rel_std=target_rel_std)
        if idx.size == 0:
            continue
        rel = relative_std(model, cov, model.star_index)
        phi = objective(model, cov)
        reached = rel <= target_rel_std
        score = (reached, -spent if reached else (phi0 - phi) / spent)
        if best is None or score > best[0]:
            best = (score, Design(np.sort(cand[idx]), float(m), spent, rel0, rel, phi0, phi))
    if best is None:
        return Design(np.zeros(0), float(cycle_options[0]), 0.0, rel0, rel0, phi0, phi0)
    return best[1]
