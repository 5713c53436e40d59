"""Contacts of spheres with each other and with the cup, and the Hertz enthalpy under the cap.

Half-displacement convention of the paper (Eq. n): between two grains the normal deformation
is half the overlap, ``x_ij = (2R - |x_i - x_j|) / 2``, and ``F_n = (2/3) k_n R^(1/2) x^(3/2)``
(the standard Hertz law of two equal spheres). A grain against a rigid wall takes the whole
deformation: ``x = R - distance to the wall`` in the same law, which is Hertz's sphere-on-plane
contact. Energies ``(8/15) k_n R^(1/2) x^(5/2)`` (grain pair) and ``(4/15) k_n R^(1/2) x^(5/2)``
(wall) integrate those forces over the centre distance.
"""

from __future__ import annotations

from dataclasses import dataclass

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
        if self._ref is None or np.max(np.sum((x - self._ref) ** 2, axis=1)) > (0.5 * self.skin) ** 2:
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
        h = y[-1]
        g = np.zeros_like(x)
        ov, d, dist, pi, pj = self._overlaps(x)
        energy = np.sum(8.0 / 15.0 * ov**2.5)
        f = (2.0 / 3.0 * ov**1.5 / dist)[:, None] * d     # force on the first grain
        for k in range(3):
            g[:, k] += (np.bincount(pj, f[:, k], self.n) - np.bincount(pi, f[:, k], self.n))
        r = np.hypot(x[:, 0], x[:, 1])
        s = np.flatnonzero(r + 1.0 > self.rc)
        ov = r[s] + 1.0 - self.rc
        energy += np.sum(4.0 / 15.0 * ov**2.5)
        g[s, :2] += (2.0 / 3.0 * ov**1.5 / r[s])[:, None] * x[s, :2]
        b = np.flatnonzero(x[:, 2] < 1.0)
        ov = 1.0 - x[b, 2]
        energy += np.sum(4.0 / 15.0 * ov**2.5)
        g[b, 2] -= 2.0 / 3.0 * ov**1.5
        c = np.flatnonzero(x[:, 2] + 1.0 > h)
        ov = x[c, 2] + 1.0 - h
        energy += np.sum(4.0 / 15.0 * ov**2.5)
        fc = 2.0 / 3.0 * ov**1.5
        g[c, 2] += fc
        energy += self.p * self.area * (h - self.h_ref)
        gh = self.p * self.area - np.sum(fc)
        return energy, np.concatenate([g.ravel(), [gh]])

    def hessian(self, y):
        """The positive part of the enthalpy's Hessian at ``y`` (reduced units), sparse (3N+1)^2.

        Pair blocks ``U'' n n`` with ``U'' = x^(1/2) / 2`` (the exact Hessian's negative
        prestress term ``(U'/r)(I - n n)``, ``U' = -(2/3) x^(3/2)``, is dropped so that a
        Newton step always descends); walls ``delta^(1/2)`` along the normal plus the side
        wall's curvature term; the cap couples the grain's ``z`` and the cap height.
        """
        n = self.n
        x = y[:-1].reshape(n, 3)
        h = y[-1]
        ov, d, dist, pi, pj = self._overlaps(x)
        nn = d / dist[:, None]
        outer = nn[:, :, None] * nn[:, None, :]
        blocks = (0.5 * np.sqrt(ov))[:, None, None] * outer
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
