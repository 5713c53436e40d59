"""Synthetic effective-mass spectra with known poles, for tests and benchmarks of the extractors.

The preset mimics the paper's tungsten sample at 44.8 kPa: a characteristic mode at
``|f*| = 5.78 kHz``, modes on the damping parabola ``Im f = -(xi/2) (Re f)^2`` with
``xi = 2.2e-5 s`` read in Hz (paper Eq. quadratic; ``Q = 1/(xi f)``, so ``Q ~ 7.9`` at 5.78 kHz),
secondary modes with 3-30x smaller residues, optionally a remainder of many tiny modes (the
paper's "Remainder", Fig. fitting) and a broad background of strongly damped modes above
the band. Everything is pure: the same arguments and seed give the same spectrum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.analysis.model import oscillator_pole, pole_expansion, static_mass
from effmass.analysis.spectrum import Spectrum

XI_S = 2.2e-5
"""Damping parameter of the paper (s), read with frequencies in Hz."""

F_STAR_HZ = 5780.0
"""Characteristic frequency of tungsten at 44.8 kPa (Hz), paper's ``|f*| = 3.27 sigma^0.15`` kHz."""

MAIN_MASS_KG = 0.06
"""Modal mass of the characteristic mode (kg)."""

SECONDARY = ((2900.0, 12.0), (8600.0, 4.0), (11500.0, 7.0), (13800.0, 25.0))
"""Secondary modes of the preset: ``(|f| in Hz, |A_main| / |A_n|)``."""


def standard_grid_hz():
    """The standard plan: 1490 points from 100 Hz to 14 990 Hz in 10 Hz steps."""
    return np.arange(100.0, 14990.0 + 5.0, 10.0)


def parabola_mode(f0_hz, residue_ratio, sign=1.0, q_factor=1.0):
    """A mode on the damping parabola with a residue relative to the preset's main mode.

    Parameters
    ----------
    f0_hz : float
        ``|f_n|`` in Hz.
    residue_ratio : float
        ``|A_main| / |A_n|`` (> 0).
    sign : float
        +1 for a mode that adds mass like the main one (negative residue), -1 for the opposite.
    q_factor : float
        Multiplies the parabola's ``Q = 1/(xi f0)`` (scatter of real modes about the parabola).

    Returns
    -------
    (complex, complex)
        Pole in rad/s, residue in kg rad/s.
    """
    mass = sign * MAIN_MASS_KG * (F_STAR_HZ / f0_hz) / residue_ratio
    return oscillator_pole(mass, f0_hz, q_factor / (XI_S * f0_hz))


@dataclass(frozen=True)
class SyntheticCase:
    """A synthetic spectrum and the truth it was generated from.

    Attributes
    ----------
    spectrum : Spectrum
        The noisy data.
    poles, residues : ndarray of complex
        The resolvable modes (rad/s, kg rad/s): main and secondary.
    star_index : int
        Index of the characteristic pole in ``poles``.
    hidden_poles, hidden_residues : ndarray of complex
        Remainder and background terms that an extractor is not expected to resolve.
    noise_sigma : float
        Complex-noise standard deviation in kg (``E|n|^2 = noise_sigma^2``).
    """

    spectrum: Spectrum
    poles: np.ndarray
    residues: np.ndarray
    star_index: int
    hidden_poles: np.ndarray
    hidden_residues: np.ndarray
    noise_sigma: float

    @property
    def omega_star(self):
        """True characteristic pole, rad/s."""
        return complex(self.poles[self.star_index])

    @property
    def residue_star(self):
        """True residue of the characteristic pole, kg rad/s."""
        return complex(self.residues[self.star_index])


def noisy_spectrum(f_hz, poles, residues, noise_rel, *, seed=0, give_std=True, with_static_mass=True,
                   source="synthetic"):
    """Effective mass of a pole set plus complex Gaussian noise (paper Eq. pd).

    Parameters
    ----------
    f_hz : array_like of float
        Frequencies in Hz.
    poles, residues : array_like of complex
        All terms of the expansion (rad/s, kg rad/s).
    noise_rel : float
        Noise standard deviation relative to ``max |M|`` (>= 0).
    seed : int
        Seed of the noise generator.
    give_std : bool
        Whether the spectrum carries ``mass_std``.
    with_static_mass : bool
        Whether the spectrum carries ``M0 = M(0)`` of the pole set.
    source : str
        Provenance string.

    Returns
    -------
    (Spectrum, float)
        The spectrum and the noise standard deviation in kg.
    """
    f_hz = np.asarray(f_hz, dtype=float)
    clean = pole_expansion(2.0 * np.pi * f_hz, poles, residues)
    sigma = float(noise_rel) * float(np.max(np.abs(clean)))
    rng = np.random.default_rng(seed)
    noise = (rng.standard_normal(f_hz.size) + 1j * rng.standard_normal(f_hz.size)) * (sigma / np.sqrt(2.0))
    spectrum = Spectrum(
        f_hz=f_hz,
        mass=clean + noise,
        mass_std=np.full(f_hz.size, sigma) if give_std and sigma > 0 else None,
        static_mass_kg=static_mass(poles, residues) if with_static_mass else None,
        source=source,
        metadata={"noise_rel": float(noise_rel), "seed": int(seed)},
    )
    return spectrum, sigma


def remainder_terms(count, rng, peak_kg, level=1.0):
    """``count`` tiny modes scattered about the parabola, 1-14.9 kHz (paper's "Remainder").

    Each peak ``|M| ~ m Q`` is 10^-4..10^-3 of ``peak_kg`` (times ``level``), the signs are
    random and ``Q`` is within a factor ~2 of the parabola's.
    """
    f0 = rng.uniform(1000.0, 14900.0, count)
    q = np.exp(rng.normal(0.0, 0.5, count)) / (XI_S * f0)
    mass = rng.choice([-1.0, 1.0], count) * level * peak_kg * 10.0 ** rng.uniform(-4.0, -3.0, count) / q
    pairs = [oscillator_pole(m, f, qq) for m, f, qq in zip(mass, f0, q)]
    return np.array([p for p, _ in pairs], dtype=complex), np.array([a for _, a in pairs], dtype=complex)


def background_terms(count, rng, mass_kg=0.03):
    """``count`` strongly damped modes (Q 0.6..1.5) above ``1/(pi xi) ~ 14.5 kHz``, total mass ``mass_kg``."""
    f0 = rng.uniform(1.0, 3.0, count) / (np.pi * XI_S)
    q = rng.uniform(0.6, 1.5, count)
    pairs = [oscillator_pole(mass_kg / count, f, qq) for f, qq in zip(f0, q)]
    return np.array([p for p, _ in pairs], dtype=complex), np.array([a for _, a in pairs], dtype=complex)


def tungsten_case(noise_rel=1e-3, *, seed=0, remainder=0, background=0, f_hz=None, give_std=True,
                  secondary=SECONDARY, structure_seed=None, remainder_level=1.0):
    """The preset case: tungsten-like modes, optional remainder and background, noise.

    Parameters
    ----------
    noise_rel : float
        Noise standard deviation relative to ``max |M|``.
    seed : int
        Seed of the noise.
    remainder : int
        Number of tiny remainder modes (e.g. 30-100).
    remainder_level : float
        Scale of the remainder peaks (1: 10^-4..10^-3 of the peak of ``M``).
    background : int
        Number of strongly damped modes above the band.
    f_hz : array_like, optional
        Frequency grid (Hz); default the standard 1490-point plan.
    give_std : bool
        Whether the spectrum carries ``mass_std``.
    secondary : sequence of (f0_hz, residue_ratio)
        Secondary modes.
    structure_seed : int, optional
        Seed of the remainder/background draw; default fixed (1) so that noise draws share one
        truth.

    Returns
    -------
    SyntheticCase
    """
    f_hz = standard_grid_hz() if f_hz is None else np.asarray(f_hz, dtype=float)
    main = oscillator_pole(MAIN_MASS_KG, F_STAR_HZ, 1.0 / (XI_S * F_STAR_HZ))
    modes = [main] + [parabola_mode(f0, ratio) for f0, ratio in secondary]
    poles = np.array([p for p, _ in modes])
    residues = np.array([a for _, a in modes])
    rng = np.random.default_rng(1 if structure_seed is None else structure_seed)
    peak = float(np.max(np.abs(pole_expansion(2.0 * np.pi * f_hz, poles, residues))))
    rp, ra = remainder_terms(remainder, rng, peak, remainder_level)
    bp, ba = background_terms(background, rng)
    hidden_p = np.concatenate([rp, bp])
    hidden_a = np.concatenate([ra, ba])
    spectrum, sigma = noisy_spectrum(
        f_hz, np.concatenate([poles, hidden_p]), np.concatenate([residues, hidden_a]), noise_rel,
        seed=seed, give_std=give_std, source=f"synthetic tungsten r{remainder} b{background}",
    )
    order = np.argsort(poles.real)
    return SyntheticCase(
        spectrum=spectrum,
        poles=poles[order],
        residues=residues[order],
        star_index=int(np.flatnonzero(order == 0)[0]),
        hidden_poles=hidden_p,
        hidden_residues=hidden_a,
        noise_sigma=sigma,
    )
