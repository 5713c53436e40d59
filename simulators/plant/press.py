"""Stress-displacement of the plug + granular column in the cup, and the cap thread.

Loading (virgin) branch: ``sigma = sigma_full (delta / delta_full)^(alpha - h)``, with
``delta`` the axial displacement from first contact. Unloading from a turning point
``(delta_t, sigma_t)`` follows the steeper ``sigma = sigma_t (delta / delta_t)^(alpha + h)``,
below the loading branch; reloading retraces the unload branch up to ``delta_t`` and then
continues on the virgin branch (the memory is the largest displacement reached). A log-log
fit of either branch gives its exponent, and their mean is ``alpha`` (the paper measures
``alpha`` "averaged over load and unload", Fig. Fvd). The plug's compliance is part of this
law (the paper calibrates the coupled urethane/powder system). Force = stress x cup inner
area. The defaults reach the paper's 6.39 MPa at 3 mm, i.e. 3 turns of a 1 mm thread; its
44.8 kPa needs ~0.04 turns.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from effmass.simulators.plant.checks import finite, non_negative, positive
from effmass.simulators.plant.cup import CupGeometry
from effmass.simulators.plant.errors import PlantParameterError

FULL_STRESS_PA = 6.39e6      # the paper's highest stress
FULL_DISPLACEMENT_M = 3.0e-3
DEFAULT_ALPHA = 1.15


@dataclass(frozen=True)
class CapThread:
    """Cap thread: ``pitch_m`` of axial travel per turn; ``contact_turns`` where the cap meets the plug."""

    pitch_m: float = 1.0e-3          # M33x1 fine thread on the cup's outer wall
    contact_turns: float = 0.0

    def __post_init__(self):
        positive(self.pitch_m, "pitch_m", "m per turn")

    def displacement_m(self, turns: float) -> float:
        """Axial displacement from first contact (m; negative while the cap is short of it)."""
        return (float(turns) - self.contact_turns) * self.pitch_m

    def turns_for(self, displacement_m: float) -> float:
        """Cap turns that give ``displacement_m`` past first contact."""
        return self.contact_turns + float(displacement_m) / self.pitch_m


class PressPlant:
    """Plug + sample under the cap or the press plunger (see the module docstring).

    Parameters
    ----------
    alpha : float
        Constitutive exponent ``sigma ~ eps^alpha`` of the sample (paper Table).
    area_m2 : float
        Cup inner cross-section, m^2.
    hysteresis : float
        ``h``: half the difference of the unload and load exponents (0 = no hysteresis).
    full_stress_pa, full_displacement_m : float
        One point of the loading branch, fixing its scale.
    """

    def __init__(self, alpha: float = DEFAULT_ALPHA, area_m2: float | None = None,
                 hysteresis: float = 0.04, full_stress_pa: float = FULL_STRESS_PA,
                 full_displacement_m: float = FULL_DISPLACEMENT_M):
        self.alpha = positive(alpha, "alpha", "(exponent)")
        self.hysteresis = non_negative(hysteresis, "hysteresis", "(exponent)")
        if self.hysteresis >= self.alpha:
            raise PlantParameterError(
                f"hysteresis {hysteresis} must be smaller than alpha {alpha}: the load exponent "
                "alpha - h has to stay positive")
        self.area_m2 = positive(area_m2 if area_m2 is not None else CupGeometry().inner_area_m2,
                                "area_m2", "m^2")
        self.full_stress_pa = positive(full_stress_pa, "full_stress_pa", "Pa")
        self.full_displacement_m = positive(full_displacement_m, "full_displacement_m", "m")
        self._lock = threading.Lock()
        self._displacement_m = 0.0
        self._turning_m = 0.0

    @classmethod
    def for_sample(cls, sample, cup: CupGeometry | None = None, **options) -> PressPlant:
        """The press law for ``sample`` (its ``alpha`` if it has one) in ``cup``."""
        alpha = getattr(sample, "alpha", DEFAULT_ALPHA)
        return cls(alpha=alpha, area_m2=(cup or CupGeometry()).inner_area_m2, **options)

    @property
    def load_exponent(self) -> float:
        """Exponent of the loading branch, ``alpha - h``."""
        return self.alpha - self.hysteresis

    @property
    def unload_exponent(self) -> float:
        """Exponent of the unloading branch, ``alpha + h``."""
        return self.alpha + self.hysteresis

    def load_stress_pa(self, displacement_m: float) -> float:
        """Stress on the virgin loading branch, Pa (0 before contact)."""
        d = finite(displacement_m, "displacement", "m")
        if d <= 0.0:
            return 0.0
        return self.full_stress_pa * (d / self.full_displacement_m) ** self.load_exponent

    def stress_pa(self, displacement_m: float, turning_m: float) -> float:
        """Stress at ``displacement_m`` after the largest displacement ``turning_m`` so far, Pa."""
        d = float(displacement_m)
        if d >= turning_m:
            return self.load_stress_pa(d)
        if d <= 0.0:
            return 0.0
        return self.load_stress_pa(turning_m) * (d / turning_m) ** self.unload_exponent

    def force_n(self, displacement_m: float, loading: bool = True,
                turning_m: float | None = None) -> float:
        """Force on the plug, N, without changing the plant's memory.

        Parameters
        ----------
        displacement_m : float
            Axial displacement from first contact, m.
        loading : bool
            True: the virgin loading branch. False: the unload branch from ``turning_m``.
        turning_m : float, optional
            Turning point for ``loading=False``; default: the plant's current memory.
        """
        if loading:
            return self.load_stress_pa(displacement_m) * self.area_m2
        turn = self._turning_m if turning_m is None else non_negative(turning_m, "turning_m", "m")
        return self.stress_pa(displacement_m, turn) * self.area_m2

    def move_to(self, displacement_m: float) -> float:
        """Move the plunger/cap to ``displacement_m`` (m from first contact); return the force, N.

        Keeps the largest displacement reached as the hysteresis memory (thread-safe).
        """
        d = finite(displacement_m, "displacement", "m")
        with self._lock:
            self._turning_m = max(self._turning_m, d)
            self._displacement_m = d
            return self.stress_pa(d, self._turning_m) * self.area_m2

    @property
    def displacement_m(self) -> float:
        """The current displacement from first contact, m."""
        with self._lock:
            return self._displacement_m

    @property
    def turning_m(self) -> float:
        """The hysteresis memory: the largest displacement reached, m."""
        with self._lock:
            return self._turning_m

    def displacement_for_stress(self, stress_pa: float) -> float:
        """Displacement (m) that reaches ``stress_pa`` on the loading branch (inverse law)."""
        sigma = positive(stress_pa, "stress_pa", "Pa")
        return self.full_displacement_m * (sigma / self.full_stress_pa) ** (1.0 / self.load_exponent)


@dataclass(frozen=True)
class StandFixture:
    """Press stand: crosshead travel (m, read increasing downwards) -> plunger displacement.

    The plunger touches the plug at ``contact_travel_m``; the frame is taken as rigid.
    """

    contact_travel_m: float = 5.0e-3

    def displacement_m(self, travel_m: float) -> float:
        """Plunger displacement past first contact, m (negative above the plug)."""
        return float(travel_m) - self.contact_travel_m
