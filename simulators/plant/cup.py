"""The cup that holds the sample, and the parts that move with it.

The cup mass ``M_c`` of paper Eq. (meff) is everything above the force gauge's sensing
element: cup body, cap, urethane plug, the two accelerometers and the top of the gauge. It is
computed from the geometry so that a change of material or dimensions stays consistent with
the sample volume (``docs/plant.md`` has the numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from effmass.simulators.plant.checks import non_negative, positive
from effmass.simulators.plant.errors import PlantParameterError

ALUMINIUM_KG_M3 = 2700.0
STEEL_KG_M3 = 7850.0
URETHANE_KG_M3 = 1150.0


@dataclass(frozen=True)
class CupGeometry:
    """Dimensions (m) and densities (kg/m^3) of cup, cap and plug; paper Appendix: 2.54 cm x 3.08 cm.

    The cap screws onto an outer M33x1 thread at the top of the cup wall (1 mm per turn), its
    skirt covers the thread; the plug is a urethane disc of the cup's inner diameter.
    """

    inner_diameter_m: float = 0.0254
    inner_height_m: float = 0.0308
    wall_m: float = 3.0e-3
    base_m: float = 5.0e-3
    body_density_kg_m3: float = ALUMINIUM_KG_M3
    cap_diameter_m: float = 0.036
    cap_top_m: float = 4.0e-3
    cap_skirt_height_m: float = 8.0e-3
    cap_skirt_m: float = 1.5e-3
    plug_thickness_m: float = 6.0e-3
    plug_density_kg_m3: float = URETHANE_KG_M3
    accelerometer_mass_kg: float = 0.2e-3       # PCB 352C23, each (two on the cup)
    gauge_top_mass_kg: float = 4.0e-3           # force-gauge top cap + mounting stud

    def __post_init__(self):
        for name in ("inner_diameter_m", "inner_height_m", "wall_m", "base_m", "body_density_kg_m3",
                     "cap_diameter_m", "cap_top_m", "cap_skirt_height_m", "cap_skirt_m",
                     "plug_thickness_m", "plug_density_kg_m3"):
            positive(getattr(self, name), name, "SI units")
        if self.plug_thickness_m >= self.inner_height_m:
            raise_geometry("plug_thickness_m", "must be thinner than the cup's inner height")
        if self.cap_diameter_m - 2 * self.cap_skirt_m < self.inner_diameter_m + 2 * self.wall_m - 1e-9:
            raise_geometry("cap_diameter_m", "leaves no room for the cup wall inside the cap skirt")

    @property
    def inner_area_m2(self) -> float:
        """Cross-section the stress acts on: pi d^2 / 4."""
        return math.pi * self.inner_diameter_m**2 / 4.0

    @property
    def sample_volume_m3(self) -> float:
        """Volume below the plug when the cap first touches it (the granular fill)."""
        return self.inner_area_m2 * (self.inner_height_m - self.plug_thickness_m)

    def mass_parts_kg(self) -> dict[str, float]:
        """Mass of each part that moves with the cup, in kg (keys: body, cap, plug, sensors)."""
        outer = self.inner_diameter_m + 2.0 * self.wall_m
        ring = math.pi / 4.0 * (outer**2 - self.inner_diameter_m**2) * self.inner_height_m
        base = math.pi / 4.0 * outer**2 * self.base_m
        cap_top = math.pi / 4.0 * self.cap_diameter_m**2 * self.cap_top_m
        skirt_inner = self.cap_diameter_m - 2.0 * self.cap_skirt_m
        skirt = math.pi / 4.0 * (self.cap_diameter_m**2 - skirt_inner**2) * self.cap_skirt_height_m
        return {
            "body": (ring + base) * self.body_density_kg_m3,
            "cap": (cap_top + skirt) * self.body_density_kg_m3,
            "plug": self.inner_area_m2 * self.plug_thickness_m * self.plug_density_kg_m3,
            "sensors": 2.0 * self.accelerometer_mass_kg + self.gauge_top_mass_kg,
        }

    @property
    def mass_kg(self) -> float:
        """``M_c``: the sum of :meth:`mass_parts_kg`."""
        return sum(self.mass_parts_kg().values())


def raise_geometry(name: str, problem: str):
    """Raise PlantParameterError for an inconsistent cup geometry."""
    raise PlantParameterError(f"cup geometry: {name} {problem}; fix the CupGeometry arguments")


def _second_order(w, w0, q):
    """``w0^2 - w^2 - i w w0 / q``: a damped resonance's denominator in exp(-i w t)."""
    return w0**2 - w**2 - 1j * w * w0 / q


def _resonance_pole(w0: float, q: float) -> complex:
    """The root of :func:`_second_order` with ``Re > 0`` (rad/s)."""
    return complex(w0 * math.sqrt(1.0 - 1.0 / (4.0 * q * q)), -w0 / (2.0 * q))


@dataclass(frozen=True)
class ShakerPlant:
    """Electrodynamic shaker with its power amplifier: generator volts -> cup acceleration.

    ``G(w) = k g * [-w^2 / D_s(w)] * [w_a^2 / D_a(w)] * [1 / (1 - i w / w_c)]``: suspension
    resonance ``f_s`` (high-pass), mass-loaded armature resonance ``f_a``, coil L/R corner
    ``f_c``; ``k`` is the mid-band acceleration per amplifier-output volt and ``g`` the
    amplifier gain. With the defaults ``|G|`` varies from -7 dB to +8 dB over 0.1-15 kHz, so
    the drive level needs closed-loop control. The shaker does not feel the load (its
    acceleration does not depend on the sample). Harmonic distortion: the amplifier adds
    2nd and 3rd harmonics of relative amplitude ``h2 * L`` and ``h3 * L^2`` to its output,
    ``L = amplitude_vpp / max_drive_vpp``; they then pass through ``G`` like the fundamental.
    The ``max_*`` and ``*_frequency_hz`` limits are what the rig config declares.
    """

    amplifier_gain: float = 10.0
    sensitivity_ms2_per_v: float = 8.0
    suspension_hz: float = 28.0
    suspension_q: float = 2.0
    armature_hz: float = 9500.0
    armature_q: float = 3.0
    coil_corner_hz: float = 14000.0
    second_harmonic: float = 0.01
    third_harmonic: float = 0.005
    max_drive_vpp: float = 4.0
    max_acceleration_ms2: float = 400.0
    max_displacement_m: float = 2.0e-3
    max_force_n: float = 100.0
    min_frequency_hz: float = 5.0
    max_frequency_hz: float = 20000.0

    def __post_init__(self):
        for name in ("amplifier_gain", "sensitivity_ms2_per_v", "suspension_hz", "suspension_q",
                     "armature_hz", "armature_q", "coil_corner_hz", "max_drive_vpp",
                     "max_acceleration_ms2", "max_displacement_m", "max_force_n",
                     "min_frequency_hz", "max_frequency_hz"):
            positive(getattr(self, name), name, "SI units")
        for name in ("second_harmonic", "third_harmonic"):
            non_negative(getattr(self, name), name, "(relative amplitude)")

    def _factors(self):
        """Suspension, armature and coil-corner angular frequencies in rad/s."""
        ws, wa = 2 * math.pi * self.suspension_hz, 2 * math.pi * self.armature_hz
        return ws, wa, 2 * math.pi * self.coil_corner_hz

    def transfer(self, w):
        """``G(w)``: acceleration (m/s^2) per generator volt at angular frequency ``w`` (rad/s).

        Parameters
        ----------
        w : array_like of complex
            Angular frequency in rad/s (complex values continue G analytically).

        Returns
        -------
        ndarray of complex
        """
        w = np.asarray(w, dtype=complex)
        ws, wa, wc = self._factors()
        return (self.sensitivity_ms2_per_v * self.amplifier_gain * (-w**2) * wa**2
                / (_second_order(w, ws, self.suspension_q) * _second_order(w, wa, self.armature_q)
                   * (1.0 - 1j * w / wc)))

    def poles_residues(self):
        """Poles (rad/s) and residues of ``G`` as mirrored pairs (``analysis.model`` form).

        Each pair ``(p, B)`` stands for ``B/(w - p) - conj(B)/(w + conj(p))``; the coil pole
        lies on the imaginary axis, where the pair is one pole with residue ``2i Im B``.

        Returns
        -------
        (ndarray, ndarray)
            Three poles with ``Re >= 0`` and their residues (m/s^2 per V times rad/s).
        """
        ws, wa, wc = self._factors()
        p = np.array([_resonance_pole(ws, self.suspension_q), _resonance_pole(wa, self.armature_q),
                      complex(0.0, -wc)])
        residues = np.array([_residue(self.transfer, pk) for pk in p])
        residues[-1] = residues[-1] / 2.0   # the self-mirrored coil pole: the pair counts it twice
        return p, residues

    def harmonic_levels(self, amplitude_vpp: float) -> tuple[float, float]:
        """Relative 2nd and 3rd harmonic amplitudes the amplifier adds at this drive level."""
        level = amplitude_vpp / self.max_drive_vpp
        return self.second_harmonic * level, self.third_harmonic * level**2

    def limits_dict(self) -> dict[str, float]:
        """The ``[shaker]`` table of the rig config (docs/CONFIG_FORMATS.md)."""
        return {k: getattr(self, k) for k in (
            "amplifier_gain", "max_drive_vpp", "max_acceleration_ms2", "max_displacement_m",
            "max_force_n", "min_frequency_hz", "max_frequency_hz")}


def _residue(f, p: complex, radius_rel: float = 1e-6) -> complex:
    """Residue of ``f`` at the simple pole ``p``: mean of ``(w - p) f(w)`` on a small circle."""
    r = radius_rel * abs(p)
    z = p + r * np.exp(2j * np.pi * np.arange(8) / 8)
    return complex(np.mean((z - p) * f(z)))


@dataclass(frozen=True)
class Rocking:
    """Cup rocking seen by the two accelerometers: ``a1 = a (1 + e)``, ``a2 = a (1 - e)``.

    ``e(w) = e0 + e_r w^2 / D_r(w)`` with a rocking resonance ``f_r`` above the band, so the
    two readings differ by a few 1e-3 mid-band and a few 1e-2 at 15 kHz (with a phase that
    grows towards the resonance) while their average is the true cup acceleration.
    """

    offset: float = 0.004          # real: a causal frequency-independent part has no phase
    strength: float = 0.03
    resonance_hz: float = 22000.0
    quality: float = 8.0

    def e(self, w):
        """``e(w)`` (dimensionless, complex) at angular frequency ``w`` in rad/s."""
        w = np.asarray(w, dtype=complex)
        wr = 2 * math.pi * self.resonance_hz
        return self.offset + self.strength * w**2 / _second_order(w, wr, self.quality)

    def poles_residues(self):
        """The rocking resonance as one mirrored pole pair of ``e`` (rad/s, rad/s)."""
        p = _resonance_pole(2 * math.pi * self.resonance_hz, self.quality)
        return np.array([p]), np.array([_residue(self.e, p)])
