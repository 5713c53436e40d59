"""The granular sample: effective mass M(omega; sigma) as a stress-dependent pole expansion.

Every mode is a mirrored pole pair of paper Eq. (pd) (``analysis.model.pole_expansion``).
Its undamped frequency scales with the stress like the characteristic one,
``f0_n(sigma) = r_n * |f*|(sigma)`` with ``|f*| = prefactor * (sigma / 1 kPa)^Omega'``
(paper Eq. tungsten), and its damping follows the circle of paper Eq. (omega) read in Hz,
``f_n = f0 sqrt(1 - (xi k_n f0 / 2)^2) - i (xi k_n / 2) f0^2``, i.e. near the parabola
``Im f_n = -(xi/2) (Re f_n)^2`` (Eq. quadratic) with a per-mode scatter ``k_n`` around 1.
Modes with ``xi k_n f0 > 2`` are overdamped and become a relaxation pole on the negative
imaginary axis. Each mode carries a fixed modal mass ``m_n``, and its residue is normalised
so that its contribution to ``M(0)`` is exactly ``m_n`` at every stress, whatever its residue
phase; the modal masses add up to the static mass, so ``M(0) = M0`` exactly. The mode table
is drawn once per (preset, seed): a stress series is one consistent sample.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field

import numpy as np

from effmass.analysis.model import pole_expansion
from effmass.simulators.plant.checks import finite_frequencies, non_negative, positive
from effmass.simulators.plant.cup import CupGeometry
from effmass.simulators.plant.errors import PlantParameterError

REFERENCE_STRESS_PA = 44.8e3     # the paper's lowest stress: residue ratios are set there
TINY_PEAK_RATIO_MIN = 20.0       # a remainder mode's M2 peak stays 20x below the main one


@dataclass(frozen=True)
class Preset:
    """The material of one row of the paper's Table and the shape of its mode spectrum.

    ``secondaries`` are ``(frequency ratio to |f*|, residue ratio |A_1|/|A_n| at the
    reference stress, residue phase in rad)``; the remainder (``n_tiny`` modes) and the
    background (``n_background`` modes above the band) are drawn from the seed.
    """

    material: str
    size_m: float
    omega_prime: float
    alpha: float
    prefactor_hz: float
    xi_s: float
    grain_density_kg_m3: float
    packing_fraction: float
    main_mass_fraction: float
    secondaries: tuple[tuple[float, float, float], ...]
    main_phase_rad: float = 0.03
    shape: str = "sphere"
    coating: str = "none"
    n_tiny: int = 90
    tiny_residue_ratio: tuple[float, float] = (40.0, 400.0)
    n_background: int = 12


PRESETS = {
    "tungsten": Preset(
        material="tungsten powder", size_m=150e-6, shape="irregular", coating="PDMS (silicone oil)",
        omega_prime=0.15, alpha=1.15, prefactor_hz=3270.0, xi_s=2.2e-5,
        grain_density_kg_m3=19300.0, packing_fraction=0.42, main_mass_fraction=0.42,
        main_phase_rad=0.04, n_tiny=60, tiny_residue_ratio=(80.0, 800.0),
        secondaries=((0.46, 30.0, 0.05), (0.63, 12.0, -0.06), (1.38, 6.0, 0.08),
                     (1.85, 3.5, -0.05), (2.45, 8.0, 0.1))),
    "glass": Preset(
        material="glass beads", size_m=1.0e-3, omega_prime=0.21, alpha=1.25, prefactor_hz=2050.0,
        xi_s=1.4e-5, grain_density_kg_m3=2500.0, packing_fraction=0.62, main_mass_fraction=0.36,
        secondaries=((0.5, 20.0, 0.04), (0.7, 9.0, -0.05), (1.42, 5.0, 0.07),
                     (1.9, 3.2, -0.06), (2.6, 7.0, 0.08))),
    "steel": Preset(
        material="steel balls", size_m=2.0e-3, omega_prime=0.195, alpha=1.21, prefactor_hz=2300.0,
        xi_s=1.2e-5, grain_density_kg_m3=7850.0, packing_fraction=0.60, main_mass_fraction=0.38,
        secondaries=((0.48, 24.0, 0.05), (0.66, 10.0, -0.04), (1.4, 5.5, 0.06),
                     (1.88, 3.3, -0.05), (2.55, 7.5, 0.09))),
}


def characteristic_frequency_hz(prefactor_hz: float, omega_prime: float, stress_pa):
    """``|f*|(sigma) = prefactor * (sigma / 1 kPa)^Omega'`` in Hz (paper Eq. tungsten, Hz reading).

    Parameters
    ----------
    prefactor_hz : float
        ``|f*|`` at 1 kPa, Hz (3270 Hz for the paper's tungsten).
    omega_prime : float
        Stress exponent ``Omega'``.
    stress_pa : float or ndarray
        Uniaxial stress, Pa (> 0).

    Returns
    -------
    float or ndarray
        ``|f*|`` in Hz.
    """
    return prefactor_hz * (np.asarray(stress_pa, dtype=float) / 1e3) ** omega_prime


def mode_poles_residues(f0_hz, damping_scale, mass_kg, phase_rad, xi_s):
    """Poles and residues of modes with given undamped frequency, damping and modal mass.

    Implements paper Eq. (omega) with ``xi`` read in seconds per Hz-frequency:
    underdamped ``f_n = f0 sqrt(1 - h^2) - i f0 h`` with ``h = xi k f0 / 2 = 1/(2Q)``,
    overdamped (``h > 1``) the slow root ``f_n = -i f0 (h - sqrt(h^2 - 1))``. Residues are
    ``A = -m w0^2 e^{i phi} / (2 (wd cos phi - g sin phi))`` (``wd - i g`` the pole in rad/s),
    or ``A = i m lambda / 2`` for a relaxation pole ``-i lambda``; either way the mode adds
    exactly ``m`` to ``M(0) = -2 sum Re(A_n / omega_n)``.

    Parameters
    ----------
    f0_hz, damping_scale, mass_kg, phase_rad : ndarray
        Per mode: undamped frequency (Hz), scatter ``k`` of the damping around the circle,
        modal mass (kg), residue phase (rad; ignored for overdamped modes).
    xi_s : float
        Damping parameter ``xi`` (s).

    Returns
    -------
    (ndarray, ndarray)
        Poles (rad/s, ``Im <= 0``) and residues (kg rad/s).
    """
    w0 = 2.0 * np.pi * f0_hz
    h = 0.5 * xi_s * damping_scale * f0_hz
    under = h < 1.0
    root = np.sqrt(np.abs(1.0 - h**2))
    wd = np.where(under, w0 * root, 0.0)
    g = np.where(under, w0 * h, w0 * (h - root))
    poles = wd - 1j * g
    denominator = np.where(under, wd * np.cos(phase_rad) - g * np.sin(phase_rad), 1.0)
    oscillator = -mass_kg * w0**2 * np.exp(1j * phase_rad) / (2.0 * denominator)
    residues = np.where(under, oscillator, 0.5j * mass_kg * g)
    return poles, residues


@dataclass(frozen=True, eq=False)
class SampleModel:
    """Effective mass of a granular sample under uniaxial stress (see the module docstring).

    Build one with :meth:`preset`. Mode 0 is the characteristic mode ``omega*``.
    """

    material: str
    size_m: float
    shape: str
    coating: str
    omega_prime: float
    alpha: float
    prefactor_hz: float
    xi_s: float
    static_mass_kg: float
    frequency_ratio: np.ndarray = field(repr=False)
    damping_scale: np.ndarray = field(repr=False)
    modal_mass_kg: np.ndarray = field(repr=False)
    phase_rad: np.ndarray = field(repr=False)

    flat_mass_kg = 0.0   # frequency-independent part of M (only SolidMass has one)

    @classmethod
    def preset(cls, name: str, static_mass_kg=None, seed: int = 0, cup: CupGeometry | None = None):
        """The sample of one of the paper's three materials.

        Parameters
        ----------
        name : {"tungsten", "glass", "steel"}
            Which row of the paper's Table.
        static_mass_kg : float, optional
            ``M0`` in kg; default: grain density x packing fraction x the cup's fill volume.
        seed : int
            Draws the remainder and background modes and the scatter; same seed, same sample.
        cup : CupGeometry, optional
            Gives the fill volume for the default static mass.

        Returns
        -------
        SampleModel
        """
        key = str(name).strip().lower()
        if key not in PRESETS:
            raise PlantParameterError(
                f"unknown sample preset {name!r}; choose one of {', '.join(sorted(PRESETS))}")
        p = PRESETS[key]
        volume = (cup or CupGeometry()).sample_volume_m3
        m0 = (p.grain_density_kg_m3 * p.packing_fraction * volume if static_mass_kg is None
              else positive(static_mass_kg, "static_mass_kg", "kg"))
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(key.encode())])
        ratio, scale, mass, phase = _draw_modes(p, rng)
        mass = mass * m0
        for table in (ratio, scale, mass, phase):
            table.setflags(write=False)
        return cls(material=p.material, size_m=p.size_m, shape=p.shape, coating=p.coating,
                   omega_prime=p.omega_prime, alpha=p.alpha, prefactor_hz=p.prefactor_hz,
                   xi_s=p.xi_s, static_mass_kg=m0, frequency_ratio=ratio, damping_scale=scale,
                   modal_mass_kg=mass, phase_rad=phase)

    def characteristic_frequency_hz(self, stress_pa) -> float:
        """``|f*|(sigma)`` in Hz: the undamped frequency of the characteristic mode."""
        sigma = positive(stress_pa, "stress_pa", "Pa")
        return float(characteristic_frequency_hz(self.prefactor_hz, self.omega_prime, sigma))

    def poles_residues(self, stress_pa):
        """All mode poles (rad/s, lower half plane) and residues (kg rad/s) at ``stress_pa``.

        Parameters
        ----------
        stress_pa : float
            Uniaxial stress in Pa (> 0).

        Returns
        -------
        (ndarray, ndarray)
            One entry per mirrored pair, the characteristic mode first.
        """
        f0 = self.frequency_ratio * self.characteristic_frequency_hz(stress_pa)
        return mode_poles_residues(f0, self.damping_scale, self.modal_mass_kg, self.phase_rad,
                                   self.xi_s)

    def effective_mass(self, f_hz, stress_pa) -> np.ndarray:
        """``M(2 pi f)`` in kg (complex, ``exp(-i omega t)`` convention) at ``stress_pa``.

        Parameters
        ----------
        f_hz : array_like
            Drive frequencies in Hz.
        stress_pa : float
            Uniaxial stress in Pa (> 0).

        Returns
        -------
        ndarray of complex
            Paper Eq. (pd) with the mirror terms, the shape of ``f_hz``.
        """
        f = finite_frequencies(f_hz)
        poles, residues = self.poles_residues(stress_pa)
        return pole_expansion(2.0 * np.pi * f, poles, residues)

    def omega_star(self, stress_pa) -> complex:
        """The characteristic pole ``omega*`` (rad/s) at ``stress_pa``: the truth for tests."""
        poles, _ = self.poles_residues(stress_pa)
        return complex(poles[0])


def _draw_modes(p: Preset, rng: np.random.Generator):
    """Frequency ratios, damping scatter, modal masses (fractions of M0) and residue phases.

    Order: characteristic mode, secondaries, remainder ("tiny"), background. Remainder and
    secondary masses follow from residue ratios at the reference stress; the background
    takes what is left of M0 and sits above ``1/(pi xi)``, i.e. above the band.
    """
    f_ref = float(characteristic_frequency_hz(p.prefactor_hz, p.omega_prime, REFERENCE_STRESS_PA))
    sec = np.array(p.secondaries, dtype=float).reshape(-1, 3)
    n_sec = sec.shape[0]
    sec_ratio = sec[:, 0] * np.exp(0.02 * rng.standard_normal(n_sec))
    tiny_ratio = rng.uniform(0.1, 2.8, p.n_tiny)
    lo, hi = p.tiny_residue_ratio
    tiny_residue = np.exp(rng.uniform(math.log(lo), math.log(hi), p.n_tiny))
    # A low mode with a modest residue would still tower over the main peak (height ~ |A|/g
    # and g ~ f^2): keep every remainder peak well below the characteristic one.
    tiny_residue = np.maximum(tiny_residue, TINY_PEAK_RATIO_MIN / tiny_ratio**2)
    tiny_phase = np.clip(0.12 * rng.standard_normal(p.n_tiny), -0.35, 0.35)

    ratio = np.concatenate([[1.0], sec_ratio, tiny_ratio])
    residue_ratio = np.concatenate([[1.0], sec[:, 1], tiny_residue])
    phase = np.concatenate([[p.main_phase_rad], sec[:, 2], tiny_phase])
    scale = np.concatenate([[1.0], np.exp(0.12 * rng.standard_normal(n_sec)),
                            np.exp(0.3 * rng.standard_normal(p.n_tiny))])
    # Residue magnitude per unit modal mass at the reference stress fixes the mass ratios.
    _, unit = mode_poles_residues(ratio * f_ref, scale, np.ones_like(ratio), phase, p.xi_s)
    per_kg = np.abs(unit)
    mass = p.main_mass_fraction * (per_kg[0] / residue_ratio) / per_kg
    remaining = 1.0 - mass.sum()
    if remaining < 0.05:
        raise PlantParameterError(
            f"preset {p.material!r}: discrete modes take {mass.sum():.2f} of M0, leaving no "
            "background; lower main_mass_fraction or raise the residue ratios")

    bg_f0 = np.geomspace(1.1 / (math.pi * p.xi_s), 6.0 / p.xi_s, p.n_background)
    bg_f0 = bg_f0 * np.exp(0.1 * rng.standard_normal(p.n_background))
    bg_weight = np.exp(0.5 * rng.standard_normal(p.n_background))
    return (np.concatenate([ratio, bg_f0 / f_ref]),
            np.concatenate([scale, np.exp(0.2 * rng.standard_normal(p.n_background))]),
            np.concatenate([mass, remaining * bg_weight / bg_weight.sum()]),
            np.concatenate([phase, np.zeros(p.n_background)]))


@dataclass(frozen=True)
class SolidMass:
    """A rigid mass bolted in the cup: ``M = m`` flat in frequency (the known-mass check)."""

    mass_kg: float
    material: str = "solid mass"

    def __post_init__(self):
        object.__setattr__(self, "mass_kg", non_negative(self.mass_kg, "mass_kg", "kg"))

    @property
    def static_mass_kg(self) -> float:
        """``M(0)`` in kg."""
        return self.mass_kg

    @property
    def flat_mass_kg(self) -> float:
        """The frequency-independent part of M in kg: all of it."""
        return self.mass_kg

    def poles_residues(self, stress_pa):
        """No modes: two empty arrays."""
        return np.zeros(0, dtype=complex), np.zeros(0, dtype=complex)

    def effective_mass(self, f_hz, stress_pa) -> np.ndarray:
        """``M = mass_kg`` at every frequency, complex, the shape of ``f_hz``."""
        return np.full(finite_frequencies(f_hz).shape, complex(self.mass_kg))


@dataclass(frozen=True)
class EmptyCup(SolidMass):
    """No sample: ``M = 0`` at every frequency and stress (the cup-mass calibration)."""

    mass_kg: float = 0.0
    material: str = "none"
