"""The linearized dynamics of a packing: paper Eqs. (NewtonEq)-(matrix) with ``B = tau K``.

Degrees of freedom: per load-carrying grain the displacement ``u_i`` and the rotation
``theta_i`` (grain ``i`` owns entries ``6i .. 6i+5``: ux, uy, uz, theta_x, theta_y, theta_z).

Conventions the paper leaves open (docs/packing.md):

* **Half-displacements.** Between two grains the normal deformation is half the change of the
  overlap and the shear ``s`` half the relative tangential displacement of the contact points
  (paper Eqs. n, t). With the relative displacement ``delta = u_j - u_i + R n x (theta_i +
  theta_j)`` of the contact point (``n`` from ``i`` to ``j``) the contact force on ``j`` is
  ``-(1/2) [k^N n n + k^T (I - n n)] delta``: the tensor ``K_ij`` of Eq. (elastic) acts on
  half the relative displacement. A grain against the rigid cup takes the whole deformation:
  ``K_iw = k^N n n + k^T (I - n n)`` on the full relative displacement ``W z - u_i + R n x theta_i``
  (Hertz-Mindlin's sphere on a rigid plane), with ``k^N, k^T = k_n, k_t R^(1/2) x^(1/2)``
  (Eqs. Hertz, Mindlin) evaluated at each contact's static deformation ``x``.
* **Dashpots on every contact, walls included.** ``B = tau K`` (Eq. BKanalysis) for the whole
  stiffness, so the cup's motion drives the grains through ``(1 - i omega tau) K_w W``.
* **No prestress term.** As in Eq. (elastic), the stiffness is the slope of the contact law;
  the geometric term ``-(F_n/d)(I - n n)`` of the static forces is left out, so a rigid
  translation stores no energy exactly (``K 1_z = K_w``).

With ``q = H(omega)^-1 (1 - i omega tau) K_w W`` and ``K_w = K 1_z``,
``H 1_z = -omega^2 M 1_z + (1 - i omega tau) K_w``, hence the effective mass (Eq. effmass,
read as the grains' vertical momentum over the cup's)
``M(omega) = b^T q / W = M0 + omega^2 b^T H(omega)^-1 b`` with ``b = M 1_z``: ``M(0) = M0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve

from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.packing.contacts import Contacts, cap_force, find_contacts
from effmass.simulators.plant.packing.geometry import Packing

DOF = 6


def _cross_matrix(n):
    """``[n]_x`` per row of ``n`` (k, 3): ``[n]_x v = n x v``."""
    z = np.zeros(len(n))
    return np.stack([np.stack([z, -n[:, 2], n[:, 1]], 1),
                     np.stack([n[:, 2], z, -n[:, 0]], 1),
                     np.stack([-n[:, 1], n[:, 0], z], 1)], 1)


def _contact_tensor(normals, k_normal, k_tangential):
    outer = normals[:, :, None] * normals[:, None, :]
    return k_normal[:, None, None] * outer + k_tangential[:, None, None] * (np.eye(3) - outer)


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """The linear dynamics of one packing at one stress (SI).

    ``stiffness`` K (sparse, 6n x 6n, N/m and N m/rad), ``mass`` the diagonal of M (kg and
    kg m^2), ``wall_drive`` K_w (the cup's pull per metre of W), ``tau_s`` the dashpot time
    constant (B = tau K), ``stress_pa`` the cap stress the contacts carry.
    """

    stiffness: sparse.csr_matrix
    mass: np.ndarray
    wall_drive: np.ndarray
    tau_s: float
    stress_pa: float

    def __post_init__(self):
        for a in (self.mass, self.wall_drive):
            a.setflags(write=False)

    @property
    def rigid_z(self) -> np.ndarray:
        """``1_z``: every grain displaced by 1 m along z, no rotation."""
        e = np.zeros(self.mass.size)
        e[2::DOF] = 1.0
        return e

    @property
    def momentum_vector(self) -> np.ndarray:
        """``b = M 1_z``, kg."""
        return self.mass * self.rigid_z

    @property
    def static_mass_kg(self) -> float:
        """``M0 = 1_z^T M 1_z``: the load-carrying grains' mass, kg."""
        return float(self.momentum_vector.sum())

    def dynamical_matrix(self, omega: complex) -> sparse.csc_matrix:
        """``H(omega) = -omega^2 M - i omega B + K`` (paper Eq. matrix), B = tau K."""
        return ((1.0 - 1j * omega * self.tau_s) * self.stiffness
                - omega**2 * sparse.diags(self.mass)).tocsc()


def linear_system(contacts: Contacts, radius: float, grain_mass: float, k_n: float, k_t: float,
                  tau_s: float, stress_pa: float) -> LinearSystem:
    """Assemble K, M and K_w from a contact network (see the module docstring).

    Parameters
    ----------
    contacts : Contacts
        Contacts among the load-carrying grains (numbered 0 .. n-1).
    radius, grain_mass : float
        Sphere radius (m) and mass (kg); the moment of inertia is ``(2/5) m R^2``.
    k_n, k_t : float
        Spring constants of Eqs. (k-n), (k-t), Pa.
    tau_s : float
        Dashpot time constant, s.
    stress_pa : float
        The cap stress (recorded only).

    Returns
    -------
    LinearSystem
    """
    if contacts.wall_grain.size == 0:
        raise PlantParameterError("the packing touches no wall: the cup cannot drive it")
    n = int(max(contacts.pairs.max(initial=-1), contacts.wall_grain.max(initial=-1))) + 1
    root = np.sqrt(radius)
    rows, cols, vals = [], [], []

    def add(idx, bmat, c):
        # Energy (1/2) delta^T C delta with delta = sum_k B_k q_(idx_k): K += B^T C B.
        blocks = np.einsum("kai,kab,kbj->kij", bmat, c, bmat)
        dofs = (DOF * idx[:, :, None] + np.arange(DOF)[None, None, :]).reshape(len(idx), -1)
        rows.append(np.repeat(dofs, dofs.shape[1], axis=1).ravel())
        cols.append(np.tile(dofs, (1, dofs.shape[1])).ravel())
        vals.append(blocks.ravel())

    nrm, x = contacts.normals, contacts.overlaps
    k_pair = 0.5 * root * np.sqrt(x)        # half-displacements: K_ij acts on delta / 2
    c = _contact_tensor(nrm, k_n * k_pair, k_t * k_pair)
    rn = radius * _cross_matrix(nrm)
    eye = np.broadcast_to(np.eye(3), (len(x), 3, 3))
    add(contacts.pairs, np.concatenate([-eye, rn, eye, rn], axis=2), c)
    wn, wx = contacts.wall_normals, contacts.wall_overlaps
    kw = root * np.sqrt(wx)
    cw = _contact_tensor(wn, k_n * kw, k_t * kw)
    bw = np.concatenate([np.broadcast_to(np.eye(3), (len(wx), 3, 3)), -radius * _cross_matrix(wn)], axis=2)
    add(contacts.wall_grain[:, None], bw, cw)
    size = DOF * n
    stiffness = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                  shape=(size, size))
    # K_w = sum_w B_w^T C_w z: the wall's pull on the grains per metre of W.
    drive = np.zeros(size)
    pull = np.einsum("kai,ka->ki", bw, cw[:, :, 2])
    np.add.at(drive, (DOF * contacts.wall_grain[:, None] + np.arange(DOF)).ravel(), pull.ravel())
    mass = np.tile([grain_mass] * 3 + [0.4 * grain_mass * radius**2] * 3, n)
    return LinearSystem(stiffness, mass, drive, float(tau_s), float(stress_pa))


def packing_system(packing: Packing) -> LinearSystem:
    """The linear dynamics of a packing's load-carrying grains (rattlers left out)."""
    spec = packing.spec
    contacts = find_contacts(packing.positions_m, spec.radius_m, spec.cup_radius_m, packing.cap_height_m)
    contacts = contacts.restricted(packing.active)
    mat = spec.mat
    stress = cap_force(contacts, mat.k_n, spec.radius_m) / spec.cup_area_m2
    return linear_system(contacts, spec.radius_m, spec.grain_mass_kg, mat.k_n, mat.k_t, mat.tau_s, stress)


def direct_effective_mass(system: LinearSystem, omega) -> np.ndarray:
    """``M(omega) = b^T H(omega)^-1 (1 - i omega tau) K_w`` by a sparse solve per frequency.

    The oracle for the Krylov representation (seconds per frequency at N = 1000).

    Parameters
    ----------
    system : LinearSystem
    omega : array_like
        Angular frequencies, rad/s.

    Returns
    -------
    ndarray of complex
        ``M(omega)``, kg.
    """
    w = np.atleast_1d(np.asarray(omega, dtype=complex))
    b = system.momentum_vector
    out = np.empty(w.shape, dtype=complex)
    for k, wk in enumerate(w.ravel()):
        q = spsolve(system.dynamical_matrix(wk), (1.0 - 1j * wk * system.tau_s) * system.wall_drive)
        out.flat[k] = b @ q
    return out
