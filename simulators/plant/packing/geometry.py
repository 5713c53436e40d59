"""The cup, what a packing is made of, and the frozen packing itself (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from effmass.simulators.plant.checks import positive
from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.packing.materials import Material, material

CUP_INNER_DIAMETER_M = 2.54e-2        # the paper's cup (Appendix)
SAMPLE_VOLUME_M3 = 12.57e-6           # the cup's inner volume below a 6 mm plug (docs/plant.md)
FILL_FRACTION = 0.62                  # guess of the jammed packing fraction that sizes the grains


@dataclass(frozen=True)
class PackingSpec:
    """What a packing is made of: the key of the packing cache.

    Parameters
    ----------
    n_grains : int
        Number of equal spheres (>= 4).
    material : Material or str
        Grain material, or a preset name (tungsten, glass, steel).
    radius_m : float, optional
        Sphere radius; default: the radius at which ``n_grains`` spheres at packing fraction
        0.62 fill the paper's sample volume (12.57 cm^3), so that the sample keeps the paper's
        height and mass whatever ``n_grains``.
    seed : int
        Seeds the random placement.
    cup_diameter_m : float
        Inner diameter of the cup (2.54 cm).
    """

    n_grains: int
    material: Material | str = "tungsten"
    radius_m: float | None = None
    seed: int = 0
    cup_diameter_m: float = CUP_INNER_DIAMETER_M
    mat: Material = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if isinstance(self.n_grains, bool) or int(self.n_grains) != self.n_grains or self.n_grains < 4:
            raise PlantParameterError(f"n_grains = {self.n_grains!r} must be an integer >= 4")
        mat = material(self.material) if isinstance(self.material, str) else self.material
        if not isinstance(mat, Material):
            raise PlantParameterError(f"material {self.material!r} is neither a preset name nor a Material")
        object.__setattr__(self, "mat", mat)
        positive(self.cup_diameter_m, "cup diameter", "m")
        if self.radius_m is None:
            r = (FILL_FRACTION * SAMPLE_VOLUME_M3 / (self.n_grains * 4.0 / 3.0 * math.pi)) ** (1.0 / 3.0)
            object.__setattr__(self, "radius_m", r)
        positive(self.radius_m, "grain radius", "m")
        if self.radius_m >= 0.25 * self.cup_diameter_m:
            raise PlantParameterError(
                f"grain radius {self.radius_m} m does not fit a cup of {self.cup_diameter_m} m; "
                "use more grains or give a smaller radius_m")

    @property
    def cup_radius_m(self) -> float:
        """Inner radius of the cup, m."""
        return 0.5 * self.cup_diameter_m

    @property
    def grain_mass_kg(self) -> float:
        """Mass of one sphere, kg."""
        return self.mat.density_kg_m3 * 4.0 / 3.0 * math.pi * self.radius_m**3

    @property
    def cup_area_m2(self) -> float:
        """Inner cross-section the cap presses on, m^2."""
        return math.pi * self.cup_radius_m**2

    def key(self) -> tuple:
        """Every number that determines a packing (the cache key)."""
        m = self.mat
        return (self.n_grains, float(self.radius_m), self.seed, float(self.cup_diameter_m),
                m.density_kg_m3, m.effective_shear_modulus_pa, m.poisson_ratio)


@dataclass(frozen=True, eq=False)
class Packing:
    """Sphere centres in equilibrium under the rigid cap at ``stress_pa``.

    The cup's base is the plane ``z = 0``, its side the cylinder ``x^2 + y^2 = R_c^2`` and the
    cap the plane ``z = cap_height_m``. ``positions_m`` (n, 3) holds the grains in the cup:
    the spec's ``n_grains`` less the rattlers the preparation took out. ``active`` marks the
    grains that carry load at this stress (at least 4 contacts with other load-carrying grains
    or walls); the others are rattlers.
    """

    spec: PackingSpec
    stress_pa: float
    positions_m: np.ndarray
    cap_height_m: float
    active: np.ndarray
    iterations: int = 0

    def __post_init__(self):
        for a in (self.positions_m, self.active):
            a.setflags(write=False)

    @property
    def n_grains(self) -> int:
        """Number of grains in the cup (the preparation takes its rattlers out)."""
        return len(self.positions_m)

    @property
    def packing_fraction(self) -> float:
        """Volume of the spheres in the cup over the cup volume below the cap."""
        v = self.n_grains * 4.0 / 3.0 * math.pi * self.spec.radius_m**3
        return float(v / (self.spec.cup_area_m2 * self.cap_height_m))

    @property
    def n_active(self) -> int:
        """Number of load-carrying grains (rattlers excluded)."""
        return int(np.count_nonzero(self.active))
