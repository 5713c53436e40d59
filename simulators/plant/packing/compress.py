"""Packings under the cap: random placement, precompaction, FIRE and Newton at each stress.

The static packing is frictionless (energy minimisation of the Hertz enthalpy, module
``contacts``): the tangential Mindlin springs enter only the linear dynamics, which the
paper linearizes about the static state (Eqs. Hertz, Mindlin); at the measurement's 1 um
amplitude no contact reaches the Coulomb limit. Gravity is left out (the grains' weight,
at most 5 kPa at the base of a tungsten column, is not part of the cap's stress).

Every equilibrium is FIRE (compiled, ``ReducedEnthalpy.relax``) to 1e-6 of a mean contact
force, then Newton on the exact sparse Hessian to 1e-8. A frictionless packing rearranges
when the stress changes (grains held by few contacts lose them): Newton alone crawls through
such a rearrangement, and L-BFGS took 57 000 evaluations and 320 s for one step at N = 1000
without reaching 1e-5 (docs/packing.md); FIRE goes through it as a damped dynamics, and
Newton converges in one or two steps from where FIRE stops.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import identity
from scipy.sparse.linalg import splu

from effmass.analysis.blas import single_threaded_blas
from effmass.simulators.plant.checks import positive
from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.packing.contacts import Contacts, ReducedEnthalpy, find_contacts
from effmass.simulators.plant.packing.geometry import Packing, PackingSpec

LOOSE_FRACTION = 0.6           # random placement (overlapping) before the first compression
# Tolerances: largest force component / (sigma pi R^2), a mean contact force.
# FIRE's precompaction, in stages each started at rest (the grains quenched): at N = 1000 this
# jammed the packing at phi 0.595 (40 kPa) and its first stress step took 17 000 evaluations,
# where one FIRE run to 1e-3 left phi 0.575 and the step rearranged through 178 000.
PRECOMPACT_STAGES = (1.0, 0.1, 1e-2, 1e-3)
FIRE_TOLERANCE = 1e-6          # where FIRE hands over to Newton
NEWTON_TOLERANCE = 1e-8        # an equilibrium (the force is exact to rounding)
# sigma / k_n of the precompaction (23 MPa in tungsten-effective, 3.6x the series' top stress;
# glass 0.85 MPa and steel 6.2 MPa, docs/packing.md):
# a packing first jammed at the target stress of 40 kPa (sigma / k_n ~ 1e-7) stays as loose
# as it fell (phi 0.576 at N = 1000) and collapses by a third of a radius at the next step.
FIRE_PRESSURE = 1e-4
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


def fire(fun, y, dt=0.5, dt_max=5.0, tolerance=1e-6, max_steps=200000, cap_mass=1.0):
    """FIRE minimiser (Bitzek et al., PRL 97, 170201, 2006) with unit grain masses.

    Parameters
    ----------
    fun : ReducedEnthalpy
        The enthalpy (its compiled ``relax`` runs the steps).
    y : ndarray
        Start; its last entry is the cap height.
    dt, dt_max : float
        Initial and largest time step.
    tolerance : float
        Stop when the largest force component is below it.
    cap_mass : float
        Mass of the cap (the last variable). The cap touches a layer of grains, so with unit
        mass it is that many times stiffer than a grain and its oscillation would bound the
        step; a layer's mass keeps its frequency a grain's.

    Returns
    -------
    (ndarray, int)
        The minimum found and the number of steps.
    """
    inv_mass = np.ones_like(y)
    inv_mass[-1] = 1.0 / cap_mass
    y = np.array(y, dtype=float)
    v = np.zeros_like(y)
    converged, steps = fun.relax(y, v, np.array([dt, 0.1, 0.0]), inv_mass, tolerance, dt_max, max_steps)
    if not converged:
        raise PackingError(f"FIRE did not reach equilibrium in {max_steps} steps")
    return y, steps


def newton(fun, y, tolerance, max_iterations=40):
    """Newton iterations on the enthalpy's exact Hessian, kept descending by a Levenberg shift.

    The step solves ``(H + mu I) dy = -g`` (sparse LU); ``mu`` starts at 0 (a floor of 1e-12 of
    the largest diagonal keeps rattlers' empty rows regular), grows tenfold while a step does
    not lower the enthalpy (or, once its decrease is lost in rounding, the force) and shrinks
    after each accepted one: near an equilibrium the steps are Newton's, and where the Hessian
    is indefinite (a grain on the way out of its cage) they turn towards gradient steps.

    Returns
    -------
    (ndarray or None, ndarray, int)
        The equilibrium (largest force component below ``tolerance``) or None if it was not
        reached, the last iterate, and the number of evaluations.
    """
    e, g = fun(y)
    evals, shift = 1, 0.0
    for _ in range(max_iterations):
        if np.max(np.abs(g)) < tolerance:
            return y, y, evals
        hess = fun.hessian(y)
        scale = float(np.max(hess.diagonal()))
        norm = np.linalg.norm(g)
        for _ in range(14):
            mu = max(shift, 1e-12) * scale
            step = splu((hess + mu * identity(y.size, format="csr")).tocsc()).solve(-g)
            et, gt = fun(y + step)
            evals += 1
            rounding = 1e-13 * max(abs(e), abs(et))
            if et < e - rounding or (abs(et - e) <= rounding and np.linalg.norm(gt) < norm):
                break
            shift = max(10.0 * shift, 1e-9)
        else:
            return None, y, evals
        shift = 0.0 if shift < 1e-8 else 0.1 * shift
        y, e, g = y + step, et, gt
    return None, y, evals


def _fire_step(p: float) -> float:
    """FIRE's largest time step at ``sigma / k_n = p``: a Hertz contact's stiffness goes as
    ``p^(1/3)``, its period as ``p^(-1/6)``; 6 at 40 kPa in tungsten-effective."""
    return 6.0 * (p / 1e-7) ** (-1.0 / 6.0)


def _equilibrium(fun, y):
    """FIRE to ``FIRE_TOLERANCE``, then Newton to ``NEWTON_TOLERANCE`` (of a mean contact
    force at ``fun.p``); if Newton stalls, FIRE 100x tighter and Newton again; PackingError
    if that stalls too. Returns (y, evaluations)."""
    mean_force = fun.p * math.pi
    cap_mass = fun.n ** (2.0 / 3.0)
    y, evals = fire(fun, y, dt_max=_fire_step(fun.p), tolerance=FIRE_TOLERANCE * mean_force,
                    cap_mass=cap_mass, max_steps=1_000_000)
    for fire_tolerance in (1e-2 * FIRE_TOLERANCE, None):
        found, last, n = newton(fun, y, NEWTON_TOLERANCE * mean_force)
        evals += n
        if found is not None:
            return found, evals
        if fire_tolerance is not None:
            y, n = fire(fun, last, dt_max=_fire_step(fun.p), tolerance=fire_tolerance * mean_force,
                        cap_mass=cap_mass, max_steps=1_000_000)
            evals += n
    raise PackingError(f"no equilibrium at sigma/k_n = {fun.p:.3g}: Newton stalled after FIRE; "
                       "try another seed")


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


@single_threaded_blas()
def prepare(spec: PackingSpec, stress_pa: float) -> Packing:
    """The first compression: random placement, precompaction, equilibrium at ``stress_pa``;
    the rattlers at ``stress_pa`` are taken out of the cup.

    FIRE pushes the overlapping random placement apart and jams it under a cap pressing with
    ``FIRE_PRESSURE`` (``1e-4 k_n``, above the whole series) to 1e-3 of a mean contact
    force (``PRECOMPACT_STAGES``), as a sample is compacted before it is measured; the cap is then eased to
    ``stress_pa`` (``_equilibrium``: FIRE, Newton). Later stresses follow by ``restress``.
    """
    x0, h0 = random_placement(spec)
    p = _pressure(spec, stress_pa)
    rc = spec.cup_radius_m / spec.radius_m
    p_fire = max(p, FIRE_PRESSURE)
    fun = ReducedEnthalpy(spec.n_grains, rc, p_fire, h0)
    y, steps = np.concatenate([x0.ravel(), [h0]]), 0
    for tolerance in PRECOMPACT_STAGES:
        y, n = fire(fun, y, dt_max=3.0, tolerance=tolerance * p_fire * math.pi,
                    cap_mass=spec.n_grains ** (2.0 / 3.0), max_steps=1_000_000)
        steps += n
    y, n = _equilibrium(ReducedEnthalpy(spec.n_grains, rc, p, y[-1]), y)
    found = _packing(spec, stress_pa, y, steps + n)
    if found.n_active == found.n_grains:
        return found
    # Take the rattlers out of the cup: they carry no load, and the sample's M0 (its
    # load-carrying mass) must stay one number over the stress series that starts here.
    y = np.concatenate([(found.positions_m[found.active] / spec.radius_m).ravel(), [y[-1]]])
    y, n2 = _equilibrium(ReducedEnthalpy(found.n_active, rc, p, y[-1]), y)
    return _packing(spec, stress_pa, y, found.iterations + n2)


@single_threaded_blas()
def restress(packing: Packing, stress_pa: float) -> Packing:
    """The packing in equilibrium at another cap stress, from ``packing`` (``_equilibrium``).

    Parameters
    ----------
    packing : Packing
        Start (the prepared packing or a lower stress of a series).
    stress_pa : float
        New cap stress, Pa.

    Returns
    -------
    Packing
    """
    spec = packing.spec
    p1 = _pressure(spec, stress_pa)
    y = _reduced(packing)
    fun = ReducedEnthalpy(packing.n_grains, spec.cup_radius_m / spec.radius_m, p1, y[-1])
    y, evals = _equilibrium(fun, y)
    return _packing(spec, stress_pa, y, evals)
