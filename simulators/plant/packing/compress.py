"""Packings under the cap: random placement, FIRE for the first compression, L-BFGS after.

The static packing is frictionless (energy minimisation of the Hertz enthalpy, module
``contacts``): the tangential Mindlin springs enter only the linear dynamics, which the
paper linearizes about the static state (Eqs. Hertz, Mindlin); at the measurement's 1 um
amplitude no contact reaches the Coulomb limit. Gravity is left out (the grains' weight,
at most 5 kPa at the base of a tungsten column, is not part of the cap's stress).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize
from scipy.sparse import identity
from scipy.sparse.linalg import spsolve

from effmass.analysis.blas import single_threaded_blas
from effmass.simulators.plant.checks import positive
from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.packing.contacts import Contacts, ReducedEnthalpy, find_contacts
from effmass.simulators.plant.packing.geometry import Packing, PackingSpec

LOOSE_FRACTION = 0.6           # random placement (overlapping) before the first compression
FIRE_TOLERANCE = 1.0           # max force / (sigma pi R^2) where FIRE hands over to L-BFGS
# max force / (sigma pi R^2) of an equilibrium: the enthalpy's rounding stops L-BFGS near 1e-6
LBFGS_TOLERANCE = 1e-5
NEWTON_TOLERANCE = 1e-8        # the same, reached by Newton (the force is exact to rounding)
FIRE_PRESSURE = 1e-4           # sigma / k_n of FIRE's first compression: overlaps ~0.3 % of R
STRESS_STEP = 1.5              # largest stress ratio of one Newton continuation step
MIN_CONTACTS = 4               # fewer: a rattler, removed from the dynamics


class PackingError(PlantParameterError):
    """A packing could not be brought to equilibrium (the minimiser did not converge)."""


def random_placement(spec: PackingSpec) -> tuple[np.ndarray, float]:
    """Uniformly random centres in the cup, overlaps allowed (the start of O'Hern et al.'s protocol).

    Returns centres (N, 3) in grain radii and a cap height in grain radii at which the spheres
    fill the cup at packing fraction 0.6: the first minimisation pushes the overlaps apart.
    """
    rng = np.random.default_rng(spec.seed)
    rc = spec.cup_radius_m / spec.radius_m
    height = spec.n_grains * 4.0 / 3.0 / (LOOSE_FRACTION * rc**2)
    rho = (rc - 1.0) * np.sqrt(rng.random(spec.n_grains))
    phi = 2.0 * np.pi * rng.random(spec.n_grains)
    z = 1.0 + (height - 2.0) * rng.random(spec.n_grains)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z]), height


def fire(fun, y, dt=0.5, dt_max=5.0, tolerance=1e-6, max_steps=200000):
    """FIRE minimiser (Bitzek et al., PRL 97, 170201, 2006) with unit masses.

    Parameters
    ----------
    fun : callable
        ``y -> (energy, gradient)``.
    y : ndarray
        Start.
    dt, dt_max : float
        Initial and largest time step.
    tolerance : float
        Stop when the largest force component is below it.

    Returns
    -------
    (ndarray, int)
        The minimum found and the number of steps.
    """
    v = np.zeros_like(y)
    alpha, n_pos = 0.1, 0
    _, g = fun(y)
    for step in range(1, max_steps + 1):
        f = -g
        if np.max(np.abs(f)) < tolerance:
            return y, step
        power = np.dot(f, v)
        if power > 0.0:
            fn = np.linalg.norm(f)
            v = (1.0 - alpha) * v + alpha * np.linalg.norm(v) * f / fn
            n_pos += 1
            if n_pos > 5:
                dt = min(1.1 * dt, dt_max)
                alpha *= 0.99
        else:
            v[:] = 0.0
            alpha, n_pos = 0.1, 0
            dt *= 0.5
        # semi-implicit Euler: v from the current force, then positions
        v += dt * f
        y = y + dt * v
        _, g = fun(y)
    raise PackingError(f"FIRE did not reach equilibrium in {max_steps} steps")


def lbfgs(fun, y, tolerance, max_iterations=50000, strict=True):
    """scipy's L-BFGS-B to a largest force component below ``tolerance``.

    ``strict``: refuse (PackingError) a result more than 10x above ``tolerance``; otherwise
    return wherever it stopped (a start for Newton).
    """
    res = minimize(fun, y, jac=True, method="L-BFGS-B",
                   options={"maxiter": max_iterations, "maxfun": 2 * max_iterations, "ftol": 0.0,
                            "gtol": tolerance, "maxcor": 10})
    if strict and np.max(np.abs(res.jac)) > 10.0 * tolerance:
        raise PackingError(f"L-BFGS stopped short of equilibrium ({res.message}); "
                           f"largest force {np.max(np.abs(res.jac)):.3g} (reduced units)")
    return res.x, int(res.nfev)


def newton(fun, y, tolerance, max_iterations=60):
    """Newton iterations with the enthalpy's Hessian and a backtracking line search.

    The step solves ``(H + mu I) dy = -g`` with the positive semi-definite Hessian (pairs'
    prestress term dropped, so the step descends; ``mu`` keeps rattlers' empty rows regular),
    halved until the enthalpy decreases or, once the decrease is lost in rounding, until the
    force does.

    Returns
    -------
    (ndarray or None, ndarray, int)
        The equilibrium (largest force component below ``tolerance``) or None if it was not
        reached, the last iterate, and the number of evaluations.
    """
    e, g = fun(y)
    evals = 1
    for _ in range(max_iterations):
        if np.max(np.abs(g)) < tolerance:
            return y, y, evals
        hess = fun.hessian(y)
        mu = 1e-10 * float(np.max(hess.diagonal()))
        step = spsolve((hess + mu * identity(y.size, format="csr")).tocsc(), -g)
        norm = np.linalg.norm(g)
        for _ in range(30):
            et, gt = fun(y + step)
            evals += 1
            rounding = 1e-13 * max(abs(e), abs(et))
            if et < e - rounding or (abs(et - e) <= rounding and np.linalg.norm(gt) < norm):
                break
            step *= 0.5
        else:
            return None, y, evals
        y, e, g = y + step, et, gt
    return None, y, evals


def active_grains(contacts: Contacts, n: int) -> np.ndarray:
    """Load-carrying grains: remove those with fewer than 4 contacts until none is left."""
    active = np.ones(n, dtype=bool)
    while True:
        c = contacts.restricted(active).counts(int(active.sum()))
        drop = c < MIN_CONTACTS
        if not drop.any():
            return active
        idx = np.flatnonzero(active)
        active[idx[drop]] = False
        if not active.any():
            raise PackingError("every grain is a rattler: the packing carries no load")


def _packing(spec, stress_pa, y, iterations) -> Packing:
    r = spec.radius_m
    x = y[:-1].reshape(-1, 3) * r
    h = float(y[-1] * r)
    contacts = find_contacts(x, r, spec.cup_radius_m, h)
    return Packing(spec, float(stress_pa), x, h, active_grains(contacts, len(x)), iterations)


def _reduced(packing: Packing) -> np.ndarray:
    r = packing.spec.radius_m
    return np.concatenate([(packing.positions_m / r).ravel(), [packing.cap_height_m / r]])


def _pressure(spec: PackingSpec, stress_pa: float) -> float:
    return positive(stress_pa, "cap stress", "Pa") / spec.mat.k_n


# L-BFGS-B's vectors are small: BLAS threads only contend (its core ran 25x slower with them here).
@single_threaded_blas()
def prepare(spec: PackingSpec, stress_pa: float) -> Packing:
    """The first compression: random placement, FIRE, L-BFGS, then Newton at ``stress_pa``;
    the rattlers at ``stress_pa`` are taken out of the cup.

    FIRE pushes the overlapping random placement apart under a cap pressing with
    ``1e-4 k_n`` (at the target stress the expanding placement throws the light cap far
    up and FIRE needs ~100x more steps), until the largest force is about a mean contact
    force. L-BFGS then relaxes it at the target stress to 1 % of a mean contact force and
    Newton finishes (``_equilibrium``). Later (higher) stresses follow by ``restress``,
    as the paper's protocol raises the stress.
    """
    x0, h0 = random_placement(spec)
    p = _pressure(spec, stress_pa)
    rc = spec.cup_radius_m / spec.radius_m
    p_fire = max(p, FIRE_PRESSURE)
    y, steps = fire(ReducedEnthalpy(spec.n_grains, rc, p_fire, h0), np.concatenate([x0.ravel(), [h0]]),
                    dt_max=3.0, tolerance=FIRE_TOLERANCE * p_fire * math.pi)
    y, evals = lbfgs(ReducedEnthalpy(spec.n_grains, rc, p, y[-1]), y, 1e-2 * p * math.pi, strict=False)
    y, n = _equilibrium(ReducedEnthalpy(spec.n_grains, rc, p, y[-1]), y, NEWTON_TOLERANCE * p * math.pi)
    found = _packing(spec, stress_pa, y, steps + evals + n)
    if found.n_active == found.n_grains:
        return found
    # Take the rattlers out of the cup: they carry no load, and the sample's M0 (its
    # load-carrying mass) must stay one number over the stress series that starts here.
    y = np.concatenate([(found.positions_m[found.active] / spec.radius_m).ravel(), [y[-1]]])
    fun = ReducedEnthalpy(found.n_active, rc, p, y[-1])
    y, n2 = _equilibrium(fun, y, NEWTON_TOLERANCE * p * math.pi)
    return _packing(spec, stress_pa, y, found.iterations + n2)


def _equilibrium(fun, y, tolerance, max_iterations=60, strict=True):
    """Newton to ``tolerance``; L-BFGS from where it stopped if it does not get there, and
    Newton once more from L-BFGS's end. ``strict=False`` (a continuation's intermediate
    stress) returns the best point reached instead of refusing."""
    found, last, evals = newton(fun, y, tolerance, max_iterations)
    if found is not None:
        return found, evals
    loose = max(tolerance, LBFGS_TOLERANCE * fun.p * math.pi)
    y, n = lbfgs(fun, last, loose, strict=False)
    evals += n
    found, last, n = newton(fun, y, tolerance, 4 * max_iterations)
    evals += n
    if found is not None:
        return found, evals
    if strict and np.max(np.abs(fun(last)[1])) > 10.0 * loose:
        raise PackingError(f"no equilibrium at sigma/k_n = {fun.p:.3g}: Newton and L-BFGS both stalled; "
                           "try another seed or a smaller stress step")
    return last, evals


@single_threaded_blas()
def restress(packing: Packing, stress_pa: float, method: str = "newton") -> Packing:
    """The packing in equilibrium at another cap stress.

    Parameters
    ----------
    packing : Packing
        Start (usually the prepared packing or the previous stress of a series).
    stress_pa : float
        New cap stress, Pa.
    method : {"newton", "lbfgs"}
        ``"lbfgs"``: one scipy L-BFGS minimisation. ``"newton"`` (default): the stress moves
        in steps of at most 1.5x, each one a Newton solve (``newton``), with L-BFGS from
        where it stopped if Newton does not converge. Upward steps of a series take tens of
        evaluations this way against hundreds to thousands for L-BFGS (docs/bench/packing.md).

    Returns
    -------
    Packing
    """
    if method not in ("newton", "lbfgs"):
        raise PlantParameterError(f"restress method {method!r} is neither 'newton' nor 'lbfgs'")
    spec = packing.spec
    p1 = _pressure(spec, stress_pa)
    y = _reduced(packing)
    rc = spec.cup_radius_m / spec.radius_m
    evals = 0
    if method == "newton":
        p0 = packing.stress_pa / spec.mat.k_n
        n_steps = max(1, math.ceil(abs(math.log(p1 / p0)) / math.log(STRESS_STEP)))
        for p in p0 * (p1 / p0) ** (np.arange(1, n_steps + 1) / n_steps):
            last = p == p1
            fun = ReducedEnthalpy(packing.n_grains, rc, p, y[-1])
            tol = (NEWTON_TOLERANCE if last else 1e-2) * p * math.pi
            y, n = _equilibrium(fun, y, tol, strict=last)
            evals += n
        return _packing(spec, stress_pa, y, evals)
    fun = ReducedEnthalpy(packing.n_grains, rc, p1, y[-1])
    y, evals = lbfgs(fun, y, LBFGS_TOLERANCE * p1 * math.pi)
    return _packing(spec, stress_pa, y, evals)
