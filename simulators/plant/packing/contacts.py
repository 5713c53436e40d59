"""Contacts of spheres with each other and with the cup, and the Hertz enthalpy under the cap.

Half-displacement convention of the paper (Eq. n): between two grains the normal deformation
is half the overlap, ``x_ij = (2R - |x_i - x_j|) / 2``, and ``F_n = (2/3) k_n R^(1/2) x^(3/2)``
(the standard Hertz law of two equal spheres). A grain against a rigid wall takes the whole
deformation: ``x = R - distance to the wall`` in the same law, which is Hertz's sphere-on-plane
contact. Energies ``(8/15) k_n R^(1/2) x^(5/2)`` (grain pair) and ``(4/15) k_n R^(1/2) x^(5/2)``
(wall) integrate those forces over the centre distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

WALLS = ("side", "base", "cap")


@dataclass(frozen=True, eq=False)
class Contacts:
    """The contacts of a packing (SI).

    ``pairs`` (n_c, 2) grain indices with ``normals`` from the first grain to the second and
    ``overlaps`` the half-overlaps ``x_ij``; ``wall_grain`` (n_w,) with ``wall_normals`` from
    the grain's centre towards the wall, ``wall_overlaps`` the full deformation and
    ``wall_kind`` an index into ``WALLS``.
    """

    pairs: np.ndarray
    normals: np.ndarray
    overlaps: np.ndarray
    wall_grain: np.ndarray
    wall_normals: np.ndarray
    wall_overlaps: np.ndarray
    wall_kind: np.ndarray

    def counts(self, n_grains: int) -> np.ndarray:
        """Number of contacts of each grain."""
        return (np.bincount(self.pairs.ravel(), minlength=n_grains)
                + np.bincount(self.wall_grain, minlength=n_grains))

    def restricted(self, keep: np.ndarray) -> Contacts:
        """The contacts among the grains where ``keep`` is true, grains renumbered in order."""
        new = np.cumsum(keep) - 1
        p = keep[self.pairs].all(axis=1)
        w = keep[self.wall_grain]
        return Contacts(new[self.pairs[p]], self.normals[p], self.overlaps[p], new[self.wall_grain[w]],
                        self.wall_normals[w], self.wall_overlaps[w], self.wall_kind[w])

    def scaled(self, factor: float) -> Contacts:
        """Every overlap times ``factor`` on the same network (an affine compression)."""
        return Contacts(self.pairs, self.normals, self.overlaps * factor, self.wall_grain,
                        self.wall_normals, self.wall_overlaps * factor, self.wall_kind)


def find_contacts(positions, radius, cup_radius, cap_height) -> Contacts:
    """All overlapping grain pairs and grain-wall contacts of a packing.

    Parameters
    ----------
    positions : ndarray (N, 3)
        Sphere centres, m.
    radius, cup_radius, cap_height : float
        Sphere radius, cup inner radius, cap height above the base, m.

    Returns
    -------
    Contacts
    """
    x = np.asarray(positions, dtype=float)
    pairs = cKDTree(x).query_pairs(2.0 * radius, output_type="ndarray")
    d = x[pairs[:, 1]] - x[pairs[:, 0]]
    dist = np.linalg.norm(d, axis=1)
    over = 0.5 * (2.0 * radius - dist)
    keep = over > 0.0
    pairs, d, dist, over = pairs[keep], d[keep], dist[keep], over[keep]
    grains, normals, overlaps, kinds = [], [], [], []
    r = np.hypot(x[:, 0], x[:, 1])
    side = np.flatnonzero(r + radius > cup_radius)
    n_side = np.zeros((side.size, 3))
    n_side[:, :2] = x[side, :2] / r[side, None]
    base = np.flatnonzero(x[:, 2] < radius)
    cap = np.flatnonzero(x[:, 2] + radius > cap_height)
    for k, (idx, nrm, ov) in enumerate((
            (side, n_side, r[side] + radius - cup_radius),
            (base, np.tile([0.0, 0.0, -1.0], (base.size, 1)), radius - x[base, 2]),
            (cap, np.tile([0.0, 0.0, 1.0], (cap.size, 1)), x[cap, 2] + radius - cap_height))):
        grains.append(idx)
        normals.append(nrm)
        overlaps.append(ov)
        kinds.append(np.full(idx.size, k))
    return Contacts(pairs.astype(np.intp), d / dist[:, None], over, np.concatenate(grains).astype(np.intp),
                    np.concatenate(normals), np.concatenate(overlaps), np.concatenate(kinds))


def cap_force(contacts: Contacts, k_n: float, radius: float) -> float:
    """Total normal force of the grains on the cap, N (paper Eq. n, sphere on plane)."""
    ov = contacts.wall_overlaps[contacts.wall_kind == WALLS.index("cap")]
    return float(np.sum(2.0 / 3.0 * k_n * np.sqrt(radius) * ov**1.5))


class ReducedEnthalpy:
    """Hertz enthalpy ``U + sigma A h`` in reduced units, and its gradient, for a minimiser.

    Lengths in grain radii, energies in ``k_n R^3``, stress in ``k_n``. The variables are the
    N centres and the cap height, flattened: ``y = (x_1, y_1, z_1, ..., h)``. A Verlet list of
    pairs within ``2 + skin`` radii is rebuilt whenever a grain has moved by more than half the
    skin since the last build, so every evaluation is exact.
    """

    def __init__(self, n: int, cup_radius: float, pressure: float, cap_height: float, skin: float = 0.3):
        self.n = n
        self.h_ref = cap_height     # the work term is counted from here: fewer digits lost
        self.rc = cup_radius
        self.p = pressure
        self.area = np.pi * cup_radius**2
        self.skin = skin
        self._ref = None
        self._pairs = None
        self.evaluations = 0

    def _pair_list(self, x):
        if self._ref is None or _moved_beyond(x, self._ref, (0.5 * self.skin) ** 2):
            self._pairs = cKDTree(x).query_pairs(2.0 + self.skin, output_type="ndarray")
            self._ref = x.copy()
        return self._pairs

    def _overlaps(self, x):
        """Half-overlaps, separations ``x_i - x_j``, distances and indices of touching pairs."""
        pairs = self._pair_list(x)
        d = x[pairs[:, 0]] - x[pairs[:, 1]]
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        ov = 0.5 * (2.0 - dist)
        on = ov > 0.0
        return ov[on], d[on], dist[on], pairs[on, 0], pairs[on, 1]

    def __call__(self, y):
        """Enthalpy and gradient at ``y`` (reduced units)."""
        self.evaluations += 1
        x = y[:-1].reshape(self.n, 3)
        grad = np.empty_like(y)
        energy = _enthalpy(x, float(y[-1]), self._pair_list(x), self.rc, self.p * self.area, self.h_ref,
                           grad)
        return energy, grad

    def relax(self, y, v, state, inv_mass, tolerance, dt_max, max_steps):
        """FIRE steps (``compress.fire``) in compiled code until the largest force component
        is below ``tolerance`` or ``max_steps`` are spent; ``y`` and ``v`` move in place,
        ``state`` holds ``[dt, alpha, steps with positive power]``. Returns (converged, steps)."""
        n, done = self.n, 0
        grad = np.empty_like(y)
        while True:
            x = y[:-1].reshape(n, 3)
            status, steps = _fire_steps(y, v, state, inv_mass, self._pair_list(x), self._ref,
                                        (0.5 * self.skin) ** 2, self.rc, self.p * self.area, self.h_ref,
                                        tolerance, dt_max, max_steps - done, grad)
            done += steps
            self.evaluations += steps
            if status != _STALE_PAIRS:
                return status == _CONVERGED, done

    def hessian(self, y):
        """The enthalpy's Hessian at ``y`` (reduced units), sparse (3N+1)^2.

        Pair blocks ``U'' n n + (U'/r) (I - n n)`` with ``U'' = x^(1/2) / 2`` and the prestress
        term's ``U' = -(2/3) x^(3/2)`` (negative: a loaded contact is softer sideways, which
        makes a grain held by too few contacts unstable); walls ``delta^(1/2)`` along the normal
        plus the side wall's curvature term; the cap couples the grain's ``z`` and the cap
        height.
        """
        n = self.n
        x = y[:-1].reshape(n, 3)
        h = y[-1]
        ov, d, dist, pi, pj = self._overlaps(x)
        nn = d / dist[:, None]
        outer = nn[:, :, None] * nn[:, None, :]
        side = (-2.0 / 3.0 * ov**1.5 / dist)[:, None, None] * (np.eye(3) - outer)
        blocks = (0.5 * np.sqrt(ov))[:, None, None] * outer + side
        rows, cols, vals = [], [], []
        k3 = np.arange(3)
        for a, b, sign in ((pi, pi, 1.0), (pj, pj, 1.0), (pi, pj, -1.0), (pj, pi, -1.0)):
            rows.append((3 * a[:, None, None] + k3[None, :, None]).repeat(3, axis=2).ravel())
            cols.append((3 * b[:, None, None] + k3[None, None, :]).repeat(3, axis=1).ravel())
            vals.append(sign * blocks.ravel())
        r = np.hypot(x[:, 0], x[:, 1])
        s = np.flatnonzero(r + 1.0 > self.rc)
        dl = r[s] + 1.0 - self.rc
        e = x[s, :2] / r[s, None]
        ee = e[:, :, None] * e[:, None, :]
        sb = np.sqrt(dl)[:, None, None] * ee + (2.0 / 3.0 * dl**1.5 / r[s])[:, None, None] * (np.eye(2) - ee)
        k2 = np.arange(2)
        rows.append((3 * s[:, None, None] + k2[None, :, None]).repeat(2, axis=2).ravel())
        cols.append((3 * s[:, None, None] + k2[None, None, :]).repeat(2, axis=1).ravel())
        vals.append(sb.ravel())
        b = np.flatnonzero(x[:, 2] < 1.0)
        rows.append(3 * b + 2)
        cols.append(3 * b + 2)
        vals.append(np.sqrt(1.0 - x[b, 2]))
        c = np.flatnonzero(x[:, 2] + 1.0 > h)
        kc = np.sqrt(x[c, 2] + 1.0 - h)
        hi = np.full(c.size, 3 * n)
        for ra, ca, v in ((3 * c + 2, 3 * c + 2, kc), (hi, hi, kc), (3 * c + 2, hi, -kc), (hi, 3 * c + 2, -kc)):
            rows.append(ra)
            cols.append(ca)
            vals.append(v)
        m = 3 * n + 1
        return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                 shape=(m, m))


# One evaluation is a few microseconds of arithmetic per contact; in numpy the ~40 array passes
# and their temporaries cost 0.7 ms at N = 1000, and the minimisers take thousands of them.
@numba.njit(cache=True)
def _enthalpy(x, h, pairs, rc, force, h_ref, grad):  # pragma: no cover - compiled
    """Reduced Hertz enthalpy at centres ``x`` (n, 3) and cap height ``h``; gradient into
    ``grad`` (3n + 1,). ``pairs``: candidate pairs; ``force``: ``p A``, the cap's load."""
    n = x.shape[0]
    grad[:] = 0.0
    energy = 0.0
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        d0, d1, d2 = x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2]
        dist2 = d0 * d0 + d1 * d1 + d2 * d2
        if dist2 >= 4.0:
            continue
        dist = math.sqrt(dist2)
        ov = 0.5 * (2.0 - dist)
        root = math.sqrt(ov)
        energy += 8.0 / 15.0 * ov * ov * root
        f = 2.0 / 3.0 * ov * root / dist          # the force on i is f (x_i - x_j)
        grad[3 * i] -= f * d0
        grad[3 * i + 1] -= f * d1
        grad[3 * i + 2] -= f * d2
        grad[3 * j] += f * d0
        grad[3 * j + 1] += f * d1
        grad[3 * j + 2] += f * d2
    on_cap = 0.0
    for i in range(n):
        r = math.hypot(x[i, 0], x[i, 1])
        ov = r + 1.0 - rc
        if ov > 0.0:
            root = math.sqrt(ov)
            energy += 4.0 / 15.0 * ov * ov * root
            f = 2.0 / 3.0 * ov * root / r
            grad[3 * i] += f * x[i, 0]
            grad[3 * i + 1] += f * x[i, 1]
        ov = 1.0 - x[i, 2]
        if ov > 0.0:
            root = math.sqrt(ov)
            energy += 4.0 / 15.0 * ov * ov * root
            grad[3 * i + 2] -= 2.0 / 3.0 * ov * root
        ov = x[i, 2] + 1.0 - h
        if ov > 0.0:
            root = math.sqrt(ov)
            energy += 4.0 / 15.0 * ov * ov * root
            grad[3 * i + 2] += 2.0 / 3.0 * ov * root
            on_cap += 2.0 / 3.0 * ov * root
    grad[3 * n] = force - on_cap
    return energy + force * (h - h_ref)


@numba.njit(cache=True)
def _moved_beyond(x, ref, limit2):  # pragma: no cover - compiled
    """Whether a centre of ``x`` lies farther than ``sqrt(limit2)`` from its place in ``ref``."""
    for i in range(x.shape[0]):
        d0, d1, d2 = x[i, 0] - ref[i, 0], x[i, 1] - ref[i, 1], x[i, 2] - ref[i, 2]
        if d0 * d0 + d1 * d1 + d2 * d2 > limit2:
            return True
    return False


_CONVERGED, _STALE_PAIRS, _OUT_OF_STEPS = 0, 1, 2


@numba.njit(cache=True)
def _fire_steps(y, v, state, inv_mass, pairs, ref, limit2, rc, force, h_ref, tolerance, dt_max,
                max_steps, grad):  # pragma: no cover - compiled
    """FIRE (Bitzek et al. 2006) on the enthalpy until converged, out of steps, or a centre
    has left the pair list's reach (``ref``, ``limit2``); see ``ReducedEnthalpy.relax``."""
    n = (y.size - 1) // 3
    x = y[:-1].reshape(n, 3)
    dt, alpha, n_pos = state[0], state[1], state[2]
    steps = 0
    status = _OUT_OF_STEPS
    while steps < max_steps:
        _enthalpy(x, y[-1], pairs, rc, force, h_ref, grad)
        steps += 1
        fmax, power, fnorm, vnorm = 0.0, 0.0, 0.0, 0.0
        for k in range(y.size):
            fk = -grad[k]
            fmax = max(fmax, abs(fk))
            power += fk * v[k]
            fnorm += fk * fk
            vnorm += v[k] * v[k]
        if fmax < tolerance:
            status = _CONVERGED
            break
        if power > 0.0:
            mix = alpha * math.sqrt(vnorm / fnorm)
            for k in range(y.size):
                v[k] = (1.0 - alpha) * v[k] - mix * grad[k]
            n_pos += 1
            if n_pos > 5:
                dt = min(1.1 * dt, dt_max)
                alpha *= 0.99
        else:
            v[:] = 0.0
            alpha, n_pos = 0.1, 0
            dt *= 0.5
        # semi-implicit Euler: v from the current force, then positions
        for k in range(y.size):
            v[k] -= dt * grad[k] * inv_mass[k]
            y[k] += dt * v[k]
        if _moved_beyond(x, ref, limit2):
            status = _STALE_PAIRS
            break
    state[0], state[1], state[2] = dt, alpha, n_pos
    return status, steps
