"""Grain materials: density, shear modulus, Poisson ratio and the paper's damping parameter.

``k_n = 4 G / (1 - nu)`` and ``k_t = 8 G / (2 - nu)`` (paper Eqs. k-n, k-t). ``xi_s`` is the
paper's damping parameter read with frequencies in Hz (docs/ARCHITECTURE.md):
``Im f_n = -(xi/2) (Re f_n)^2``; the dashpots of ``B = tau K`` (Eq. BKanalysis) then have the
time constant ``tau = xi / (2 pi)`` in SI (rad/s) time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from effmass.simulators.plant.checks import positive
from effmass.simulators.plant.errors import PlantParameterError


@dataclass(frozen=True)
class Material:
    """An elastic, viscoelastic grain material (SI units).

    ``modulus_scale`` multiplies the real shear modulus: the effective modulus of contacts
    more compliant than smooth Hertz spheres of the bulk material (rough, coated grains),
    fixed from the frequency the sample's main mode has (docs/packing.md, "Effective modulus").
    """

    name: str
    density_kg_m3: float
    shear_modulus_pa: float
    poisson_ratio: float
    xi_s: float
    modulus_scale: float = 1.0

    def __post_init__(self):
        positive(self.density_kg_m3, "grain density", "kg/m^3")
        positive(self.shear_modulus_pa, "shear modulus", "Pa")
        positive(self.xi_s, "damping parameter xi", "s")
        positive(self.modulus_scale, "modulus scale", "(dimensionless)")
        nu = float(self.poisson_ratio)
        if not -1.0 < nu < 0.5:
            raise PlantParameterError(f"Poisson ratio {self.poisson_ratio!r} must lie in (-1, 0.5)")

    @property
    def effective_shear_modulus_pa(self) -> float:
        """``G`` the contacts use: the real modulus times ``modulus_scale``, Pa."""
        return self.shear_modulus_pa * self.modulus_scale

    @property
    def k_n(self) -> float:
        """Normal spring constant ``4 G / (1 - nu)``, Pa (paper Eq. k-n)."""
        return 4.0 * self.effective_shear_modulus_pa / (1.0 - self.poisson_ratio)

    @property
    def k_t(self) -> float:
        """Tangential spring constant ``8 G / (2 - nu)``, Pa (paper Eq. k-t)."""
        return 8.0 * self.effective_shear_modulus_pa / (2.0 - self.poisson_ratio)

    @property
    def tau_s(self) -> float:
        """Dashpot time constant of ``B = tau K`` in SI time: ``xi / (2 pi)``, s."""
        return self.xi_s / (2.0 * math.pi)

    def with_modulus_scale(self, scale: float) -> Material:
        """The same material with another effective-modulus factor."""
        return replace(self, modulus_scale=scale)


# Real moduli: tungsten 161 GPa / 0.28, soda-lime glass 29 GPa / 0.22, steel 79 GPa / 0.29.
# xi as in the pole-model presets (docs/plant.md). modulus_scale (docs/packing.md, "Effective
# modulus"): the compliance of real contacts (the paper's tungsten is a coated, irregular
# powder) that smooth Hertz spheres of the bulk modulus lack; with the real modulus the
# series' top mode is above the 15 kHz band. A packing depends on sigma / k_n only, so |f*|
# goes as scale^(1/2 - Omega'); each scale puts the main mode at 6.39 MPa (the series' top)
# at its pole-model preset's |f*|: tungsten the paper's 12.2 kHz, glass 12.9, steel 12.7 kHz
# (N = 1000 measured 12.07, 12.90, 12.90 kHz: docs/bench/packing.md, "presets").
MATERIALS = {
    "tungsten": Material("tungsten", 19300.0, 161e9, 0.28, 2.2e-5, modulus_scale=0.26),
    "glass": Material("glass", 2500.0, 29e9, 0.22, 1.4e-5, modulus_scale=0.057),
    "steel": Material("steel", 7850.0, 79e9, 0.29, 1.2e-5, modulus_scale=0.14),
}


def material(name: str) -> Material:
    """The preset material ``name`` (tungsten, glass, steel)."""
    try:
        return MATERIALS[name]
    except KeyError:
        raise PlantParameterError(
            f"unknown packing material {name!r}; choose one of {', '.join(MATERIALS)}") from None
